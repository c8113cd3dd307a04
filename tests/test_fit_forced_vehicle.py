"""`his fit-forced VEHICLE.yaml REC...`: transmissibilities of post-rig sweeps (format version 3) against the
drive pattern's reference and Eq. 8 over every output for the valve groups' k_v.

The recordings here are synthetic: the frequency-domain model's steady state (`Vehicle.frf` projected on the
drive pattern, written as time series) plus seeded white noise (tests/vehicle_helpers.py).  The analysis
recovers the model's transmissibilities from them by another path (harmonic fits, body kinematics from the
stations' positions), and the fit recovers the k_v they were made with from another start."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hiscli.analysis.vehicle_sine import process_vehicle_sweep, vehicle_frf
from hiscli.config.topology import load_vehicle_config
from hiscli.errors import InputError
from hiscli.fitting.vehicle_forced import VehicleFRFModel, fit_vehicle_forced, valve_groups, with_valves
from hiscli.io import station_positions, write_recording
from tests.vehicle_helpers import synthetic_sweep

FULLCAR = "configs/vehicles/fullcar-roll-his.yaml"
KV = 3e9  # the config's damper_valve
FREQS = np.geomspace(0.5, 20.0, 18)


@pytest.fixture(scope="module")
def cfg():
    return load_vehicle_config(FULLCAR)


@pytest.fixture(scope="module")
def sweeps(cfg, tmp_path_factory):
    """Roll and pitch sweeps at 15, 20 and 25 bar (synthetic, 1 % noise), written as format-3 files."""
    folder = tmp_path_factory.mktemp("sweeps")
    paths = []
    for i, (pattern, bar) in enumerate((p, b) for p in ("roll", "pitch") for b in (15, 20, 25)):
        path = folder / f"{pattern}_{bar}bar.h5"
        write_recording(synthetic_sweep(cfg, pattern, bar * 1e5, FREQS, seed=10 + i), path)
        paths.append(path)
    return paths


def test_transmissibilities_are_the_models(cfg):
    """Noise-free steady state: every output's T against the reference equals the model's H(jω) g to 1e-9
    (body bounce, roll and pitch by least squares over the four body channels, wheels, phase included)."""
    pos = station_positions(cfg)
    for pattern in ("roll", "pitch", "warp", "fl"):
        rec = synthetic_sweep(cfg, pattern, 20e5, FREQS, noise=0.0)
        res = process_vehicle_sweep(rec, pos)
        assert res.names == ("bounce", "roll", "pitch", "wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr")
        d = vehicle_frf(rec, res, pos, usable_only=False)
        d.names = res.names  # every output, excited or not
        want = VehicleFRFModel(cfg, d).transmissibility({})
        np.testing.assert_allclose(res.T, want, rtol=0, atol=1e-9 * np.abs(want).max())
        assert np.max(res.body_residual) < 1e-9


def test_unexcited_outputs_are_left_out(cfg):
    """A symmetric car in roll: bounce and pitch are noise only (|T| = Rayleigh noise); in pitch, roll."""
    pos = station_positions(cfg)
    for pattern, gone in (("roll", {"bounce", "pitch"}), ("pitch", {"roll"})):
        rec = synthetic_sweep(cfg, pattern, 20e5, FREQS, seed=3)
        d = vehicle_frf(rec, process_vehicle_sweep(rec, pos), pos)
        every = {"bounce", "roll", "pitch", "wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr"}
        assert set(d.names) == every - gone
        assert {e["output"] for e in d.excluded} == gone
        assert d.label() == f"{pattern}, 20 bar"


def test_kv_recovered_from_another_start(cfg, sweeps):
    """Acceptance 3 on synthetic sweeps: started at half the truth (--kv 1.5e9), the joint fit over roll and
    pitch at 15, 20 and 25 bar gives k_v within 1 % of the config's, with a 95 % interval that covers it;
    so does each sweep alone."""
    from hiscli.api import fit_forced

    res = fit_forced(FULLCAR, sweeps, kv=1.5e9)
    t2 = res.theory2
    assert set(t2.groups) == {"damper_valve"} and t2.k_v == t2.groups["damper_valve"].k_v
    assert abs(t2.k_v / KV - 1) < 0.01
    lo, hi = t2.k_v_ci95
    assert lo < KV < hi and (hi - lo) / KV < 0.02
    assert t2.verdict == "ok" and 0.7 < t2.reduced_chi2 < 1.4
    assert res.theory1.k_v == {"damper_valve": 1.5e9} and res.theory1.epsilon > 2 * t2.epsilon
    assert t2.epsilon < 2 * t2.epsilon_noise  # what is left is noise
    for r in res.recordings:
        lo, hi = r.k_v_ci95
        assert abs(r.k_v / KV - 1) < 0.01 and lo < KV < hi, r.setup
    assert [r.drive_pattern for r in res.recordings] == ["roll"] * 3 + ["pitch"] * 3
    assert [r.circuit_pressures_Pa["left_bore"] for r in res.recordings] == [15e5, 20e5, 25e5] * 2


def test_kv_off_the_config_is_found_and_not_covered(cfg, tmp_path):
    """Sweeps made with k_v = 4e9 in a car whose config says 3e9: the fit finds 4e9 (1 %), and its interval
    excludes the config's value."""
    paths = []
    for i, pattern in enumerate(("roll", "pitch")):
        paths.append(tmp_path / f"{pattern}.h5")
        write_recording(synthetic_sweep(cfg, pattern, 20e5, FREQS, seed=40 + i, kv={"damper_valve": 4e9}),
                        paths[-1])
    pos = station_positions(cfg)
    from hiscli.analysis.vehicle_sine import load_vehicle_frf

    fit = fit_vehicle_forced(cfg, [load_vehicle_frf(p, pos) for p in paths])
    kv, (lo, hi) = fit.k_v["damper_valve"], fit.ci["damper_valve"]
    assert abs(kv / 4e9 - 1) < 0.01 and lo < 4e9 < hi and not lo < KV < hi
    assert fit.epsilon_config > 10 * fit.epsilon


