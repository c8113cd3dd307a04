"""`his fit-free` on virtual-rig decays with a known k_v, on the paper's table, and on bad decays."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from hiscli.config import load_config
from hiscli.model import halfcar_from_config

KV = 3.2e9  # not the paper's 2.665e9


@pytest.fixture(scope="module")
def decays(tmp_path_factory, config_path):
    from hiscli.cli.main import main

    d = tmp_path_factory.mktemp("decays")
    for mc in (1, 2, 3):
        code = main(
            [
                "simulate",
                str(config_path),
                "--kind",
                "free-decay",
                "--mass-config",
                str(mc),
                "--pressure",
                "10 bar",
                "--seed",
                str(40 + mc),
                "--set",
                f"hydraulics.components.cylinder_valve.loss_coefficient={KV}",
                "--out",
                str(d / f"mc{mc}.h5"),
            ]
        )
        assert code == 0
    return d


@pytest.fixture(scope="module")
def fitted(decays, tmp_path_factory, config_path) -> Path:
    """`his fit-free` on the three decays, their truth sidecars beside them: run once, read by two tests."""
    from hiscli.cli.main import main

    out = tmp_path_factory.mktemp("fitted") / "ff"
    files = map(str, sorted(decays.glob("*.h5")))
    assert main(["fit-free", str(config_path), *files, "--out", str(out)]) == 0
    return out


@pytest.mark.slow
def test_rig_decays_give_the_model_modes_and_theory1_recovers_kv(fitted, config_path):
    s = json.loads((fitted / "summary.json").read_text())
    truth = load_config(config_path, [f"hydraulics.components.cylinder_valve.loss_coefficient={KV}"])
    for rec in s["recordings"]:
        modes = halfcar_from_config(truth, rec["mass_config"]).modes()
        for name in ("bounce", "roll"):
            got = rec["modes"][name]
            assert got["omega_n_rad_s"] == pytest.approx(modes[name].omega_n, rel=0.01), (rec["file"], name)
            assert got["zeta"] == pytest.approx(modes[name].zeta, rel=0.05), (rec["file"], name)
            assert got["omega_n_std"] > 0 and got["zeta_std"] > 0
    assert s["theory1"]["k_v_cyl"] == pytest.approx(KV, rel=0.05)
    assert abs(s["theory1"]["k_v_cyl"] / 2.665e9 - 1) > 0.1
    for f in (
        "table3.csv",
        "table3.md",
        "table3.tex",
        "zeta_vs_amplitude.png",
        "modes_model_vs_measured.png",
    ):
        assert (fitted / f).stat().st_size > 0


@pytest.mark.slow
def test_paper_table_through_the_cli(run_his, tmp_path, config_path, paper_csv):
    code, out, err = run_his(
        "fit-free",
        config_path,
        paper_csv,
        "--set",
        "hydraulics.cylinder.bore=27 mm",
        "--set",
        "hydraulics.accumulator.gas_volume=200 cm^3",
        "--free",
        "cylinder.bore,accumulator.gas_volume",
        "--out",
        tmp_path / "p",
    )
    assert code == 0, err
    s = json.loads((tmp_path / "p" / "summary.json").read_text())
    from _results_helpers import load_checked

    from hiscli.fitting.results import FitFreeResult

    res = load_checked(tmp_path / "p" / "summary.json", FitFreeResult,
                       {"recordings": ("file", "mass_config", "modes"), "theory1": ("k_v_cyl", "k_v_acc")})
    for r in s["recordings"]:
        for mode in ("bounce", "roll"):
            assert {"omega_n_rad_s", "zeta", "omega_n_std", "zeta_std"} <= set(r["modes"][mode])
    assert res.calibration.params["cylinder.bore"] == s["calibration"]["params"]["cylinder.bore"]
    assert s["calibration"]["params"]["cylinder.bore"] == pytest.approx(0.0301, rel=0.03)
    assert s["calibration"]["params"]["accumulator.gas_volume"] == pytest.approx(241e-6, rel=0.03)


def _set_event(f, name, data):
    del f[f"events/{name}/acceleration"]
    f[f"events/{name}"].create_dataset("acceleration", data=data)


BAD = [
    ("nan samples", lambda f: f["events/002/acceleration"].__setitem__((100, 0), np.nan), "NaN"),
    (
        "missing sprung channel",
        lambda f: f.attrs.__setitem__(
            "channels", np.array(["sprung_left", "body_x", "wheel_left", "wheel_right"], dtype="S")
        ),
        "sprung_right",
    ),
    (
        "no impulse",
        lambda f: _set_event(
            f, "001", np.random.default_rng(0).normal(0, 0.02, f["events/001/acceleration"].shape)
        ),
        "impulse",
    ),
    (
        "too short",
        lambda f: _set_event(f, "003", f["events/003/acceleration"][: int(0.9 * f.attrs["sample_rate_Hz"])]),
        "short",
    ),
    ("clipped", lambda f: _set_event(f, "004", np.clip(f["events/004/acceleration"][()], -0.2, 0.2)), "clip"),
]


@pytest.mark.parametrize("label,fn,expect", BAD, ids=[b[0] for b in BAD])
def test_bad_decays_exit_2_naming_file_and_event(
    run_his, decays, tmp_path, config_path, label, fn, expect, broken_copy
):
    bad = broken_copy(decays / "mc1.h5", tmp_path / "bad.h5", fn)
    code, _, err = run_his("fit-free", config_path, bad, "--out", tmp_path / "o")
    assert code == 2, (label, err)
    line = err.strip()
    assert len(line.splitlines()) == 1 and "bad.h5" in line and expect.lower() in line.lower(), line
    if label != "missing sprung channel":
        assert "/events/" in line, line  # the event at fault is named
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_fit_free_ignores_truth_sidecars(run_his, decays, fitted, tmp_path, config_path):
    files = sorted(decays.glob("*.h5"))
    assert all(f.with_name(f.stem + ".truth.json").exists() for f in files)  # read or not by `fitted`
    bare = tmp_path / "bare"
    bare.mkdir()
    for f in files:
        shutil.copy(f, bare / f.name)
    code2, _, _ = run_his("fit-free", config_path, *sorted(bare.glob("*.h5")), "--no-figures",
                          "--out", tmp_path / "b")
    a = json.loads((fitted / "summary.json").read_text())
    b = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert code2 == 0
    assert a["theory1"] == b["theory1"]
    assert [r["modes"] for r in a["recordings"]] == [r["modes"] for r in b["recordings"]]
