"""Fit-quality gates: a fit is checked against what its model assumes and refuses (exit 2, naming the file
and the event or step) or marks unusable what breaks it; the gates stay quiet on every committed campaign.

The bad inputs are made from the committed virtual-rig recordings (rig_data/, synthetic):
- an event holding all eight pushes of a recording (the slip of a DAQ cut), and two pushes 1.5 s apart;
- a decay clipped by a sensor that saturates for a few samples;
- a step holding a second, non-harmonic tone of comparable amplitude in the sprung channels.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from hiscli.analysis.decay import ZETA_MIN, analyse_free_decay, decay_quality_problem
from hiscli.analysis.stepped_sine import harmonic_fit, process_stepped_sine
from hiscli.errors import InputError
from hiscli.io.recording import read_recording
from hiscli.io.types import CHANNELS, Event

RIG = Path(__file__).resolve().parents[1] / "rig_data"
DECAY = RIG / "nominal" / "free-decay_mc1_ao_10bar.h5"
SINE = RIG / "nominal" / "stepped-sine_mc4_ao_20bar.h5"


def _refused(rec, where="x.h5") -> str:
    with pytest.raises(InputError) as ei:
        analyse_free_decay(rec, where)
    return str(ei.value)


# ------------------------------------------------------------------------------------------ decays
@pytest.mark.slow
def test_gates_quiet_on_every_committed_decay():
    """All 6 campaigns × 3 mass configs × 8 pushes pass, and their modes are body modes."""
    files = sorted(RIG.glob("*/free-decay_*.h5"))
    assert len(files) == 18
    for f in files:
        res = analyse_free_decay(read_recording(f), str(f))
        assert len(res.events) == 8
        for e in res.events:
            assert e.quality["residual_ratio"] < 1.5, (f, e.event, e.quality)
            assert 0.1 < e.modes["bounce"]["zeta"] < 0.6 and 0.1 < e.modes["roll"]["zeta"] < 0.4


@pytest.mark.slow
def test_event_holding_all_eight_pushes_is_refused():
    rec = read_recording(DECAY)
    allacc = np.concatenate([e.acceleration for e in rec.events])
    one = dataclasses.replace(rec, events=[Event(allacc, "left", rec.events[0].impulse_time_s, "all")])
    msg = _refused(one, "cut.h5")
    assert msg.startswith("cut.h5:/events/all:") and "more than one push" in msg


def _two_pushes(rec) -> np.ndarray:
    """Event 1 with event 0 added 1.5 s after its onset, while the first push still rings."""
    a = rec.events[1].acceleration.astype(float)
    b = rec.events[0].acceleration.astype(float)
    shift = int(1.5 * rec.sample_rate_Hz)
    two = a.copy()
    two[shift:] += b[: len(a) - shift] - np.median(b, axis=0)
    return two


def test_two_pushes_before_the_decay_dies_are_refused():
    """A weaker second push 1.5 s after the first, while the first still rings: the residual gate."""
    rec = read_recording(DECAY)
    two = _two_pushes(rec)
    msg = _refused(dataclasses.replace(rec, events=[Event(two, "left", None, "two")]))
    assert msg.startswith("x.h5:/events/two:") and "push" in msg


def test_briefly_saturated_sensor_is_refused():
    """A sensor saturating at 96 % of its peak: 3–4 samples at the rail (15–20 ms at 200 Hz)."""
    rec = read_recording(DECAY)
    ev = rec.events[1]
    a = ev.acceleration.copy()
    lim = 0.96 * np.max(a[:, 0])
    a[:, 0] = np.minimum(a[:, 0], lim)
    assert 3 <= np.sum(a[:, 0] == lim) < 6  # below the old rule (≥ 5 in a run or ≥ 0.5 % of samples)
    msg = _refused(dataclasses.replace(rec, events=[dataclasses.replace(ev, acceleration=a)]))
    assert msg.startswith("x.h5:/events/001:") and "sprung_left is clipped" in msg


def test_implausible_modes_are_refused():
    ok = {"residual_ratio": 1.0, "residual_block_ratio": 1.2, "rebound": 2.0, "peak": 30.0}
    good = {"bounce": {"omega_n": 7.8, "zeta": 0.4}, "roll": {"omega_n": 12.4, "zeta": 0.17}}
    assert decay_quality_problem(ok, good) is None
    tiny = {**good, "bounce": {"omega_n": 8.4, "zeta": 3.64e-8}}  # the ζ = 3.64e-06 %
    assert "implausibly small" in decay_quality_problem(ok, tiny)
    assert decay_quality_problem(ok, {**good, "roll": {"omega_n": 12.4, "zeta": 0.5 * ZETA_MIN}})
    assert "outside the range" in decay_quality_problem(ok, {**good, "roll": {"omega_n": 90.0, "zeta": 0.2}})
    assert "residual" in decay_quality_problem({**ok, "residual_ratio": 3.0}, good)
    assert "residual" in decay_quality_problem({**ok, "residual_block_ratio": 6.0}, good)
    assert "more than one push" in decay_quality_problem({**ok, "rebound": 20.0}, good)
    # a rebound small against a strong push is not a new push
    assert decay_quality_problem({**ok, "rebound": 6.0, "peak": 100.0}, good) is None


@pytest.mark.slow
def test_the_diagnosis_leaves_out_a_refused_event_and_keeps_the_rest():
    """`his diagnose` must not stop on one bad push among good ones (an instrument fault can push a
    decay past the residual gate): with skip_unusable the event is left out, named, and the modes come
    from the other six; fit-free (the default) still refuses it."""
    rec = read_recording(DECAY)
    two = _two_pushes(rec)
    mixed = dataclasses.replace(rec, events=[*rec.events[2:], Event(two, "left", None, "two")])
    assert "x.h5:/events/two:" in _refused(mixed)
    res = analyse_free_decay(mixed, "x.h5", skip_unusable=True)
    assert len(res.events) == len(rec.events) - 2 == 6 and res.n_events["bounce"] == 6
    assert len(res.skipped) == 1 and res.skipped[0].startswith("x.h5:/events/two:")
    clean = analyse_free_decay(dataclasses.replace(rec, events=rec.events[2:]), "x.h5")
    assert res.mean["bounce"]["omega_n"] == clean.mean["bounce"]["omega_n"]  # the same six events
    only_bad = dataclasses.replace(rec, events=[Event(two, "left", None, "two")])
    with pytest.raises(InputError, match="events/two"):
        analyse_free_decay(only_bad, "x.h5", skip_unusable=True)


@pytest.mark.slow
def test_fit_free_exits_2_on_a_multi_push_event(run_his, tmp_path, config_path, broken_copy):
    def merge(f):
        allacc = np.concatenate([f[f"events/{k}/acceleration"][()] for k in sorted(f["events"])])
        for k in sorted(f["events"])[1:]:
            del f[f"events/{k}"]
        del f["events/000/acceleration"]
        f["events/000"].create_dataset("acceleration", data=allacc)

    bad = broken_copy(DECAY, tmp_path / "cut.h5", merge)
    code, out, err = run_his("fit-free", config_path, bad, "--out", tmp_path / "o")
    assert code == 2, err
    line = err.strip()
    assert len(line.splitlines()) == 1 and "cut.h5:/events/000" in line and "more than one push" in line
    assert not (tmp_path / "o").exists()


# ---------------------------------------------------------------------------------------- stepped sine
def _two_tone(acc: np.ndarray, fs: float, f: float, rel: float = 0.5) -> np.ndarray:
    """The step plus a tone at 1.37 f (not a harmonic) of `rel` × each sprung channel's fundamental."""
    x = acc.astype(float).copy()
    hf = harmonic_fit(x, fs, f)
    t = np.arange(len(x)) / fs
    for c in (0, 1):
        x[:, c] += rel * abs(hf.X[0][c]) * np.sin(2 * np.pi * 1.37 * f * t + 0.3)
    return x


