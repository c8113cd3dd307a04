"""Recording format version 3 (specs/recording-format.md, "Version 3"): vehicles on a post rig.  Round
trips, refusal of every defect with one line naming the object, versions 1 and 2 still read, the named drive
patterns, and the body kinematics (exact on synthetic rigid-body motion)."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from hiscli.analysis.body import body_motion, recording_body_motion, resolves_pitch
from hiscli.config.topology import load_vehicle_config
from hiscli.errors import InputError
from hiscli.io import (
    Recording,
    Step,
    VehicleEvent,
    VehicleRecording,
    VehicleRun,
    VehicleStep,
    drive_pattern,
    read_recording,
    station_positions,
    write_recording,
)

FS = 200.0
STATIONS = ["fl", "fr", "rl", "rr"]
CHANNELS = [*(f"body_{s}" for s in STATIONS), *(f"wheel_{s}" for s in STATIONS),
            *(f"drive_{s}" for s in STATIONS), "pressure_left_bore"]
ROLL = {"fl": 1.0, "fr": -1.0, "rl": 1.0, "rr": -1.0}
FULLCAR = "configs/vehicles/fullcar-roll-his.yaml"
HALFCAR = "configs/vehicles/uts-halfcar-topology.yaml"


def sweep(**kw) -> VehicleRecording:
    rng = np.random.default_rng(5)
    steps = [VehicleStep(rng.normal(size=(240, len(CHANNELS))), f, 0.004, dict(ROLL)) for f in (2.0, 5.0)]
    args = dict(kind="stepped-sine", vehicle="passenger car", stations=list(STATIONS), dampers_installed=True,
                sample_rate_Hz=FS, channels=list(CHANNELS), circuit_pressures_Pa=[2e6, 1.5e6], steps=steps,
                attrs={"synthetic": True, "description": "test"})
    return VehicleRecording(**(args | kw))


def decays() -> VehicleRecording:
    rng = np.random.default_rng(6)
    chans = CHANNELS[:8]
    events = [VehicleEvent(rng.normal(size=(128, 8)), s, 0.1 if s == "fl" else None) for s in STATIONS]
    return VehicleRecording(kind="free-decay", vehicle="passenger car", stations=list(STATIONS),
                            dampers_installed=True, sample_rate_Hz=FS, channels=chans, mean_pressure_Pa=2e6,
                            events=events)


def test_round_trip_stepped_sine(tmp_path):
    rec = sweep()
    write_recording(rec, tmp_path / "s.h5")
    with h5py.File(tmp_path / "s.h5") as f:
        assert f.attrs["format_version"] == 3 and "mass_config" not in f.attrs
        assert json.loads(f["steps/000"].attrs["drive_pattern"]) == {"fl": 1, "fr": -1, "rl": 1, "rr": -1}
    back = read_recording(tmp_path / "s.h5")
    assert isinstance(back, VehicleRecording) and back.format_version == 3
    assert back.stations == STATIONS and back.channels == CHANNELS and back.vehicle == "passenger car"
    assert back.circuit_pressures_Pa == [2e6, 1.5e6] and back.mean_pressure_Pa is None
    assert back.circuit_pressures(["left_bore", "right_bore"]) == {"left_bore": 2e6, "right_bore": 1.5e6}
    assert back.attrs == {"synthetic": True, "description": "test"} and back.synthetic
    for a, b in zip(rec.steps, back.steps, strict=True):
        np.testing.assert_array_equal(a.acceleration, b.acceleration)
        assert (b.frequency_hz, b.amplitude_m, b.drive_pattern) == (a.frequency_hz, a.amplitude_m, ROLL)
    assert back.stations_with("drive") == STATIONS
    np.testing.assert_array_equal(back.columns(back.steps[0].acceleration, "wheel"),
                                  rec.steps[0].acceleration[:, 4:8])
    with pytest.raises(InputError, match="circuit_pressures_Pa holds 2 pressures, but the vehicle has 1"):
        back.circuit_pressures(["only"])


def test_round_trip_free_decay_and_broadband_with_units(tmp_path):
    rec = decays()
    write_recording(rec, tmp_path / "d.h5")
    back = read_recording(tmp_path / "d.h5")
    assert [e.impulse_station for e in back.events] == STATIONS
    assert [e.impulse_time_s for e in back.events] == [0.1, None, None, None]
    assert back.mean_pressure_Pa == 2e6 and back.circuit_pressures(["a", "b"]) == {"a": 2e6, "b": 2e6}
    rng = np.random.default_rng(7)
    runs = [VehicleRun(rng.normal(size=(4000, len(CHANNELS))), "random", (0.5, 20.0), 2e-3, {"fl": 1})]
    units = ["g"] * 8 + ["mm"] * 4 + ["bar"]
    bb = sweep(kind="broadband", steps=[], runs=runs, channel_units=units)
    write_recording(bb, tmp_path / "b.h5")
    back = read_recording(tmp_path / "b.h5")
    got, raw = back.runs[0].acceleration, runs[0].acceleration
    np.testing.assert_allclose(got[:, 0], raw[:, 0] * 9.80665, rtol=1e-15)  # g0, not the gram
    np.testing.assert_allclose(got[:, 8], raw[:, 8] * 1e-3, rtol=1e-15)
    np.testing.assert_allclose(got[:, 12], raw[:, 12] * 1e5, rtol=1e-15)
    assert back.channel_units == ["m/s^2"] * 8 + ["m"] * 4 + ["Pa"]
    assert back.runs[0].drive_pattern == {"fl": 1.0} and back.runs[0].band_hz == (0.5, 20.0)


def test_versions_1_and_2_still_read(tmp_path):
    from tests.test_recording_v2 import sine_v2

    rng = np.random.default_rng(1)
    v1 = Recording(kind="stepped-sine", arrangement="none", dampers_installed=False, mass_config=1,
                   mean_pressure_Pa=0.0, sample_rate_Hz=FS,
                   channels=["sprung_left", "sprung_right", "wheel_left", "wheel_right"],
                   sprung_sensor_offset_m=0.45, steps=[Step(rng.normal(size=(240, 4)), 2.0, 0.005)])
    for rec, version in ((v1, 1), (sine_v2(), 2)):
        write_recording(rec, tmp_path / f"v{version}.h5")
        back = read_recording(tmp_path / f"v{version}.h5")
        assert isinstance(back, Recording) and back.mass_config == rec.mass_config
        with h5py.File(tmp_path / f"v{version}.h5") as f:
            assert f.attrs["format_version"] == version


def _set(name, value):
    def edit(f):
        f.attrs[name] = value
    return edit


def _member(path, name, value):
    def edit(f):
        if value is None:
            del f[path].attrs[name]
        else:
            f[path].attrs[name] = value
    return edit


def _delete(name):
    def edit(f):
        del f.attrs[name]
    return edit


def _both_pressures(f):
    f.attrs["mean_pressure_Pa"] = 2e6


def _channels(names):
    return _set("channels", np.array(names, dtype=h5py.string_dtype()))


DEFECTS = [  # (edit of a valid file, the object named, the words of the message)
    (_delete("vehicle"), "", "root attribute vehicle is missing"),
    (_delete("stations"), "", "root attribute stations is missing"),
    (_set("stations", np.array(["fl", "fl", "rl", "rr"], dtype=h5py.string_dtype())), "",
     "stations names 'fl' more than once"),
    (_set("stations", np.array(["fl", "front right", "rl", "rr"], dtype=h5py.string_dtype())), "",
     "not a station name"),
    (_set("format_version", 4), "", "format_version is 4, not supported (this version reads 1, 2, 3)"),
    (_set("kind", "chirp"), "", "root attribute kind is 'chirp'"),
    (_delete("circuit_pressures_Pa"), "", "neither given"),
    (_both_pressures, "", "both given"),
    (_set("circuit_pressures_Pa", np.array([2e6, -1.0])), "", "circuit_pressures_Pa holds -1.0"),
    (_set("circuit_pressures_Pa", "20 bar"), "", "circuit_pressures_Pa must be a 1-D array of numbers"),
    (_channels(["body_xx", *CHANNELS[1:]]), "", "holds 'body_xx', but 'xx' is not one of the root attribute "
                                                "stations"),
    (_channels(["c0", "c1", "c2", "c3", *CHANNELS[4:]]), "", "holds no body_<station> channel"),
    (_channels([*CHANNELS[:-2], "drive_rr", "drive_rr"]), "", "names channel 'drive_rr' more than once"),
    (_set("channel_units", np.array(["m"] + ["m/s^2"] * 7 + ["m"] * 4 + ["Pa"], dtype=h5py.string_dtype())),
     "", "channel_units of channel body_fl is 'm', which is not an acceleration unit"),
    (_member("steps/001", "drive_pattern", None), ":/steps/001", "attribute drive_pattern is missing"),
    (_member("steps/001", "drive_pattern", "{fl: 1}"), ":/steps/001", "drive_pattern is not JSON"),
    (_member("steps/001", "drive_pattern", "[1, -1]"), ":/steps/001", "must be a JSON object"),
    (_member("steps/001", "drive_pattern", '{"xx": 1}'), ":/steps/001", "names 'xx', not one of the root"),
    (_member("steps/001", "drive_pattern", '{"fl": "one"}'), ":/steps/001", "the gain of fl is 'one'"),
    (_member("steps/001", "drive_pattern", '{"fl": 0}'), ":/steps/001", "moves no post"),
    (_member("steps/000", "frequency_Hz", 150.0), ":/steps/000", "not below the Nyquist frequency"),
    (_member("steps/000", "amplitude_m", None), ":/steps/000", "attribute amplitude_m is missing"),
]


@pytest.mark.parametrize(("edit", "obj", "words"), DEFECTS, ids=[d[2][:40] for d in DEFECTS])
def test_every_defect_is_refused_naming_the_object(tmp_path, edit, obj, words):
    path = tmp_path / "bad.h5"
    write_recording(sweep(), path)
    with h5py.File(path, "a") as f:
        edit(f)
    with pytest.raises(InputError) as info:
        read_recording(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}{obj}: ") and words in msg and "\n" not in msg


def test_drive_channel_of_every_driven_post_and_impulse_station(tmp_path):
    chans = [c for c in CHANNELS if c != "drive_rr"]
    rec = sweep(channels=chans, steps=[VehicleStep(np.zeros((240, len(chans))) + 1.0, 2.0, 0.004, ROLL)])
    with pytest.raises(InputError, match=r"s\.h5:/steps/000: attribute drive_pattern moves post rr, but "
                                         "root attribute channels has no drive_rr"):
        write_recording(rec, tmp_path / "s.h5")
    assert not (tmp_path / "s.h5").exists()  # nothing written
    write_recording(decays(), tmp_path / "d.h5")
    with h5py.File(tmp_path / "d.h5", "a") as f:
        f["events/002"].attrs["impulse_station"] = "front"
    with pytest.raises(InputError, match=r"d\.h5:/events/002: attribute impulse_station is 'front', "
                                         "expected one of fl, fr, rl, rr"):
        read_recording(tmp_path / "d.h5")


def test_writer_refuses_a_member_of_the_wrong_kind(tmp_path):
    rec = decays()
    rec.events[1] = VehicleStep(rec.events[1].acceleration, 2.0, 1e-3, {"fl": 1})
    with pytest.raises(InputError, match=r":/events/001: is a VehicleStep; a free-decay recording holds "
                                         "VehicleEvents"):
        write_recording(rec, tmp_path / "x.h5")


# ------------------------------------------------------------------------------------------ drive patterns
def test_named_drive_patterns_from_the_positions():
    pos = station_positions(load_vehicle_config(FULLCAR))
    assert drive_pattern("bounce", pos) == {"fl": 1, "fr": 1, "rl": 1, "rr": 1}
    assert drive_pattern("roll", pos) == {"fl": 1, "fr": -1, "rl": 1, "rr": -1}
    assert drive_pattern("pitch", pos) == {"fl": 1, "fr": 1, "rl": -1, "rr": -1}
    assert drive_pattern("warp", pos) == {"fl": 1, "fr": -1, "rl": -1, "rr": 1}
    assert drive_pattern("rl", pos) == {"rl": 1.0}
    # the spec names the corners; a layout listed in another order and with other names gets the same law
    odd = {"a": (-1.4, -0.7), "b": (1.2, 0.8), "c": (1.2, -0.8), "d": (-1.4, 0.7)}
    assert drive_pattern("warp", odd) == {"a": 1, "b": 1, "c": -1, "d": -1}
    with pytest.raises(InputError, match=r"--drive: unknown drive pattern 'heave' \(expected bounce, roll, "
                                         "pitch, warp or a station: fl, fr, rl, rr\\)"):
        drive_pattern("heave", pos)
    half = station_positions(load_vehicle_config(HALFCAR))
    assert drive_pattern("roll", half) == {"left": 1, "right": -1}
    with pytest.raises(InputError, match="drive pattern 'pitch' needs stations in front of"):
        drive_pattern("pitch", half)


# -------------------------------------------------------------------------------------- body kinematics
def test_body_kinematics_exact_on_rigid_motion():
    """Synthetic rigid-body motion z_b,i = z + y_i φ − x_i θ (hiscli.model.vehicle's convention, checked
    against the model's own body-point rows P_i) comes back exactly, from 4 stations (least squares) and
    from 3 (a solve)."""
    from hiscli.model.vehicle import vehicle_from_config

    cfg = load_vehicle_config(FULLCAR)
    pos = station_positions(cfg)
    veh = vehicle_from_config(cfg)
    rng = np.random.default_rng(8)
    z, phi, theta = rng.normal(size=(3, 500)) * [[1e-2], [1e-2], [5e-3]]
    y = np.zeros((500, len(veh.dof)))
    y[:, :3] = np.column_stack([z, phi, theta])
    zb = y @ veh.P.T  # (500, 4): the model's body points
    for stations in (STATIONS, ["fl", "fr", "rr"]):
        cols = [STATIONS.index(s) for s in stations]
        m = body_motion(zb[:, cols], stations, pos)
        np.testing.assert_allclose(m.bounce, z, rtol=0, atol=1e-15)
        np.testing.assert_allclose(m.roll, phi, rtol=0, atol=1e-14)
        np.testing.assert_allclose(m.pitch, theta, rtol=0, atol=1e-14)
        assert np.max(np.abs(m.residual)) < 1e-15
    # complex amplitudes alike (the map is linear); a flexing body leaves a residual orthogonal to A
    c = zb[:3] * (1 + 0.5j)
    m = body_motion(c, STATIONS, pos)
    np.testing.assert_allclose(m.roll, phi[:3] * (1 + 0.5j), atol=1e-14)
    warp = np.array([1.0, -1.0, -1.0, 1.0]) * 1e-3  # not rigid: all of it (projected) stays in the residual
    m = body_motion(zb[0] + warp, STATIONS, pos)
    assert np.linalg.norm(m.residual) > 0.5e-3


def test_body_kinematics_roll_plane_and_refusals(tmp_path):
    half = station_positions(load_vehicle_config(HALFCAR))
    assert not resolves_pitch(["left", "right"], half)
    yl, yr = half["left"][1], half["right"][1]
    m = body_motion(np.array([0.01 + yl * 0.02, 0.01 + yr * 0.02]), ["left", "right"], half)
    assert m.pitch is None and abs(m.bounce - 0.01) < 1e-15 and abs(m.roll - 0.02) < 1e-14
    pos = {"fl": (1.1, 0.7), "rl": (-1.4, 0.7), "fr": (1.1, -0.7)}
    with pytest.raises(InputError, match="body channels at fl, rl cannot separate bounce and roll"):
        body_motion(np.zeros(2), ["fl", "rl"], pos)
    with pytest.raises(InputError, match="cannot separate bounce, roll and pitch: that needs three stations"):
        body_motion(np.zeros(2), ["fl", "fr"], pos, pitch=True)
    # from a recording's body channels (accelerations in, angular accelerations out)
    rec = sweep()
    data = rec.steps[0].acceleration
    full = station_positions(load_vehicle_config(FULLCAR))
    m = recording_body_motion(rec, data, full)
    ref = body_motion(data[:, :4], STATIONS, full)
    np.testing.assert_array_equal(m.pitch, ref.pitch)
