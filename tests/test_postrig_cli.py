"""`his simulate VEHICLE.yaml` (issue 27): the four-post rig through the CLI writes a format-3 recording that
the reader accepts, with its truth beside it; bad input is one line and exit 2, nothing written."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hiscli.io import VehicleRecording, read_recording

VEHICLES = Path(__file__).resolve().parents[1] / "configs" / "vehicles"
ROLL = VEHICLES / "fullcar-roll-his.yaml"
PITCH = VEHICLES / "fullcar-roll-pitch-his.yaml"


def test_free_decay_pushes_each_station(run_his, tmp_path):
    out = tmp_path / "decay.h5"
    code, stdout, err = run_his("simulate", ROLL, "--kind", "free-decay", "--pressure", "18 bar",
                                "--seed", "3", "--sample-rate", "200", "--extra-channels", "pressure",
                                "--out", out)
    assert code == 0, err
    rec = read_recording(out)
    assert isinstance(rec, VehicleRecording) and rec.format_version == 3 and rec.kind == "free-decay"
    assert rec.mean_pressure_Pa == pytest.approx(18e5) and rec.stations == ["fl", "fr", "rl", "rr"]
    assert [e.impulse_station for e in rec.events] == rec.stations
    for e in rec.events:  # the body moves most where it was pushed (at its strut top)
        body = rec.columns(e.acceleration, "body")
        assert rec.stations[int(np.argmax(np.abs(body).max(axis=0)))] == e.impulse_station
    for c in ("left_bore", "right_bore"):  # the junctions at the mean pressure before the first push
        pre = rec.channel(rec.events[0].acceleration, f"pressure_{c}")[:50]
        assert rec.unit(f"pressure_{c}") == "Pa" and abs(pre.mean() - 18e5) < 100.0
    truth = json.loads(out.with_suffix(".truth.json").read_text())
    assert truth["seed"] == 3 and [ev["station"] for ev in truth["events"]] == rec.stations
    assert "18 bar" in stdout and "4 pushes" in stdout


def test_stepped_sine_one_post_and_circuit_pressures(run_his, tmp_path):
    out = tmp_path / "sweep.h5"
    code, _, err = run_his("simulate", PITCH, "--kind", "stepped-sine", "--drive", "rl",
                           "--pressure", "15 bar", "--set", "circuits.fl_rr.mean_pressure=25 bar",
                           "--sample-rate", "100", "--out", out)
    assert code == 0, err
    rec = read_recording(out)
    assert rec.kind == "stepped-sine" and len(rec.steps) == 79  # 0.5–20 Hz in 0.25 Hz
    assert rec.circuit_pressures_Pa == pytest.approx([25e5, 15e5, 15e5, 15e5])  # --set keeps its circuit's
    assert all(s.drive_pattern == {"rl": 1.0} for s in rec.steps)
    assert rec.stations_with("drive") == ["rl"]
    drive = rec.channel(rec.steps[10].acceleration, "drive_rl")
    assert np.abs(drive).max() == pytest.approx(2.6e-3, rel=1e-3)  # the default amplitude, steady state


@pytest.mark.parametrize("args, option", [
    (["--kind", "stepped-sine", "--drive", "front_left"], "--drive"),  # no such station nor pattern
    (["--kind", "free-decay", "--mass-config", "2"], "--mass-config"),  # a half-car option
    (["--kind", "free-decay", "--arrangement", "anti-synchronous"], "--arrangement"),
    (["--kind", "free-decay", "--pressure", "5 bar"], "--pressure"),  # below the 10 bar precharge
    (["--kind", "stepped-sine"], "--drive"),  # a sweep needs a pattern
    (["--kind", "free-decay", "--extra-channels", "drive"], "--extra-channels"),  # drive_<station> always
    (["--kind", "free-decay", "--effect", "top_mount_compliance:stiffness=1e6"], "--effect"),  # no post form
    (["--kind", "free-decay", "--set", "stations.fl.spring.stifness=1"], "stations.fl.spring.stifness"),
])
def test_bad_input_is_one_line_exit_2(run_his, tmp_path, args, option):
    out = tmp_path / "x.h5"
    code, _, err = run_his("simulate", ROLL, *args, "--out", out)
    assert code == 2 and option in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists() and not out.with_suffix(".truth.json").exists()