@pytest.mark.slow
def test_single_tone_gate_quiet_on_committed_campaigns():
    for f in sorted(RIG.glob("*/stepped-sine_*.h5")):
        res = process_stepped_sine(read_recording(f), str(f))
        assert not any("tone" in p for p in res.step_problems()), f


def test_two_tone_step_is_marked_unusable():
    rec = read_recording(SINE)
    k = 20
    st = rec.steps[k]
    steps = list(rec.steps)
    steps[k] = dataclasses.replace(st, acceleration=_two_tone(st.acceleration, rec.sample_rate_Hz,
                                                              st.frequency_hz))
    res = process_stepped_sine(dataclasses.replace(rec, steps=steps), "two.h5")
    i = res.step_names.index(st.name)
    assert not res.usable[i]
    assert "second tone" in res.step_problems()[i] and f"{1.37 * st.frequency_hz:.2g} Hz" in res.problems[i]
    assert res.snr_db[i, CHANNELS.index("wheel_left")] > 20  # the drive alone would have passed
    assert res.table().problem.iloc[i] == res.problems[i]
    assert sum(map(bool, res.problems)) == 1
    # a weak second tone (1 % of the fundamental) leaves the step usable
    steps[k] = dataclasses.replace(st, acceleration=_two_tone(st.acceleration, rec.sample_rate_Hz,
                                                              st.frequency_hz, rel=0.01))
    res = process_stepped_sine(dataclasses.replace(rec, steps=steps), "two.h5")
    assert res.usable[i] and not res.problems[i]


