"""`exclude:` in the import map (specs/daq-import.md): one push with a dropout rejects the file; leaving it
out by its name or by a time range (source time) imports the others, and .import.json lists what was left
out and why.  Synthetic pushes (tests/_import_helpers.py), written by pandas."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from _import_helpers import FS, free_map, pushes, write_csv


@pytest.fixture
def dropout(tmp_path):
    t, chans, times = pushes(n_push=3)
    x = chans["sprung_left"].copy()
    i = int((times[1] + 0.3) * FS)
    x[i:i + 8] = np.nan  # a dropout inside the second push
    write_csv(tmp_path / "rec.csv", t, {**chans, "sprung_left": x})
    return tmp_path / "rec.csv", times


def _map(tmp_path, exclude=None):
    m = free_map(tmp_path / "map.yaml")
    if exclude is not None:
        d = yaml.safe_load(m.read_text())
        d["exclude"] = exclude
        m.write_text(yaml.safe_dump(d))
    return m


def test_one_push_with_a_dropout_rejects_the_file_and_says_how_to_exclude_it(run_his, tmp_path, dropout):
    src, _ = dropout
    code, _, err = run_his("import", _map(tmp_path), src, "--out", tmp_path / "rec.h5")
    assert code == 2 and not (tmp_path / "rec.h5").exists()
    assert "sprung_left: 8 NaN sample(s)" in err and "inside event 001" in err
    assert 'exclude: [{event: "001"' in err


@pytest.mark.parametrize("how", ["event", "range"])
def test_excluding_the_bad_push_imports_the_others(run_his, tmp_path, dropout, how):
    src, times = dropout
    spec = ({"event": "001", "reason": "cable knocked"} if how == "event" else
            {"start": f"{times[1] - 0.2} s", "end": f"{times[1] + 2.0} s", "reason": "cable knocked"})
    code, _, err = run_his("import", _map(tmp_path, [spec]), src, "--out", tmp_path / "rec.h5")
    assert code == 0, err
    doc = json.loads((tmp_path / "rec.h5.import.json").read_text())
    assert [e["name"] for e in doc["events"]] == ["000", "002"]  # names as found: 001 stays 001's
    assert all(e["start_s"] < t < e["end_s"] for e, t in zip(doc["events"], times[::2], strict=True))
    (x,) = doc["excluded"]
    assert x["name"] == "001" and x["reason"] == "cable knocked" and x["start_s"] < times[1] < x["end_s"]
    assert not [c for c in doc["checks"] if c["check"] == "nan"]  # what is excluded is not checked
    assert "event 001" in err and "excluded by the map: cable knocked" in err
    from hiscli.io.recording import read_recording

    assert len(read_recording(tmp_path / "rec.h5").events) == 2


@pytest.mark.parametrize("spec, words", [
    ({"event": "001"}, "reason"),
    ({"start": "3 s", "reason": "x"}, "start and end"),
    ({"start": "3 s", "end": "2 s", "reason": "x"}, "end after start"),
    ({"event": "001", "start": "1 s", "end": "2 s", "reason": "x"}, "either"),
])
def test_a_bad_exclude_entry_is_refused_naming_its_key(run_his, tmp_path, dropout, spec, words):
    src, _ = dropout
    code, _, err = run_his("import", _map(tmp_path, [spec]), src, "--out", tmp_path / "rec.h5")
    assert code == 2 and "exclude" in err and words in err, err
    assert len(err.strip().splitlines()) == 1


def test_a_push_cut_off_by_the_end_of_the_file_is_listed_as_dropped(run_his, tmp_path):
    """Nothing is lost silently, for pushes too: the record ends 0.4 s after the third push (its decay too
    short to fit): the recording keeps two events, and the third is in `dropped` and on stderr with its
    time and why (specs/daq-import.md)."""
    t, chans, times = pushes(n_push=3)
    keep = t < times[2] + 0.4
    write_csv(tmp_path / "rec.csv", t[keep] + 100.0, {c: x[keep] for c, x in chans.items()})
    code, _, err = run_his("import", free_map(tmp_path / "m.yaml"), tmp_path / "rec.csv", "--out",
                           tmp_path / "rec.h5")
    assert code == 0, err
    doc = json.loads((tmp_path / "rec.h5.import.json").read_text())
    assert [e["start_s"] + e["impulse_time_s"] - 100.0 for e in doc["events"]] == pytest.approx(
        [times[0] + 0.12, times[1] + 0.12], abs=0.02)  # the pushes' first peaks
    (d,) = doc["dropped"]
    assert d["frequency_Hz"] is None and "too short" in d["why"]
    assert 100 + times[2] - 1.0 <= d["start_s"] < 100 + times[2] < d["end_s"]  # in the file's own time
    assert f"push at t = {d['start_s']:.3f}–{d['end_s']:.3f} s dropped: too short" in err


def _two_pushes(gap_s: float, n: int = int(16 * FS)):
    """Pushes at 3 s (left) and 3 s + gap (right), the helpers' two damped modes (bounce and roll)."""
    rng = np.random.default_rng(4)
    t = np.arange(n) / FS
    chans = {c: 0.02 * rng.standard_normal(n) for c in ("sprung_left", "sprung_right", "wheel_left",
                                                        "wheel_right")}
    for t0, side in ((3.0, 1.0), (3.0 + gap_s, -1.0)):
        tau, on = np.clip(t - t0, 0, None), t >= t0
        b = -3.0 * np.exp(-3.0 * tau) * np.sin(7.8 * tau) * on
        r = -2.0 * np.exp(-2.2 * tau) * np.sin(12.4 * tau) * on
        chans["sprung_left"] += b + side * r
        chans["sprung_right"] += b - side * r
        chans["wheel_left"] += 0.3 * b
        chans["wheel_right"] += 0.3 * b
    return t, chans


@pytest.mark.parametrize("gap_s", [0.8, 1.5, 2.0])
def test_a_push_given_while_the_last_one_decays_is_its_own_event_or_listed(run_his, tmp_path, gap_s):
    """Nothing is lost silently: a second push 0.8-2 s into the first's decay (one burst of energy) is found
    (a jump of the bounce or roll signal over its own last half-cycle).  From 1.5 s on both are events,
    each starting at its push; at 0.8 s the first decays too briefly and is listed as dropped (too short,
    with its time), the second is an event.  Synthetic pushes (before: the second was swallowed by the
    first's event, or at 0.8 s the first was lost without a word)."""
    t, chans = _two_pushes(gap_s)
    write_csv(tmp_path / "rec.csv", t, chans)
    code, _, err = run_his("import", free_map(tmp_path / "m.yaml"), tmp_path / "rec.csv", "--out",
                           tmp_path / "rec.h5")
    assert code == 0, err
    doc = json.loads((tmp_path / "rec.h5.import.json").read_text())
    peaks = [e["start_s"] + e["impulse_time_s"] for e in doc["events"]]
    if gap_s < 1.0:
        assert peaks == pytest.approx([3.0 + gap_s + 0.12], abs=0.05)
        (d,) = doc["dropped"]
        assert 2.0 < d["start_s"] < 3.0 < d["end_s"] <= 3.0 + gap_s and "too short" in d["why"]
        assert f"push at t = {d['start_s']:.3f}" in err
    else:
        assert peaks == pytest.approx([3.12, 3.0 + gap_s + 0.12], abs=0.05) and doc["dropped"] == []
        assert [e["impulse_side"] for e in doc["events"]] == ["left", "right"]
        assert doc["events"][0]["end_s"] <= 3.0 + gap_s  # the first ends before the second push
