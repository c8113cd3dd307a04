"""Steps recorded back to back (specs/daq-import.md, "Nothing is lost silently"): many lab programs keep only
each dwell's steady state and append them.  Synthetic data: the steady records of a virtual-rig stepped sine
(`hiscli.rig.daq.daq_stepped_sine`), cut out and concatenated, written in DAQ units through the library
writers (numpy/pandas CSV, npTDMS), with and without the drive channel.  References: the rig's own step
frequencies, and Theory 2's k_v from the pre-cut recording (the same file before cutting, imported)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hiscli.rig.daq import daq_stepped_sine, dump_map, import_map, to_daq, write_daq

FS = 500.0
SUFFIX = {"csv": ".csv", "tdms": ".tdms"}


def _setup(truth):
    return {"arrangement": truth["setup"]["arrangement"], "mass_config": 4, "mean_pressure_Pa": 20e5,
            "sprung_sensor_offset_m": 0.6, "dampers_installed": True}


def _write(d, t, ch, truth, fmt, drive, name):
    chans = {k: v for k, v in ch.items() if drive or k != "drive"}
    src = d / f"{name}{SUFFIX[fmt]}"
    write_daq(fmt, src, t, to_daq(chans, t), FS)
    mp = d / f"{name}.map.yaml"
    mp.write_text(dump_map(import_map(fmt, "stepped-sine", _setup(truth), list(chans), FS, 2.6e-3)))
    return mp, src


def _cut(ch, steps, keep=None):
    """The steady records [start, end) of the steps, back to back (keep: per step, the seconds kept)."""
    idx = []
    for i, s in enumerate(steps):
        a, b = (int(round(x * FS)) for x in s["steady_record_s"])
        if keep is not None:
            b = a + int(round(keep[i] * FS))
        idx.append(np.arange(a, b))
    idx = np.concatenate(idx)
    return np.arange(len(idx)) / FS, {k: v[idx] for k, v in ch.items()}


def _import(run_his, mp, src, out):
    code, _, err = run_his("import", mp, src, "--out", out)
    assert code == 0, err
    return json.loads(out.with_name(out.name + ".import.json").read_text()), err


@pytest.fixture(scope="module")
def few(cfg):
    freqs = [float(f) for f in np.arange(4.5, 6.01, 0.25)]  # a sweep's spacing, in the range once dropped
    t, ch, steps, truth = daq_stepped_sine(cfg, 4, None, 20e5, seed=5, frequencies_hz=freqs, fs=FS)
    return freqs, ch, steps, truth


@pytest.mark.parametrize("fmt", ["csv", "tdms"])
@pytest.mark.parametrize("drive", [True, False])
def test_every_back_to_back_dwell_is_found(run_his, tmp_path, few, fmt, drive):
    freqs, ch, steps, truth = few
    t, cut = _cut(ch, steps)
    mp, src = _write(tmp_path, t, cut, truth, fmt, drive, "b2b")
    doc, _ = _import(run_his, mp, src, tmp_path / "rec.h5")
    assert [s["frequency_Hz"] for s in doc["steps"]] == pytest.approx(freqs, rel=1e-3)  # the spec's 0.1 %
    assert doc["dropped"] == []
    bounds = np.cumsum([0.0] + [s["steady_record_s"][1] - s["steady_record_s"][0] for s in steps])
    for st, a, b in zip(doc["steps"], bounds[:-1], bounds[1:], strict=True):
        assert a - 1e-9 <= st["start_s"] < st["end_s"] <= b + 1e-9  # inside its own dwell
        assert st["end_s"] - st["start_s"] >= 0.4 * (b - a)  # most of it kept


@pytest.mark.parametrize("drive", [True, False])
@pytest.mark.parametrize("short_s", [0.7, 1.5])
def test_a_dwell_too_short_is_listed_as_dropped_with_time_frequency_and_why(run_his, tmp_path, few, drive,
                                                                             short_s):
    """5.25 Hz kept for 0.7 s (too short to measure a frequency in) or 1.5 s (a plateau, shorter than
    segment.min_step set to 2 s): not in the recording, and listed with its source time and why."""
    freqs, ch, steps, truth = few
    keep = [s["steady_record_s"][1] - s["steady_record_s"][0] for s in steps]
    keep[3] = short_s
    t, cut = _cut(ch, steps, keep)
    mp, src = _write(tmp_path, t, cut, truth, "csv", drive, "b2b")
    sets = ("--set", "segment.min_step=2 s") if short_s > 1 else ()
    code, _, err = run_his("import", mp, src, "--out", tmp_path / "rec.h5", *sets)
    assert code == 0, err
    doc = json.loads((tmp_path / "rec.h5.import.json").read_text())
    assert [s["frequency_Hz"] for s in doc["steps"]] == pytest.approx(freqs[:3] + freqs[4:], rel=1e-3)
    (d,) = doc["dropped"]
    t0 = float(np.sum(keep[:3]))
    assert d["frequency_Hz"] == pytest.approx(5.25, rel=0.02) and "too short" in d["why"]
    assert t0 - 0.5 <= d["start_s"] < d["end_s"] <= t0 + short_s + 0.5  # around the short dwell
    assert f"plateau at {d['frequency_Hz']:.6g} Hz at t = {d['start_s']:.3f}" in err and "dropped" in err


@pytest.mark.slow
def test_back_to_back_sweep_gives_the_pre_cut_k_v(run_his, tmp_path, cfg, config_path):
    """The 79-step sweep (0.5-20 Hz): every step found, Theory 2's k_v within 0.5 % of the pre-cut file's."""
    t, ch, steps, truth = daq_stepped_sine(cfg, 4, None, 20e5, seed=5, fs=FS)
    mp, src = _write(tmp_path, t, ch, truth, "csv", True, "full")
    _import(run_his, mp, src, tmp_path / "full.h5")
    code, _, err = run_his("fit-forced", config_path, tmp_path / "full.h5", "--no-figures", "--out",
                           tmp_path / "fo_full")
    assert code == 0, err
    ref = json.loads((tmp_path / "fo_full" / "summary.json").read_text())["theory2"]["k_v"]
    tc, cut = _cut(ch, steps)
    for fmt in ("csv", "tdms"):
        for drive in (True, False):
            tag = f"{fmt}_{'drive' if drive else 'nodrive'}"
            mp, src = _write(tmp_path, tc, cut, truth, fmt, drive, tag)
            doc, _ = _import(run_his, mp, src, tmp_path / f"{tag}.h5")
            assert len(doc["steps"]) == 79 and doc["dropped"] == [], tag
            code, _, err = run_his("fit-forced", config_path, tmp_path / f"{tag}.h5", "--no-figures",
                                   "--out", tmp_path / f"fo_{tag}")
            assert code == 0, err
            kv = json.loads((tmp_path / f"fo_{tag}" / "summary.json").read_text())["theory2"]["k_v"]
            assert kv == pytest.approx(ref, rel=0.005), tag