@pytest.mark.slow
def test_fit_forced_reports_the_unusable_step(run_his, tmp_path, config_path, broken_copy):
    rec = read_recording(SINE)
    st = rec.steps[20]

    def add_tone(f):
        path = f"steps/{st.name}/acceleration"
        x = _two_tone(f[path][()], rec.sample_rate_Hz, st.frequency_hz)
        del f[path]
        f[f"steps/{st.name}"].create_dataset("acceleration", data=x)

    bad = broken_copy(SINE, tmp_path / "two.h5", add_tone)
    code, out, err = run_his("fit-forced", config_path, bad, "--out", tmp_path / "o")
    assert code == 0, err
    assert f"/steps/{st.name}, left out): holds a second tone" in out
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    ex = [e for e in s["recordings"][0]["steps_excluded"] if "SNR" not in e["problem"]]
    assert [e["step"] for e in ex] == [st.name] and "second tone" in ex[0]["problem"]


# ---------------------------------------------------------------------------- implausible parameters
def test_kv_verdict():
    from hiscli.fitting.params import kv_verdict

    assert kv_verdict(2.665e9) == "ok"
    assert kv_verdict(7.4e7) == "ok"  # low but a damper valve's: the decay gates catch the case
    assert kv_verdict(3e12).startswith("unusable") and "outside the range" in kv_verdict(3e12)
    assert kv_verdict(1e5).startswith("unusable")
    assert "bound" in kv_verdict(2.665e9, at_bound=True)
    assert kv_verdict(float("nan")).startswith("unusable")


def test_theory2_at_its_search_bound_is_marked_unusable(cfg):
    """Data made at k_v = 2.665e9, searched from a Theory 1 value 100× too low (range ×/÷ 30): the fit
    ends on the bound, and the verdict (summary and Table 4) says unusable, not a plain k_v."""
    from hiscli.fitting.forced import FRFData, FRFModel, fit_theory2, table4

    f = np.arange(0.5, 20.01, 0.5)
    d = FRFData(frequency_hz=f, magnitude=np.zeros((f.size, 3)), arrangement="anti-oppositional",
                mass_config=4, mean_pressure_Pa=20e5)
    d.magnitude = FRFModel(cfg, d).magnitudes({"k_v_cyl": 2.665e9})
    ok = fit_theory2(cfg, [d], 2.665e9)
    assert ok.verdict == "ok" and ok.k_v == pytest.approx(2.665e9, rel=1e-3)
    bad = fit_theory2(cfg, [d], 2.665e7)
    assert bad.verdict.startswith("unusable") and "bound" in bad.verdict
    assert bad.as_dict()["verdict"] == bad.verdict
    assert list(table4([("ok", ok), ("bad", bad)]).verdict) == ["ok", bad.verdict]


def test_theory1_on_implausible_damping_is_marked_unusable(cfg):
    """Modes with ζ = 1e-5 (the issue's multi-push event): k_v,cyl runs to its bound; the verdict says so."""
    import pandas as pd

    from hiscli.fitting.modal import ModalData, theory1

    rows = [{"mass_config": 1, "mode": m, "omega_n_rad_s": w, "zeta": 1e-5} for m, w in
            (("bounce", 8.4), ("roll", 13.5))]
    r = theory1(cfg, ModalData(pd.DataFrame(rows), "anti-oppositional", 10e5, "multi.csv"))
    assert r.as_dict()["verdict"].startswith("unusable"), r.joint.report.params
    assert r.intervals().verdict.str.startswith("unusable").all()
