"""`his fit-free VEHICLE.yaml REC...` end to end on version-3 recordings of synthetic decays made here
(`vehicle_free_helpers`, not the virtual post rig), written with the io's own writer; and its bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from vehicle_free_helpers import CONFIG, FS, synthetic_events, truth_from

from hiscli.config.topology import load_vehicle_config
from hiscli.io.recording import write_recording
from hiscli.io.vehicle_format import VehicleEvent, VehicleRecording
from hiscli.model.vehicle import vehicle_from_config


def write_decays(path, cfg, *, vehicle=None, stations=None, seed=0):
    """A v3 free-decay file of the config's car, one push per station (body channels only)."""
    v = vehicle_from_config(cfg)
    events, channels = synthetic_events(v, truth_from(v.modes()), seed=seed)
    st = list(stations or v.stations)
    rec = VehicleRecording(kind="free-decay", vehicle=vehicle or cfg.name, stations=st,
                           dampers_installed=True, sample_rate_Hz=FS, channels=[f"body_{s}" for s in st],
                           mean_pressure_Pa=float(next(iter(cfg.circuits.values())).mean_pressure),
                           events=[VehicleEvent(e.acceleration, s, None, e.name)
                                   for s, e in zip(st, events, strict=True)],
                           attrs={"synthetic": True})
    assert channels == [f"body_{s}" for s in v.stations]
    write_recording(rec, path)
    return path


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    from hiscli.cli.main import main

    d = tmp_path_factory.mktemp("vfree")
    rec = write_decays(d / "decays.h5", load_vehicle_config(CONFIG))
    out = d / "ff"
    assert main(["fit-free", CONFIG, str(rec), "--out", str(out)]) == 0
    return out


def test_summary_holds_the_modes_and_theory1(fitted):
    """summary.json: each recording's bounce, roll and pitch with standard errors, near the modes the
    data were made with (the model's, with the config's k_v); Theory 1's k_v near the config's 3e9."""
    s = json.loads((fitted / "summary.json").read_text())
    assert s["command"] == "fit-free" and s["kind"] == "vehicle"
    modes = vehicle_from_config(load_vehicle_config(CONFIG)).modes()
    (rec,) = s["recordings"]
    for name in ("bounce", "roll", "pitch"):
        m = rec["modes"][name]
        assert abs(m["omega_n_rad_s"] - modes[name].omega_n) < 4 * m["omega_n_std"], name
        assert abs(m["zeta"] - modes[name].zeta) < 4 * m["zeta_std"], name
    t1 = s["theory1"]
    lo, hi = t1["ci95"]["damper_valve"]
    assert lo < 3e9 < hi and abs(t1["k_v"]["damper_valve"] / 3e9 - 1) < 0.15, t1
    assert len(t1["modes_used"]) == 3 and t1["verdict"] == "ok"
    for f in ("modes.csv", "modes.md", "theory1.csv", "decays_decays.png", "decays_decays.pdf"):
        assert (fitted / f).exists(), f


def test_summary_loads_as_the_typed_result(fitted):
    from hiscli.fitting.results import VehicleFitFreeResult

    r = VehicleFitFreeResult.load(fitted / "summary.json")
    assert list(r.table()["mode"]) == ["bounce", "roll", "pitch"]
    assert np.isfinite(r.theory1.k_v["damper_valve"])
    assert r.plot().axes  # its figure: the modes with their standard errors


def test_half_car_recording_with_a_vehicle_config_exits_2(run_his, tmp_path):
    code, _, err = run_his("fit-free", CONFIG, "rig_data/nominal/free-decay_mc1_ao_10bar.h5", "--out",
                           tmp_path / "o")
    assert code == 2 and "half-car rig recording" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("change, words", [({"vehicle": "another car"}, "records vehicle 'another car'"),
                                           ({"stations": ["fl", "fr", "rl", "rm"]}, "has stations")])
def test_recording_of_another_vehicle_exits_2(run_his, tmp_path, change, words):
    rec = write_decays(tmp_path / "other.h5", load_vehicle_config(CONFIG), **change)
    code, _, err = run_his("fit-free", CONFIG, rec, "--out", tmp_path / "o")
    assert code == 2 and words in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o").exists()


def test_report_shows_the_valve_groups(fitted, run_his, tmp_path):
    code, _, err = run_his("report", fitted, "--out", tmp_path / "rep")
    assert code == 0, err
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "k_v of damper_valve" in md and "Body modes fitted to the decays" in md
    assert "cylinder valves k_v,cyl" not in md  # the half-car's words are not said of a vehicle


def test_a_recording_given_twice_exits_2(run_his, tmp_path):
    rec = write_decays(tmp_path / "d.h5", load_vehicle_config(CONFIG))
    code, _, err = run_his("fit-free", CONFIG, rec, rec, "--out", tmp_path / "o")
    assert code == 2 and "given twice" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o").exists()


def test_vehicle_recording_with_a_half_car_config_exits_2(run_his, tmp_path, config_path):
    rec = write_decays(tmp_path / "d.h5", load_vehicle_config(CONFIG))
    code, _, err = run_his("fit-free", config_path, rec, "--out", tmp_path / "o")
    assert code == 2 and "is a vehicle recording" in err and len(err.strip().splitlines()) == 1, err
