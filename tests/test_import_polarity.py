"""Polarity as an error (specs/daq-import.md): a channel whose sign disagrees with physics stops the import
(exit 2) naming it and the `scale` that fixes it, unless the map says `checks: {polarity: warn}`.
References (hiscli.io.checks): pushes go down; a wheel moves with the body corner above it below the wheel
hop; ÿ = −ω² y for the driven wheel; statically the body corner above the driven wheel follows it.
Data: the virtual rig (`hiscli.rig.daq`, written by numpy's CSV writer, in DAQ units with its own
upside-down sprung_right that the map's scale: -1 undoes), and the synthetic pushes of _import_helpers."""

from __future__ import annotations

import json

import pytest
import yaml
from _import_helpers import free_map, pushes, write_csv

from hiscli.rig.daq import daq_free_decay, daq_stepped_sine, dump_map, import_map, to_daq, write_daq

FS = 500.0


def _import(run_his, mp, src, out):
    code, _, err = run_his("import", mp, src, "--out", out)
    doc = json.loads(out.with_name(out.name + ".import.json").read_text()) if code == 0 else None
    return code, err, doc


def _flipped(mp, channel, out, **extra):
    m = yaml.safe_load(mp.read_text())
    m["channels"][channel]["scale"] = -m["channels"][channel].get("scale", 1.0)
    m.update(extra)
    out.write_text(yaml.safe_dump(m))
    return out


@pytest.fixture(scope="module")
def rig_free(cfg, tmp_path_factory):
    d = tmp_path_factory.mktemp("free")
    t, ch, _, _, rec = daq_free_decay(cfg, 1, seed=3, fs=FS)
    write_daq("csv", d / "fd.csv", t, to_daq(ch, t), FS)
    setup = {"arrangement": rec.arrangement, "mass_config": 1, "mean_pressure_Pa": rec.mean_pressure_Pa,
             "sprung_sensor_offset_m": rec.sprung_sensor_offset_m, "dampers_installed": True}
    (d / "fd.map.yaml").write_text(dump_map(import_map("csv", "free-decay", setup, list(ch), FS, None)))
    return d / "fd.map.yaml", d / "fd.csv"


@pytest.fixture(scope="module")
def rig_steps(cfg, tmp_path_factory):
    d = tmp_path_factory.mktemp("steps")
    t, ch, _, truth = daq_stepped_sine(cfg, 4, None, 20e5, seed=5, fs=FS,
                                       frequencies_hz=[0.5, 0.75, 1.0, 3.0])
    write_daq("csv", d / "ss.csv", t, to_daq(ch, t), FS)
    setup = {"arrangement": truth["setup"]["arrangement"], "mass_config": 4, "mean_pressure_Pa": 20e5,
             "sprung_sensor_offset_m": 0.6, "dampers_installed": True}
    (d / "ss.map.yaml").write_text(dump_map(import_map("csv", "stepped-sine", setup, list(ch), FS, 2.6e-3)))
    m = yaml.safe_load((d / "ss.map.yaml").read_text())
    del m["channels"]["drive"]
    (d / "nodrive.map.yaml").write_text(yaml.safe_dump(m))
    return d / "ss.map.yaml", d / "nodrive.map.yaml", d / "ss.csv"


def test_the_rig_as_mounted_raises_no_polarity_alarm(run_his, tmp_path, rig_free, rig_steps):
    for i, (mp, src) in enumerate((rig_free, rig_steps[::2], rig_steps[1:])):
        code, err, doc = _import(run_his, mp, src, tmp_path / f"rec{i}.h5")
        assert code == 0, err
        assert [c for c in doc["checks"] if c["check"] == "polarity"] == [], mp


@pytest.mark.parametrize("channel", ["sprung_left", "sprung_right", "wheel_left", "wheel_right"])
def test_a_flipped_channel_in_free_decays_is_an_error_naming_it_and_the_fix(run_his, tmp_path, rig_free,
                                                                           channel):
    mp, src = rig_free
    bad = _flipped(mp, channel, tmp_path / "bad.yaml")
    scale = yaml.safe_load(bad.read_text())["channels"][channel]["scale"]
    code, err, _ = _import(run_his, bad, src, tmp_path / "rec.h5")
    assert code == 2 and not (tmp_path / "rec.h5").exists()
    assert f"{channel}: polarity disagrees" in err and f"channels.{channel}.scale: {-scale:g}" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize("channel", ["sprung_left", "wheel_left", "wheel_right"])
@pytest.mark.parametrize("drive", [True, False])
def test_a_flipped_channel_in_a_stepped_sine_is_an_error(run_his, tmp_path, rig_steps, channel, drive):
    mp, nodrive, src = rig_steps
    bad = _flipped(mp if drive else nodrive, channel, tmp_path / "bad.yaml")
    code, err, _ = _import(run_his, bad, src, tmp_path / "rec.h5")
    assert code == 2, err
    # without the drive, an inverted wheel_left shows as sprung_left against it (the message says so)
    named = "sprung_left" if channel == "wheel_left" and not drive else channel
    assert f"{named}: polarity disagrees" in err and f"channels.{channel}.scale:" in err  # the fix named


def test_a_flipped_sprung_right_in_a_stepped_sine_names_both_fixes(run_his, tmp_path, rig_steps):
    mp, _, src = rig_steps
    bad = _flipped(mp, "sprung_right", tmp_path / "bad.yaml")  # the rig's is upside down: scale 1 flips it
    code, err, _ = _import(run_his, bad, src, tmp_path / "rec.h5")
    assert code == 2 and "wheel_right: polarity disagrees with sprung_right" in err
    assert "(or channels.sprung_right.scale: -1)" in err


def test_with_polarity_warn_the_flip_is_a_warning_in_the_import_json(run_his, tmp_path, rig_free):
    mp, src = rig_free
    bad = _flipped(mp, "sprung_left", tmp_path / "bad.yaml", checks={"polarity": "warn"})
    code, err, doc = _import(run_his, bad, src, tmp_path / "rec.h5")
    assert code == 0, err
    (f,) = [c for c in doc["checks"] if c["check"] == "polarity"]
    assert f["channel"] == "sprung_left" and f["severity"] == "warning" and "his: warning:" in err


def test_synthetic_pushes_flipped_sensor(run_his, tmp_path):
    t, chans, _ = pushes(n_push=4)
    write_csv(tmp_path / "rec.csv", t, chans)
    code, err, _ = _import(run_his, free_map(tmp_path / "map.yaml"), tmp_path / "rec.csv", tmp_path / "a.h5")
    assert code == 0, err
    for ch in ("sprung_right", "wheel_left"):
        bad = _flipped(tmp_path / "map.yaml", ch, tmp_path / "bad.yaml")
        code, err, _ = _import(run_his, bad, tmp_path / "rec.csv", tmp_path / "b.h5")
        assert code == 2 and f"{ch}: polarity disagrees" in err and f"channels.{ch}.scale: 1 " in err
