"""Segmentation of continuous stepped-sine records: steps from the drive or from wheel_left, frequencies to
≤ 0.1 %, ramps dropped, whole cycles kept; several files make one recording; a step list overrides; the
polarity check."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _import_helpers import FS, forced_map, steps, write_forced_csv

from hiscli.io.segment import RAMP_TOL, find_steps

FREQS = [0.75, 1.5, 3.1, 7.3, 14.6]


def _joined(pieces):
    t0, ts, chans = 0.0, [], {}
    for t, ch in pieces:
        ts.append(t + t0)
        t0 += len(t) / FS
        for k, v in ch.items():
            chans.setdefault(k, []).append(v)
    return np.concatenate(ts), {k: np.concatenate(v) for k, v in chans.items()}


@pytest.mark.parametrize("ref", ["drive", "wheel_left"])
def test_steps_found_with_their_frequencies_and_without_the_ramps(ref):
    pieces, plateaus = steps(FREQS)
    t, ch = _joined(pieces)
    resp = np.column_stack([ch[c] for c in ("wheel_left", "wheel_right", "sprung_left", "sprung_right")])
    found = find_steps(ch[ref], FS, resp, ref_is_acceleration=ref == "wheel_left")
    assert len(found) == len(FREQS)
    offsets = np.cumsum([0.0] + [len(p[0]) / FS for p in pieces[:-1]])
    for s, f, (a, b), off in zip(found, FREQS, plateaus, offsets, strict=True):
        assert s.frequency_hz == pytest.approx(f, rel=1e-3)  # the spec's 0.1 %
        # inside the plateau, or where the quintic ramp is within 0.6 % (RAMP_TOL) of it: 1 − r ≈ 10 (1 − τ)³
        tr = 3.0 / f
        edge = (RAMP_TOL / 10) ** (1 / 3) * tr + 1e-9
        assert s.start / FS >= off + a - edge and s.end / FS <= off + b + edge
        cycles = (s.end - s.start) / FS * s.frequency_hz
        assert abs(cycles - round(cycles)) < 0.5 * s.frequency_hz / FS + 1e-9  # whole cycles
        assert cycles >= 0.5 * (b - a) * f  # most of the plateau kept


def test_drive_frequency_far_better_than_the_spec():
    pieces, _ = steps([2.37])
    t, ch = pieces[0]
    resp = np.column_stack([ch[c] for c in ("wheel_left", "wheel_right", "sprung_left", "sprung_right")])
    (s,) = find_steps(ch["drive"], FS, resp, ref_is_acceleration=False)
    assert s.frequency_hz == pytest.approx(2.37, rel=1e-5)


def test_one_file_per_step_makes_one_recording_in_order(run_his, tmp_path):
    pieces, _ = steps(FREQS[:3])
    files = []
    for i, (t, ch) in enumerate(pieces):
        files.append(tmp_path / f"step{i:02d}.csv")
        write_forced_csv(files[-1], t, ch)
    m = forced_map(tmp_path / "map.yaml")
    code, _, err = run_his("import", m, *files, "--out", tmp_path / "rec.h5")
    assert code == 0, err
    doc = json.loads((tmp_path / "rec.h5.import.json").read_text())
    from _results_helpers import load_checked

    from hiscli.io.results import ImportResult

    res = load_checked(tmp_path / "rec.h5.import.json", ImportResult,
                       {"steps": ("source", "start_s", "end_s"), "checks": None,
                        "sources": ("file", "sha256")})
    assert list(res.table().source) == [str(f) for f in files]
    assert [s["source"] for s in doc["steps"]] == [str(f) for f in files]
    assert [round(s["frequency_Hz"], 3) for s in doc["steps"]] == FREQS[:3]
    assert [s["sha256"] is not None for s in doc["sources"]] == [True] * 3
    from hiscli.io.recording import read_recording

    rec = read_recording(tmp_path / "rec.h5")
    assert rec.channels[-1] == "drive" and rec.unit("drive") == "m"
    for st in rec.steps:
        assert st.amplitude_m == pytest.approx(2.6e-3, rel=1e-3)  # measured from the LVDT (in mm)


def test_a_step_list_in_the_map_overrides_the_search(run_his, tmp_path):
    pieces, _ = steps(FREQS[:2])
    t, ch = _joined(pieces)
    write_forced_csv(tmp_path / "rec.csv", t, ch)
    given = [{"start": "4.5 s", "end": "8.5 s"}, {"frequency": "1.5 Hz", "start": 17.0, "end": 19.0}]
    m = forced_map(tmp_path / "map.yaml", setup={"steps": given})
    code, _, err = run_his("import", m, tmp_path / "rec.csv", "--out", tmp_path / "rec.h5")
    assert code == 0, err
    doc = json.loads((tmp_path / "rec.h5.import.json").read_text())
    got = [(s["start_s"], s["end_s"]) for s in doc["steps"]]
    assert got == [pytest.approx((4.5, 8.5), abs=1e-9), pytest.approx((17.0, 19.0), abs=1e-9)]
    assert doc["steps"][0]["frequency_Hz"] == pytest.approx(0.75, rel=1e-3)  # estimated
    assert doc["steps"][1]["frequency_Hz"] == 1.5  # given
    assert any(c["check"] == "cycles" for c in doc["checks"])  # 3 cycles at 1.5 Hz: too few, a warning
    assert "only 3 cycles" in err


def test_steps_given_on_pure_noise_are_refused(run_his, tmp_path):
    """Noise has a spectral peak somewhere: picked as the frequency, its sine is only a few σ_X (the largest
    of n/2 Rayleigh draws, √(2 ln n/2) ≈ 4), not ≥ 10 as a real step's."""
    rng = np.random.default_rng(4)
    t = np.arange(int(30 * FS)) / FS
    ch = {c: 0.02 * rng.standard_normal(t.size) for c in
          ("wheel_left", "wheel_right", "sprung_left", "sprung_right")}
    ch["drive"] = 1e-6 * rng.standard_normal(t.size)
    write_forced_csv(tmp_path / "noise.csv", t, ch)
    for given in ([{"start": "4.5 s", "end": "8.5 s"}], [{"frequency": "1.5 Hz", "start": 5, "end": 20}]):
        m = forced_map(tmp_path / "map.yaml", setup={"steps": given, "amplitude": "2.6 mm"})
        code, _, err = run_his("import", m, tmp_path / "noise.csv", "--out", tmp_path / "rec.h5")
        assert code == 2 and not (tmp_path / "rec.h5").exists()
        (line,) = err.strip().splitlines()
        assert "setup.steps.0" in line and "no steady sine" in line and "noise, not a step" in line


