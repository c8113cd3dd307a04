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
    assert [e.impulse_station for e in rec.events] == rec.stations * 4  # four rounds (`vehicle_pushes`)
    for e in rec.events:  # the body moves most where it was pushed (at its strut top)
        body = rec.columns(e.acceleration, "body")
        assert rec.stations[int(np.argmax(np.abs(body).max(axis=0)))] == e.impulse_station
    for c in ("left_bore", "right_bore"):  # the junctions at the mean pressure before the first push
        pre = rec.channel(rec.events[0].acceleration, f"pressure_{c}")[:50]
        assert rec.unit(f"pressure_{c}") == "Pa" and abs(pre.mean() - 18e5) < 100.0
    truth = json.loads(out.with_suffix(".truth.json").read_text())
    assert truth["seed"] == 3 and [ev["station"] for ev in truth["events"]] == rec.stations * 4
    assert "18 bar" in stdout and "16 pushes" in stdout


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
    (["--kind", "free-decay", "--effect", "coulomb_friction:force=-3"], "--effect"),  # impossible value
    (["--kind", "free-decay", "--set", "stations.fl.spring.stifness=1"], "stations.fl.spring.stifness"),
])
def test_bad_input_is_one_line_exit_2(run_his, tmp_path, args, option):
    out = tmp_path / "x.h5"
    code, _, err = run_his("simulate", ROLL, *args, "--out", out)
    assert code == 2 and option in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists() and not out.with_suffix(".truth.json").exists()


def test_a_recalibration_sets_one_circuits_key_under_a_shared_anchor(run_his, tmp_path):
    """The example cars' circuits share one accumulator by a YAML anchor (`&acc`/`*acc`); `--set` on one
    circuit's gas volume changes that circuit only (the simulated truth's mean gas volumes, V_0 p_0/p_m)."""
    out = tmp_path / "d.h5"
    code, _, err = run_his("simulate", ROLL, "--kind", "free-decay", "--sample-rate", "200",
                           "--set", "circuits.left_bore.accumulator.gas_volume=0.3 L", "--out", out)
    assert code == 0, err
    circ = json.loads(out.with_suffix(".truth.json").read_text())["setup"]["circuits"]
    ratio = (10e5 + 101325) / (20e5 + 101325)  # isothermal charging from the 10 bar precharge to 20 bar
    assert circ["left_bore"]["mean_gas_volume_m3"] == pytest.approx(0.3e-3 * ratio)
    assert circ["right_bore"]["mean_gas_volume_m3"] == pytest.approx(0.4e-3 * ratio)


def test_a_law_without_a_vehicle_form_is_refused():
    """A rig law on a hook the post rig has no vehicle form of (a chamber bypass, indexed by the half-car's
    four chambers) is refused, naming it, not ignored."""
    from hiscli.config.topology import load_vehicle_config
    from hiscli.effects.base import RigLaw
    from hiscli.errors import InputError
    from hiscli.rig.post.experiments import post_free_decay

    with pytest.raises(InputError, match="leak.*chamber bypass"):
        post_free_decay(load_vehicle_config(ROLL), laws={"leak": RigLaw(chamber_bypass=((0, 1, 1e-12),))})
