"""Recording format version 2 (specs/recording-format.md): extra channels with units, broadband runs."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from hiscli.errors import InputError
from hiscli.io.recording import read_recording, version_of, write_recording
from hiscli.io.types import CHANNELS, Recording, Run, Step

FS = 200.0
V2_CHANNELS = ["sprung_left", "drive", "sprung_right", "wheel_left", "pressure_A", "wheel_right",
               "pressure_B"]


def sine_v2(units=None, channels=V2_CHANNELS) -> Recording:
    rng = np.random.default_rng(3)
    steps = [Step(rng.normal(size=(240, len(channels))), f, 0.005) for f in (2.0, 5.0)]
    return Recording(kind="stepped-sine", arrangement="anti-oppositional", dampers_installed=True,
                     mass_config=4, mean_pressure_Pa=2e6, sample_rate_Hz=FS, channels=list(channels),
                     sprung_sensor_offset_m=0.6, steps=steps, channel_units=units)


def broadband(excitation="random") -> Recording:
    rng = np.random.default_rng(4)
    chans = [*CHANNELS, "drive"]
    runs = [Run(rng.normal(size=(4000, 5)), excitation, (0.5, 20.0), 2e-3)]
    return Recording(kind="broadband", arrangement="none", dampers_installed=False, mass_config=1,
                     mean_pressure_Pa=0.0, sample_rate_Hz=FS, channels=chans, sprung_sensor_offset_m=0.6,
                     runs=runs, attrs={"synthetic": True})


def test_round_trip_lvdt_and_pressures(tmp_path):
    rec = sine_v2(units=["m/s^2", "m", "m/s^2", "m/s^2", "Pa", "m/s^2", "Pa"])
    path = tmp_path / "v2.h5"
    write_recording(rec, path)
    with h5py.File(path) as f:
        assert f.attrs["format_version"] == 2
        assert [u.decode() if isinstance(u, bytes) else u for u in f.attrs["channel_units"]][1] == "m"
    back = read_recording(path)
    assert back.channels == V2_CHANNELS and back.channel_units == rec.channel_units
    for a, b in zip(rec.steps, back.steps, strict=True):
        np.testing.assert_array_equal(a.acceleration, b.acceleration)
    step = back.steps[1]
    np.testing.assert_array_equal(back.channel(step.acceleration, "pressure_B"),
                                  rec.steps[1].acceleration[:, 6])
    assert back.has("drive") and back.extra_channels == ["drive", "pressure_A", "pressure_B"]


def test_units_are_converted_to_si_on_read(tmp_path):
    """mm -> m (×1e-3), bar -> Pa (×1e5), kN -> N, g on an accelerometer -> 9.80665 m/s² (not the gram)."""
    chans = [*CHANNELS, "drive", "pressure_A", "force_left", "thermo"]
    rec = sine_v2(units=["g", "m/s^2", "m/s^2", "m/s^2", "mm", "bar", "kN", "degC"], channels=chans)
    write_recording(rec, tmp_path / "u.h5")
    back = read_recording(tmp_path / "u.h5")
    raw, got = rec.steps[0].acceleration, back.steps[0].acceleration
    np.testing.assert_allclose(got[:, 0], raw[:, 0] * 9.80665, rtol=1e-15)
    np.testing.assert_allclose(got[:, 4], raw[:, 4] * 1e-3, rtol=1e-15)
    np.testing.assert_allclose(got[:, 5], raw[:, 5] * 1e5, rtol=1e-15)
    np.testing.assert_allclose(got[:, 6], raw[:, 6] * 1e3, rtol=1e-15)
    np.testing.assert_array_equal(got[:, 7], raw[:, 7])  # unknown channel: kept as stored
    assert back.channel_units == ["m/s^2", "m/s^2", "m/s^2", "m/s^2", "m", "Pa", "N", "degC"]


def test_version_written():
    assert version_of(sine_v2(channels=CHANNELS)) == 1
    assert version_of(sine_v2(channels=CHANNELS, units=["m/s^2"] * 4)) == 2
    assert version_of(sine_v2()) == 2
    assert version_of(broadband()) == 2


def test_v2_without_channel_units_takes_si(tmp_path):
    write_recording(sine_v2(), tmp_path / "a.h5")
    with h5py.File(tmp_path / "a.h5", "a") as f:
        del f.attrs["channel_units"]
    back = read_recording(tmp_path / "a.h5")
    assert back.channel_units == ["m/s^2", "m", "m/s^2", "m/s^2", "Pa", "m/s^2", "Pa"]


@pytest.mark.parametrize("excitation", ["random", "chirp"])
def test_broadband_round_trip(tmp_path, excitation):
    rec = broadband(excitation)
    write_recording(rec, tmp_path / "b.h5")
    back = read_recording(tmp_path / "b.h5")
    assert back.kind == "broadband" and len(back.runs) == 1 and back.members is back.runs
    run = back.runs[0]
    assert (run.excitation, run.band_hz, run.amplitude_m) == (excitation, (0.5, 20.0), 2e-3)
    np.testing.assert_array_equal(run.acceleration, rec.runs[0].acceleration)


def _set(name, value):
    def fn(f):
        if value is None:
            del f.attrs[name]
        else:
            f.attrs[name] = value
    return fn


def _set_run(name, value):
    def fn(f):
        if value is None:
            del f["runs/000"].attrs[name]
        else:
            f["runs/000"].attrs[name] = value
    return fn


def _strs(items):
    return np.array(items, dtype=h5py.string_dtype())


SINE_DEFECTS = [
    ("units-length", _set("channel_units", _strs(["m/s^2"] * 6)),
     "holds 6 units but root attribute channels"),
    ("drive-not-length", _set("channel_units", _strs(["m/s^2", "Pa", "m/s^2", "m/s^2", "Pa", "m/s^2", "Pa"])),
     "channel_units of channel drive is 'Pa', which is not a length"),
    ("pressure-not-pressure", _set("channel_units",
                                   _strs(["m/s^2", "m", "m/s^2", "m/s^2", "N", "m/s^2", "Pa"])),
     "channel_units of channel pressure_A is 'N', which is not a pressure"),
    ("accel-not-accel", _set("channel_units", _strs(["m", "m", "m/s^2", "m/s^2", "Pa", "m/s^2", "Pa"])),
     "channel_units of channel sprung_left is 'm', which is not an acceleration"),
    ("unit-unparsable", _set("channel_units",
                             _strs(["m/s^2", "furlongs^^", "m/s^2", "m/s^2", "Pa", "m/s^2", "Pa"])),
     "channel_units of channel drive is 'furlongs^^', which cannot be read"),
    ("units-not-strings", _set("channel_units", np.arange(7.0)),
     "channel_units of channel sprung_left must be"),
    ("extras-in-v1", _set("format_version", 1), "unknown channel 'drive'"),
]

BROADBAND_DEFECTS = [
    ("broadband-in-v1", _set("format_version", 1), "needs format_version 2"),
    ("no-drive", _set("channels", _strs([*CHANNELS, "pressure_A"])), "lacks drive"),
    ("excitation", _set_run("excitation", "sweep"), "excitation is 'sweep', expected one of random, chirp"),
    ("excitation-missing", _set_run("excitation", None), "attribute excitation is missing"),
    ("band-shape", _set_run("band_Hz", np.array([1.0, 2.0, 3.0])), "band_Hz must be two numbers"),
    ("band-order", _set_run("band_Hz", np.array([20.0, 0.5])), "need 0 < low < high"),
    ("band-nyquist", _set_run("band_Hz", np.array([0.5, 150.0])), "not below the Nyquist frequency"),
    ("amplitude", _set_run("amplitude_m", -1.0), "amplitude_m is -1.0"),
    ("too-short", _set_run("band_Hz", np.array([0.1, 20.0])), "too short for the band's low end"),
]


@pytest.mark.parametrize("mutate, fragment", [d[1:] for d in SINE_DEFECTS], ids=[d[0] for d in SINE_DEFECTS])
def test_v2_sine_defect_is_refused(tmp_path, broken_copy, mutate, fragment):
    write_recording(sine_v2(), tmp_path / "ok.h5")
    bad = broken_copy(tmp_path / "ok.h5", tmp_path / "bad.h5", mutate)
    with pytest.raises(InputError) as err:
        read_recording(bad)
    assert fragment in str(err.value) and str(bad) in err.value.where


@pytest.mark.parametrize("mutate, fragment", [d[1:] for d in BROADBAND_DEFECTS],
                         ids=[d[0] for d in BROADBAND_DEFECTS])
def test_broadband_defect_is_refused(tmp_path, broken_copy, mutate, fragment):
    write_recording(broadband(), tmp_path / "ok.h5")
    bad = broken_copy(tmp_path / "ok.h5", tmp_path / "bad.h5", mutate)
    with pytest.raises(InputError) as err:
        read_recording(bad)
    assert fragment in str(err.value) and str(bad) in err.value.where


def test_writer_refuses_bad_units_and_writes_nothing(tmp_path):
    rec = sine_v2(units=["m/s^2", "bar", "m/s^2", "m/s^2", "Pa", "m/s^2", "Pa"])
    with pytest.raises(InputError, match="channel drive is 'bar'"):
        write_recording(rec, tmp_path / "w.h5")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("case", ["drive-not-length", "band-order"])
def test_cli_exit_2_one_line(tmp_path, broken_copy, run_his, config_path, case):
    if case == "band-order":
        write_recording(broadband(), tmp_path / "ok.h5")
        mutate = dict((d[0], d[1]) for d in BROADBAND_DEFECTS)[case]
    else:
        write_recording(sine_v2(), tmp_path / "ok.h5")
        mutate = dict((d[0], d[1]) for d in SINE_DEFECTS)[case]
    bad = broken_copy(tmp_path / "ok.h5", tmp_path / "bad.h5", mutate)
    code, out, err = run_his("fit-forced", config_path, bad, "--out", tmp_path / "o")
    assert code == 2 and err.count("\n") == 1 and err.startswith(f"his: error: {bad}")
    assert not (tmp_path / "o").exists()


# --------------------------------------- issue 12, acceptance 7: a v2 recording goes through every command


def _numbers(obj, key=""):
    """Every number in a summary.json, in order, except provenance (hashes, times, file names)."""
    if key == "provenance":
        return []
    if isinstance(obj, dict):
        return [x for k, v in obj.items() for x in _numbers(v, k)]
    if isinstance(obj, list):
        return [x for v in obj for x in _numbers(v, key)]
    if isinstance(obj, bool) or not isinstance(obj, (int, float)):
        return []
    return [obj]


@pytest.mark.slow
def test_v2_with_lvdt_and_pressures_goes_through_every_command(run_his, config_path, tmp_path):
    import json

    extra = ["--extra-channels", "drive,pressure_A,pressure_B"]
    sims = {"fd": ["--kind", "free-decay", "--mass-config", "1", "--pressure", "10 bar"],
            "ss": ["--kind", "stepped-sine", "--mass-config", "4", "--pressure", "20 bar",
                   "--sample-rate", "200"]}
    files = {}
    for v, flags in (("v1", []), ("v2", extra)):
        for name, args in sims.items():
            h5 = tmp_path / v / f"{name}.h5"
            code, _, err = run_his("simulate", config_path, *args, *flags, "--seed", "7", "--out", h5)
            assert code == 0, err
            files[v, name] = h5
    rec = read_recording(files["v2", "ss"])
    assert rec.channels == [*CHANNELS, "drive", "pressure_A", "pressure_B"]
    with h5py.File(files["v2", "fd"]) as f:
        assert f.attrs["format_version"] == 2
    with h5py.File(files["v1", "fd"]) as f:
        assert f.attrs["format_version"] == 1
    summaries = {}
    for v in ("v1", "v2"):
        res = tmp_path / f"results-{v}"
        runs = {"fit-free": [files[v, "fd"]], "fit-forced": [files[v, "ss"]],
                "diagnose": [files[v, "ss"], files[v, "fd"]]}
        # v1 is the control whose numbers v2's are compared with: its figures, and a diagnosis (compared with
        # nothing), are every other test's (rig_data/ is format 1); v2's, with the drive and pressures, run
        figures = ["--no-figures"] if v == "v1" else []
        if v == "v1":
            del runs["diagnose"]
        for cmd, inputs in runs.items():
            code, _, err = run_his(cmd, config_path, *inputs, *figures, "--out", res / cmd)
            assert code == 0, (cmd, v, err)
            summaries[v, cmd] = json.loads((res / cmd / "summary.json").read_text())
        code, _, err = run_his("report", res, "--out", res / "report")
        assert code == 0, err
        assert (res / "report" / "report.html").stat().st_size > 10_000
    a, b = _numbers(summaries["v1", "fit-free"]), _numbers(summaries["v2", "fit-free"])
    assert len(a) > 5 and a == b  # the same numbers: free decays ignore the extra channels
    # fit-forced takes the pressures as further outputs (fitting/forced.py): the same k_v within 2 %
    kv = [summaries[v, "fit-forced"]["theory2"]["k_v"] for v in ("v1", "v2")]
    assert kv[1] == pytest.approx(kv[0], rel=0.02) and kv[1] != kv[0]
