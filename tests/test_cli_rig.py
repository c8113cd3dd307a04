"""`his simulate` writes valid recordings; analyses ignore the truth sidecars; fit-forced on the rig."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from hiscli.io.recording import read_recording


@pytest.fixture(scope="module")
def sweep(tmp_path_factory, config_path):
    """A short stepped sine on the virtual rig with a known k_v (not the paper's)."""
    from hiscli.cli.main import main

    d = tmp_path_factory.mktemp("sim")
    out = d / "as20.h5"
    code = main(
        [
            "simulate",
            str(config_path),
            "--kind",
            "stepped-sine",
            "--mass-config",
            "4",
            "--arrangement",
            "anti-synchronous",
            "--pressure",
            "20 bar",
            "--seed",
            "7",
            "--set",
            "hydraulics.components.cylinder_valve.loss_coefficient=3.1e9",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    return out


@pytest.mark.slow
def test_simulated_recording_passes_validation_and_has_its_truth_beside_it(sweep):
    rec = read_recording(sweep)
    assert rec.kind == "stepped-sine" and len(rec.steps) == 79
    assert rec.attrs["synthetic"] is True
    truth = json.loads(sweep.with_name("as20.truth.json").read_text())
    assert truth["seed"] == 7
    assert truth["config"]["overrides"] == ["hydraulics.components.cylinder_valve.loss_coefficient=3.1e9"]


def test_simulate_refuses_bad_effects_and_existing_outputs(run_his, tmp_path, config_path):
    out = tmp_path / "x.h5"
    for args, expect in (
        (["--effect", "warp_drive:force=1"], "warp_drive"),
        (["--effect", "coulomb_friction:force=-3"], "coulomb_friction"),
        (["--effect", "coulomb_friction:speed=3"], "speed"),
    ):
        code, _, err = run_his(
            "simulate", config_path, "--kind", "free-decay", "--mass-config", "1", *args, "--out", out
        )
        assert code == 2 and expect in err and len(err.strip().splitlines()) == 1, err
        assert not out.exists()
    out.write_bytes(b"keep")
    code, _, err = run_his(
        "simulate", config_path, "--kind", "free-decay", "--mass-config", "1", "--out", out
    )
    assert code == 2 and "exists" in err and out.read_bytes() == b"keep"


def test_frequencies_set_the_steps_and_bad_ones_exit_2(run_his, tmp_path, config_path):
    """--frequencies START,STOP,STEP (Hz; unit strings too, 3000 mHz is 3 Hz): the steps at those
    frequencies; a wrong form, order, unit or kind: exit 2, one line naming the option, nothing written."""
    out = tmp_path / "f.h5"
    code, printed, err = run_his("simulate", config_path, "--kind", "stepped-sine", "--mass-config", "4",
                                 "--sample-rate", "200", "--frequencies", "2 Hz,8,3000 mHz", "--out", out)
    assert code == 0, err
    rec = read_recording(out)
    assert "3 steps" in printed and [s.frequency_hz for s in rec.steps] == pytest.approx([2.0, 5.0, 8.0])
    for kind, value in (("stepped-sine", "2,8"), ("stepped-sine", "8,2,1"), ("stepped-sine", "2,8,0"),
                        ("stepped-sine", "2 kg,8,1"), ("free-decay", "2,8,1")):
        bad = tmp_path / "bad.h5"
        code, _, err = run_his("simulate", config_path, "--kind", kind, "--mass-config", "4",
                               "--frequencies", value, "--out", bad)
        assert code == 2 and "--frequencies" in err and len(err.strip().splitlines()) == 1, (value, err)
        assert not bad.exists()
    from hiscli import api
    from hiscli.errors import InputError

    with pytest.raises(InputError, match="--frequencies"):  # the api, like the CLI, on a vehicle config
        api.simulate(config_path.parents[0] / "vehicles" / "fullcar-roll-his.yaml", kind="stepped-sine",
                     drive="roll", frequencies="1,2,1")


@pytest.mark.slow
def test_theory2_recovers_the_simulated_kv_and_ignores_the_truth(run_his, sweep, tmp_path, config_path):
    code, out1, err = run_his("fit-forced", config_path, sweep, "--no-figures", "--out", tmp_path / "a")
    assert code == 0, err
    s1 = json.loads((tmp_path / "a" / "summary.json").read_text())
    from _results_helpers import load_checked

    from hiscli.fitting.results import FitForcedResult

    res = load_checked(tmp_path / "a" / "summary.json", FitForcedResult,
                       {"theory2": ("k_v", "epsilon"), "theory1": ("k_v", "epsilon")})
    assert res.table().k_v.iloc[0] == s1["recordings"][0]["k_v"]
    assert s1["theory2"]["k_v"] == pytest.approx(3.1e9, rel=0.03)
    assert s1["theory1"]["k_v"] == pytest.approx(2.665e9)
    assert s1["theory2"]["epsilon"] < s1["theory1"]["epsilon"]
    # deleting the truth sidecar changes nothing
    moved = tmp_path / "copy"
    moved.mkdir()
    shutil.copy(sweep, moved / sweep.name)
    assert not (moved / "as20.truth.json").exists()
    code, _, _ = run_his("fit-forced", config_path, moved / sweep.name, "--no-figures",
                         "--out", tmp_path / "b")
    s2 = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert s2["theory2"] == s1["theory2"] and s2["theory1"] == s1["theory1"]


@pytest.mark.slow
def test_fit_forced_output_csv_reads_back_to_the_same_fit(run_his, sweep, tmp_path, config_path):
    """The measured transmissibility CSV fit-forced writes (measured_*.csv: setup meta, σ) is an input:
    fitting it again gives the same k_v, ε and noise ε as the recording did."""
    code, _, err = run_his("fit-forced", config_path, sweep, "--no-figures", "--out", tmp_path / "a")
    assert code == 0, err
    s1 = json.loads((tmp_path / "a" / "summary.json").read_text())
    csv = tmp_path / "a" / s1["recordings"][0]["measured_csv"]
    text = csv.read_text()
    assert "# synthetic: True\n" in text and "# amplitude_m: " in text
    code, _, err = run_his("fit-forced", config_path, csv, "--no-figures", "--out", tmp_path / "b")
    assert code == 0, err
    s2 = json.loads((tmp_path / "b" / "summary.json").read_text())
    for key in ("k_v", "epsilon"):
        assert s2["theory2"][key] == pytest.approx(s1["theory2"][key], rel=1e-9)
    n1, n2 = (s["theory2"]["epsilon_noise"] for s in (s1, s2))
    assert n1 is not None and n2 == pytest.approx(n1, rel=1e-12)


@pytest.mark.parametrize(
    "label,fn,expect",
    [
        ("no frequency", lambda f: f["steps/003"].attrs.__delitem__("frequency_Hz"), "frequency_Hz"),
        (
            "duplicate frequency",
            lambda f: f["steps/004"].attrs.__setitem__("frequency_Hz", f["steps/003"].attrs["frequency_Hz"]),
            "duplicate",
        ),
        ("nan samples", lambda f: f["steps/005/acceleration"].__setitem__((10, 1), np.nan), "NaN"),
        (
            "no wheel channel",
            lambda f: f.attrs.__setitem__(
                "channels", np.array(["sprung_left", "sprung_right", "wheel_left", "wheel_x"], dtype="S")
            ),
            "wheel",
        ),
        (
            "frequency outside the data",
            lambda f: f["steps/006"].attrs.__setitem__("frequency_Hz", 400.0),
            "Nyquist",
        ),
    ],
)
def test_fit_forced_bad_recordings_exit_2(
    run_his, sweep, tmp_path, config_path, label, fn, expect, broken_copy
):
    bad = broken_copy(sweep, tmp_path / "bad.h5", fn)
    code, _, err = run_his("fit-forced", config_path, bad, "--out", tmp_path / "o")
    assert code == 2, (label, err)
    assert len(err.strip().splitlines()) == 1 and expect in err and "bad.h5" in err, err
    assert not (tmp_path / "o").exists()


def test_fit_forced_csv_missing_columns_exit_2(run_his, tmp_path, config_path):
    p = tmp_path / "t.csv"
    p.write_text(
        "# arrangement: anti-oppositional\n# mass_config: 4\n# mean_pressure_Pa: 2e6\n"
        "frequency_Hz,wheel_right,bounce\n1,0.1,0.2\n2,0.2,0.3\n3,0.3,0.2\n"
    )
    code, _, err = run_his("fit-forced", config_path, p, "--out", tmp_path / "o")
    assert code == 2 and "roll" in err and len(err.strip().splitlines()) == 1, err


def test_theory2_on_every_nominal_sweep_within_3_percent(cfg):
    """Acceptance of Theory 2 on the committed nominal sweeps (simulated with k_v = 2.665e9): both
    arrangements at 15, 20 and 25 bar; the noise part of ε is estimated from the data and reported."""
    from pathlib import Path

    from hiscli.cli.common import load_forced
    from hiscli.fitting.forced import fit_theory2

    sweeps = sorted((Path(__file__).resolve().parents[1] / "rig_data" / "nominal").glob("stepped-sine_*.h5"))
    assert len(sweeps) == 6
    for p in sweeps:
        fit = fit_theory2(cfg, [load_forced(p)])
        assert fit.k_v == pytest.approx(2.665e9, rel=0.03), p.name
        assert fit.noise_epsilon is not None and fit.epsilon > fit.noise_epsilon  # the gas law shows
