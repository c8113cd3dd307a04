"""Pressures keep their mean (specs/daq-import.md): stored as gauge Pa (absolute input converted with
`absolute: true`), never de-meaned, the mean checked against setup.mean_pressure (warning > 10 %, error
> 30 %).  Synthetic records (tests/_import_helpers.py) with a circuit pressure of known mean, written by
pandas; reference: that mean, and 1 atm = 101325 Pa."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from _import_helpers import forced_map, free_map, pushes, steps, write_csv

from hiscli.io.recording import read_recording


def _free(tmp_path, bar, absolute=False, setup_bar=10.0):
    t, chans, _ = pushes(n_push=3)
    rng = np.random.default_rng(1)
    p = bar * 1e5 + 0.05e5 * chans["sprung_left"] + 200.0 * rng.standard_normal(t.size)  # Pa, as bar below
    write_csv(tmp_path / "rec.csv", t, {**chans, "P_A": p / 1e5})
    m = free_map(tmp_path / "map.yaml")
    d = yaml.safe_load(m.read_text())
    d["channels"]["pressure_A"] = {"from": "P_A", "unit": "bar", **({"absolute": True} if absolute else {})}
    d["setup"]["mean_pressure"] = f"{setup_bar} bar"
    m.write_text(yaml.safe_dump(d))
    return m, tmp_path / "rec.csv", p


def _pressure(rec):
    i = rec.channels.index("pressure_A")
    return np.concatenate([e.acceleration[:, i] for e in rec.events]), rec.unit("pressure_A")


def test_a_pressure_keeps_its_mean_in_gauge_pa(run_his, tmp_path):
    m, src, p = _free(tmp_path, 10.0)
    code, _, err = run_his("import", m, src, "--out", tmp_path / "rec.h5")
    assert code == 0, err
    x, unit = _pressure(read_recording(tmp_path / "rec.h5"))
    assert unit == "Pa" and x.mean() == pytest.approx(10e5, rel=1e-3)  # not de-meaned
    doc = json.loads((tmp_path / "rec.h5.import.json").read_text())
    (c,) = [c for c in doc["checks"] if c["check"] == "pressure"]
    assert c["severity"] == "info" and "% off setup.mean_pressure 10 bar" in c["message"]


def test_an_absolute_pressure_is_stored_as_gauge(run_his, tmp_path):
    m, src, _ = _free(tmp_path, 10.0 + 1.01325, absolute=True)
    code, _, err = run_his("import", m, src, "--out", tmp_path / "rec.h5")
    assert code == 0, err
    x, _ = _pressure(read_recording(tmp_path / "rec.h5"))
    assert x.mean() == pytest.approx(10e5, rel=1e-3)


def test_a_mean_15_percent_off_is_a_warning(run_his, tmp_path):
    m, src, _ = _free(tmp_path, 11.5)
    code, _, err = run_his("import", m, src, "--out", tmp_path / "rec.h5")
    assert code == 0, err
    assert "his: warning:" in err
    assert "pressure_A: mean 11.5 bar (gauge) is +15 % off setup.mean_pressure" in err


def test_a_mean_40_percent_off_is_an_error(run_his, tmp_path):
    m, src, _ = _free(tmp_path, 14.0)
    code, _, err = run_his("import", m, src, "--out", tmp_path / "rec.h5")
    assert code == 2 and not (tmp_path / "rec.h5").exists()
    assert "pressure_A: mean 14 bar (gauge) is +40 % off" in err and "absolute: true" in err


def test_a_stepped_sine_pressure_keeps_its_mean(run_his, tmp_path):
    (t, ch), = steps([3.1])[0]
    p = 20e5 + 0.3e5 * np.sin(2 * np.pi * 3.1 * t)
    import pandas as pd
    from _import_helpers import NAMES
    pd.DataFrame({"Time [s]": t, **{NAMES[r]: ch[r] for r in NAMES}, "LVDT": ch["drive"] * 1e3,
                  "P_B": p / 1e5}).to_csv(tmp_path / "rec.csv", index=False)
    m = forced_map(tmp_path / "map.yaml", channels={"pressure_B": {"from": "P_B", "unit": "bar"}})
    code, _, err = run_his("import", m, tmp_path / "rec.csv", "--out", tmp_path / "rec.h5")
    assert code == 0, err
    rec = read_recording(tmp_path / "rec.h5")
    x = rec.steps[0].acceleration[:, rec.channels.index("pressure_B")]
    assert x.mean() == pytest.approx(20e5, rel=1e-3)  # the mean kept
    assert x.std() == pytest.approx(0.3e5 / np.sqrt(2), rel=0.01)  # and the oscillation


def test_the_rigs_own_pressure_channels_through_a_daq_file(run_his, tmp_path, cfg):
    """The virtual rig's circuit pressures as a DAQ writes them (`daq_stepped_sine(pressures=...)`, bar, in
    a CSV with ramps and gaps), imported: each step's pressure transmissibility T_p = −ω² X_p / X_wl within
    1 % of the same steps recorded straight by `simulate_stepped_sine` (a second run of the rig's physics,
    its own noise), and each step's mean that of the direct recording (20 bar, plus 0.28 bar at 3.5 Hz where
the swing is large: the rig's own nonlinearity, in both)."""
    from hiscli.analysis.stepped_sine import process_stepped_sine
    from hiscli.rig.daq import daq_stepped_sine, dump_map, import_map, to_daq, write_daq
    from hiscli.rig.experiments import simulate_stepped_sine

    freqs, both = [1.0, 2.0, 3.5], ("pressure_A", "pressure_B")
    t, ch, _, truth = daq_stepped_sine(cfg, 4, None, 20e5, seed=5, fs=500.0, frequencies_hz=freqs,
                                       pressures=both)
    write_daq("csv", tmp_path / "ss.csv", t, to_daq(ch, t), 500.0)
    setup = {"arrangement": truth["setup"]["arrangement"], "mass_config": 4, "mean_pressure_Pa": 20e5,
             "sprung_sensor_offset_m": 0.6, "dampers_installed": True}
    (tmp_path / "ss.yaml").write_text(dump_map(import_map("csv", "stepped-sine", setup, list(ch), 500.0,
                                                          2.6e-3)))
    assert "P circuit A [bar]" in (tmp_path / "ss.csv").read_text()[:200]
    code, _, err = run_his("import", tmp_path / "ss.yaml", tmp_path / "ss.csv", "--out", tmp_path / "ss.h5")
    assert code == 0, err
    got = process_stepped_sine(read_recording(tmp_path / "ss.h5"))
    direct, _ = simulate_stepped_sine(cfg, 4, None, 20e5, seed=5, fs=500.0, frequencies_hz=freqs,
                                      extra_channels=both)
    ref = process_stepped_sine(direct)
    assert got.pressure_names == ref.pressure_names == both
    np.testing.assert_allclose(got.frequency_hz, freqs, rtol=1e-3)
    assert np.abs(got.pressure / ref.pressure - 1).max() < 0.01
    np.testing.assert_allclose(got.pressure_mean, ref.pressure_mean, rtol=0, atol=100.0)  # within σ_p: kept
    np.testing.assert_allclose(got.pressure_mean[:2], 20e5, rtol=5e-4)  # ... 20 bar where the swing is small