def test_an_inverted_wheel_left_is_a_polarity_error_or_with_warn_a_warning(run_his, tmp_path):
    pieces, _ = steps(FREQS[:2])
    t, ch = _joined(pieces)
    write_forced_csv(tmp_path / "rec.csv", t, ch)
    inverted = {"wheel_left": {"from": "AI2 wheel L", "unit": "m/s^2", "scale": -1}}
    m = forced_map(tmp_path / "map.yaml", channels=inverted)
    code, _, err = run_his("import", m, tmp_path / "rec.csv", "--out", tmp_path / "rec.h5")
    assert code == 2 and not (tmp_path / "rec.h5").exists()
    assert "wheel_left: polarity disagrees with drive" in err and "channels.wheel_left.scale: 1" in err
    m = forced_map(tmp_path / "map.yaml", channels=inverted, checks={"polarity": "warn"})
    code, _, err = run_his("import", m, tmp_path / "rec.csv", "--out", tmp_path / "rec.h5")
    assert code == 0, err
    assert "warning" in err and "wheel_left: polarity disagrees with drive" in err
    doc = json.loads((tmp_path / "rec.h5.import.json").read_text())
    assert [c["channel"] for c in doc["checks"] if c["check"] == "polarity"] == ["wheel_left"]


def test_a_plateau_grows_on_its_window_as_on_the_whole_run():
    """`_extend` takes the lock-in on a window around the plateau, doubled while the growth nears its edge;
    reference: the same growth with the lock-in over the whole run (`_grow` on [lo, hi), as it was done).
    Synthetic: three noisy dwells back to back (12, 3 and 6 s at 2.0, 2.6 and 5.1 Hz), each grown from 0.6 s
    in its middle, so the 12 s dwell needs the window doubled several times."""
    from hiscli.io.segment import _extend, _grow

    rng = np.random.default_rng(7)
    durs, freqs = (12.0, 3.0, 6.0), (2.0, 2.6, 5.1)
    y = np.concatenate([np.sin(2 * np.pi * f * np.arange(int(d * FS)) / FS + 0.4 * i)
                        for i, (d, f) in enumerate(zip(durs, freqs, strict=True))])
    y += 2e-3 * rng.standard_normal(len(y))
    ends = np.cumsum([0] + [int(d * FS) for d in durs])
    for (s, e), f in zip(zip(ends[:-1], ends[1:], strict=True), freqs, strict=True):
        mid = (s + e) // 2
        pa, pb = mid - int(0.3 * FS), mid + int(0.3 * FS)
        got = _extend(y, FS, f, pa, pb, 0, len(y), 0.01)
        assert got == _grow(y, FS, f, pa, pb, 0, len(y), 0, 0.01)
        assert got[0] <= s + 2 * FS / f and got[1] >= e - 2 * FS / f  # to within 2 cycles of its ends


def test_the_closing_of_a_mask_is_scipys():
    """`_closing` (window counts) against `scipy.ndimage.binary_closing` with a line of k: random masks of
    1-300 samples, k of 1-80 (odd and even, longer than the mask too), sparse to dense."""
    from scipy.ndimage import binary_closing

    from hiscli.io.segment import _closing

    rng = np.random.default_rng(11)
    for _ in range(600):
        n, k = int(rng.integers(1, 300)), int(rng.integers(1, 80))
        mask = rng.random(n) < rng.random()
        np.testing.assert_array_equal(_closing(mask, k), binary_closing(mask, np.ones(k, bool)), str((n, k)))