def test_circuit_pressures_of_the_recording_are_used(cfg):
    """A sweep with circuits at 15 and 25 bar (`circuit_pressures_Pa`): the model takes each circuit's
    pressure from the recording, and the fit finds k_v (at 20 bar in both, it would not)."""
    pos = station_positions(cfg)
    rec = synthetic_sweep(cfg, "roll", 0.0, FREQS, seed=70, circuit_pressures=[15e5, 25e5])
    d = vehicle_frf(rec, process_vehicle_sweep(rec, pos), pos)
    assert d.label() == "roll, 15/25 bar"
    fit = fit_vehicle_forced(cfg, [d], k_v_start={"damper_valve": 1.5e9})
    lo, hi = fit.ci["damper_valve"]
    assert abs(fit.k_v["damper_valve"] / KV - 1) < 0.01 and lo < KV < hi
    d.vehicle_setup.circuit_pressures_Pa = None
    d.vehicle_setup.mean_pressure_Pa = 20e5
    wrong = fit_vehicle_forced(cfg, [d])
    assert wrong.epsilon > 5 * fit.epsilon and wrong.reduced_chi2 > 5


@pytest.mark.slow  # among make check's longest (2-6 CPU-s); make test runs it
def test_step_covariance_against_monte_carlo(cfg):
    """The covariance of one step's |T| (the reference's error shared by every output, the body's through
    L) against 400 seeded noise draws of the same step: variances and correlations agree, for the outputs
    the drive excites (roll under a pitch input is Rayleigh noise, whose linearised variance is no measure:
    it is left out of the fit, `excited_outputs`)."""
    pos = station_positions(cfg)
    draws, cov = [], None
    for seed in range(400):
        rec = synthetic_sweep(cfg, "pitch", 20e5, [3.0], seed=1000 + seed, noise=0.02)
        res = process_vehicle_sweep(rec, pos)
        draws.append(np.abs(res.T[0]))
        cov = res.covariance[0] if cov is None else cov + res.covariance[0]
    keep = [j for j, nm in enumerate(res.names) if nm != "roll"]
    cov = cov[np.ix_(keep, keep)] / 400
    emp = np.cov(np.array(draws)[:, keep].T)
    np.testing.assert_allclose(np.diag(emp), np.diag(cov), rtol=0.2)  # 400 draws: ±7 % (1σ) on a variance
    sd = np.sqrt(np.diag(cov))
    corr, corr_emp = cov / np.outer(sd, sd), emp / np.outer(sd, sd)
    assert np.max(np.abs(corr - corr_emp)) < 0.2 and np.max(np.abs(corr - np.eye(len(sd)))) > 0.2


