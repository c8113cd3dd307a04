"""Acceptance 3: a bad file, map or channel exits 2 with one line naming the file, channel or map key, and
nothing is written.  Also: a good synthetic record imports, with its events found where they were put."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from _import_helpers import FS, NAMES, free_map, pushes, write_csv


@pytest.fixture
def good(tmp_path):
    t, chans, times = pushes()
    src = tmp_path / "rec.csv"
    write_csv(src, t, chans)
    return tmp_path, src, free_map(tmp_path / "map.yaml"), (t, chans, times)


def _fails(run_his, args, out, *words):
    code, _, err = run_his("import", *args, "--out", out)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("his: error: "), err
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert not list(out.parent.glob(out.name + "*")), "nothing may be written"
    return lines[0]


def test_good_record_imports_with_its_events(run_his, good):
    d, src, m, (t, chans, times) = good
    code, out, err = run_his("import", m, src, "--out", d / "rec.h5")
    assert code == 0, err
    doc = json.loads((d / "rec.h5.import.json").read_text())
    assert len(doc["events"]) == len(times)
    for ev, t0 in zip(doc["events"], times, strict=True):
        assert ev["start_s"] == pytest.approx(t0 - 0.5, abs=0.05)  # pre-trigger 0.5 s before the push
        assert ev["start_s"] + ev["impulse_time_s"] == pytest.approx(t0, abs=0.3)
    assert [e["impulse_side"] for e in doc["events"]] == ["left", "right", "left"]
    assert doc["sources"][0]["sha256"] and doc["map"]["sha256"]
    from hiscli.io.recording import read_recording

    rec = read_recording(d / "rec.h5")
    assert rec.kind == "free-decay" and len(rec.events) == 3 and rec.sample_rate_Hz == pytest.approx(FS)


def test_missing_channel(run_his, good):
    d, src, _, _ = good
    m = free_map(d / "bad.yaml", channels={"sprung_left": {"from": "AI9 nowhere", "unit": "m/s^2"}})
    _fails(run_his, [m, src], d / "o.h5", "channels.sprung_left.from", "AI9 nowhere")


def test_unknown_map_key(run_his, good):
    d, src, _, _ = good
    m = free_map(d / "bad.yaml", setup={"colour": "red"})
    _fails(run_his, [m, src], d / "o.h5", "bad.yaml", "setup.colour", "unknown key")
    m = free_map(d / "bad2.yaml", channels={"sprung_left": {"from": NAMES["sprung_left"], "unti": "g"}})
    _fails(run_his, [m, src], d / "o.h5", "channels.sprung_left.unti", "unknown key")


def test_mixed_sample_rates(run_his, tmp_path):
    from nptdms import ChannelObject, TdmsWriter

    t, chans, _ = pushes()
    p = tmp_path / "rec.tdms"
    with TdmsWriter(str(p)) as w:
        objs = [ChannelObject("Rig", NAMES[c], x if c != "wheel_right" else x[::2],
                              properties={"wf_increment": (1 if c != "wheel_right" else 2) / FS})
                for c, x in chans.items()]
        w.write_segment(objs)
    m = free_map(tmp_path / "map.yaml", source={"format": "tdms", "time_column": None})
    line = _fails(run_his, [m, p], tmp_path / "o.h5", "rec.tdms", "mixed sample rates", "AI3 wheel R 250 Hz")
    assert "resample" in line
    # asked for, it resamples to one time base
    m2 = free_map(tmp_path / "map2.yaml", source={"format": "tdms", "time_column": None, "resample": True})
    code, _, err = run_his("import", m2, p, "--out", tmp_path / "ok.h5")
    assert code == 0, err


def test_clipped_channel(run_his, good):
    d, _, m, (t, chans, times) = good
    x = chans["sprung_left"].copy()
    lim = 0.6 * np.abs(x).max()
    chans = {**chans, "sprung_left": np.clip(x, -lim, lim)}
    write_csv(d / "clip.csv", t, chans)
    _fails(run_his, [m, d / "clip.csv"], d / "o.h5", "clip.csv: sprung_left", "clipped", "t = 3.")


def test_nan_run(run_his, good):
    d, _, m, (t, chans, times) = good
    x = chans["wheel_left"].copy()
    i = int((times[1] + 0.4) * FS)
    x[i:i + 25] = np.nan
    write_csv(d / "nan.csv", t, {**chans, "wheel_left": x})
    _fails(run_his, [m, d / "nan.csv"], d / "o.h5", "nan.csv: wheel_left", "25 NaN", "t = 11.400 s")


def test_time_going_backwards(run_his, good):
    d, _, m, (t, chans, _) = good
    t = t.copy()
    t[1000], t[1001] = t[1001], t[1000]
    write_csv(d / "back.csv", t, chans)
    _fails(run_his, [m, d / "back.csv"], d / "o.h5", "back.csv: Time [s]", "backwards", "sample 1001")


def test_g_on_a_non_acceleration_channel(run_his, good):
    d, src, _, _ = good
    m = free_map(d / "bad.yaml", channels={"drive": {"from": NAMES["wheel_left"], "unit": "g"}})
    _fails(run_his, [m, src], d / "o.h5", "channels.drive.unit", "only for acceleration")


def test_empty_file(run_his, good):
    d, _, m, _ = good
    (d / "empty.csv").write_text("")
    _fails(run_his, [m, d / "empty.csv"], d / "o.h5", "empty.csv", "empty")
    (d / "header.csv").write_text("Time [s]," + ",".join(NAMES.values()) + "\n")
    _fails(run_his, [m, d / "header.csv"], d / "o.h5", "header.csv", "empty")


def test_set_overrides_a_map_key_and_sources_stay_untouched(run_his, good):
    d, src, m, _ = good
    before = src.read_bytes()
    code, _, err = run_his("import", m, src, "--set", "setup.mean_pressure=25 bar", "--out", d / "r.h5")
    assert code == 0, err
    from hiscli.io.recording import read_recording

    assert read_recording(d / "r.h5").mean_pressure_Pa == pytest.approx(25e5)
    assert src.read_bytes() == before
    code, _, err = run_his("import", m, src, "--out", d / "r.h5")
    assert code == 2 and "exists" in err
    assert yaml.safe_load(m.read_text())["setup"]["mean_pressure"] == "10 bar"


def test_simulate_daq_writes_file_map_and_truth_in_daq_units(run_his, tmp_path, config_path):
    base = ("simulate", config_path, "--kind", "free-decay", "--mass-config", "1", "--seed", "2")
    code, _, err = run_his(*base, "--daq", "tdms", "--out", tmp_path / "x.csv")
    assert code == 2 and ".tdms" in err and not list(tmp_path.iterdir())
    code, _, err = run_his(*base, "--daq", "csv", "--out", tmp_path / "x.csv")
    assert code == 0, err
    truth = json.loads((tmp_path / "x.truth.json").read_text())
    daq = truth["daq"]["channels"]
    assert daq["sprung_right"]["scale"] == -1 and daq["sprung_left"]["unit"] == "g"
    from hiscli.io.importmap import load_map

    m = load_map(tmp_path / "x.map.yaml")
    assert m.channels["sprung_right"].scale == -1 and m.channels["wheel_right"].sensitivity
    import pandas as pd

    df = pd.read_csv(tmp_path / "x.csv")
    T = df["Time [s]"].iloc[-1]
    # idle-dominated median: the offset plus the drift at mid-record, in g (pushes are a small share)
    expect = daq["sprung_left"]["offset"] + daq["sprung_left"]["drift_per_s"] * T / 2
    assert df["AI0 body L [g]"].median() == pytest.approx(expect, abs=5e-4)
    assert len(truth["daq"]["events"]) == 8 and truth["seed"] == 2


def test_g_in_the_map_is_standard_gravity_end_to_end(run_his, tmp_path):
    """Sprung channels written in g come back in m/s² with g₀ = 9.80665 exactly (9.81 would be 5e-4 off)."""
    t, chans, _ = pushes(noise=1e-6)  # quiet, so the offset removed per event is ~1e-7
    write_csv(tmp_path / "g.csv", t, chans, units={"sprung_left": "g", "sprung_right": "g"})
    in_g = {c: {"from": NAMES[c], "unit": "g"} for c in ("sprung_left", "sprung_right")}
    m = free_map(tmp_path / "map.yaml", channels=in_g)
    code, _, err = run_his("import", m, tmp_path / "g.csv", "--out", tmp_path / "g.h5")
    assert code == 0, err
    from hiscli.io.recording import read_recording

    rec = read_recording(tmp_path / "g.h5")
    doc = json.loads((tmp_path / "g.h5.import.json").read_text())
    ev, info = rec.events[0], doc["events"][0]
    i0 = int(round(info["start_s"] * FS))
    si = chans["sprung_left"][i0:i0 + len(ev.acceleration)]
    got = rec.channel(ev.acceleration, "sprung_left")
    k = int(np.argmax(np.abs(si)))
    assert got[k] == pytest.approx(si[k], rel=2e-5)  # ratio 9.80665/9.81 − 1 = −3.4e-4 would fail


def test_import_is_listed_after_simulate(run_his):
    code, out, _ = run_his("--help")
    assert code == 0
    names = [ln.split()[0] for ln in out.split("Commands:")[1].strip().splitlines() if ln.strip()]
    assert names.index("import") == names.index("simulate") + 1


def test_a_gap_or_a_held_value_inside_a_push_is_an_error(run_his, good):
    d, _, m, (t, chans, times) = good
    keep = np.ones(t.size, bool)
    i = int((times[2] + 0.2) * FS)
    keep[i:i + 10] = False  # 10 samples missing from the time base
    write_csv(d / "gap.csv", t[keep], {k: v[keep] for k, v in chans.items()})
    _fails(run_his, [m, d / "gap.csv"], d / "o.h5", "gap.csv: time", "jumps by 0.02 s", "t = 19.198 s")
    x = chans["sprung_right"].copy()
    x[i:i + 40] = x[i]
    write_csv(d / "held.csv", t, {**chans, "sprung_right": x})
    _fails(run_his, [m, d / "held.csv"], d / "o.h5", "held.csv: sprung_right", "40 repeated samples")


def test_a_dropout_in_idle_time_is_a_warning(run_his, good):
    d, _, m, (t, chans, times) = good
    x = chans["wheel_right"].copy()
    x[int(1.0 * FS):int(1.0 * FS) + 5] = np.nan  # before the first push's pre-trigger
    write_csv(d / "idle.csv", t, {**chans, "wheel_right": x})
    code, _, err = run_his("import", m, d / "idle.csv", "--out", d / "o.h5")
    assert code == 0, err
    assert "his: warning: " in err and "wheel_right: 5 NaN sample(s) at t = 1.000 s" in err
    doc = json.loads((d / "o.h5.import.json").read_text())
    (nan,) = [c for c in doc["checks"] if c["check"] == "nan"]
    assert nan["channel"] == "wheel_right" and nan["severity"] == "warning"
    assert nan["t_s"] == pytest.approx(1.0)