def test_two_valve_groups(cfg):
    """Front and rear damper valves as two groups (a copy of the config with the rear branches' valve
    renamed): each fitted, from the sweeps that separate them."""
    comps = dict(cfg.components) | {"rear_valve": cfg.components["damper_valve"]}
    circuits = {}
    for name, c in cfg.circuits.items():
        def rename(b):
            rear = b.chamber.startswith("r")
            return [("rear_valve" if e == "damper_valve" and rear else e) for e in b.elements]

        branches = [b.model_copy(update={"elements": rename(b)}) for b in c.branches]
        circuits[name] = c.model_copy(update={"branches": branches})
    two = cfg.model_copy(update={"components": comps, "circuits": circuits})
    assert valve_groups(two) == ["damper_valve", "rear_valve"]
    truth = {"damper_valve": 2.5e9, "rear_valve": 3.5e9}
    pos = station_positions(two)
    data = []
    for i, pattern in enumerate(("roll", "pitch", "fl", "rr")):
        rec = synthetic_sweep(two, pattern, 20e5, FREQS, seed=60 + i, kv=truth)
        data.append(vehicle_frf(rec, process_vehicle_sweep(rec, pos), pos))
    fit = fit_vehicle_forced(two, data)
    for g, v in truth.items():
        lo, hi = fit.ci[g]
        assert abs(fit.k_v[g] / v - 1) < 0.01 and lo < v < hi, (g, fit.k_v[g], fit.ci[g])
    assert with_valves(two, truth).components["rear_valve"].loss_coefficient == 3.5e9
    assert two.components["rear_valve"].loss_coefficient == KV  # the original is not changed


def test_cli_writes_the_output_folder(run_his, sweeps, tmp_path):
    out = tmp_path / "out"
    code, stdout, err = run_his("fit-forced", FULLCAR, *sweeps[:2], "--kv", "2e9 kg/s/m^4", "--out", out)
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["command"] == "fit-forced" and summary["vehicle"].startswith("passenger car")
    g = summary["theory2"]["groups"]["damper_valve"]
    assert abs(g["k_v"] / KV - 1) < 0.01 and g["k_v_config"] == 2e9
    import pandas as pd

    t = pd.read_csv(out / summary["recordings"][0]["transmissibility_csv"])
    assert {"frequency_Hz", "roll", "roll_std", "roll_theory2", "roll_config", "wheel_fl_theory2"} <= set(t)
    assert len(t) == len(FREQS) and np.allclose(t.roll, t.roll_theory2, rtol=0.05)
    assert (out / "fit_00_roll_15bar.png").is_file() and (out / "valve_fits.csv").is_file()
    assert "damper_valve" in stdout


def test_bad_input_is_one_line(run_his, sweeps, tmp_path):
    from tests.test_recording_v2 import sine_v2

    half = tmp_path / "half.h5"
    write_recording(sine_v2(), half)
    low = tmp_path / "low.h5"  # a sweep at 8 bar: below the accumulators' 10 bar precharge
    write_recording(synthetic_sweep(load_vehicle_config(FULLCAR), "roll", 8e5, FREQS[:6], seed=2), low)
    cases = [([str(half)], "half-car recording; a vehicle config needs vehicle recordings"),
             ([str(low)], "low.h5: circuit left_bore at 8 bar (the recording's mean pressure) is at or below "
                          "its accumulator precharge (10 bar)"),
             ([str(sweeps[0]), "--use-phase"], "--use-phase: not available for a vehicle config"),
             ([str(sweeps[0]), "--free", "cylinders.strut.bore"], "--free: not available")]
    for args, words in cases:
        code, _, err = run_his("fit-forced", FULLCAR, *args, "--out", tmp_path / "o")
        assert code == 2 and words in err and err.count("\n") == 1 and not (tmp_path / "o").exists(), err
    other = load_vehicle_config("configs/vehicles/uts-halfcar-topology.yaml")
    with pytest.raises(InputError, match="root attribute stations names 'fl', not a station of the vehicle"):
        from hiscli.analysis.vehicle_sine import load_vehicle_frf

        load_vehicle_frf(sweeps[0], station_positions(other))
