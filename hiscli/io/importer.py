"""`his import`: acquisition files + import map -> a recording (specs/daq-import.md).

    read (hiscli.io.daq)  ->  map to rig channels in SI (hiscli.io.importmap)  ->  checks
    ->  events or steps (hiscli.io.segment)  ->  offset and drift removed per member  ->  Recording

Each SOURCE is read, checked and segmented alone; their events or steps are joined in the order given.
Offset and drift, per member and channel: free decay, the line through the quiet samples (pre-trigger and
the last second); stepped sine, c0 + c1·t of the least-squares fit c0 + c1 t + a cos ωt + b sin ωt.
Pressure channels are kept as they are (gauge Pa), their mean checked against setup.mean_pressure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pandas as pd

import hiscli
from hiscli.errors import InputError
from hiscli.io.checks import (
    Finding,
    data_problems,
    gap_problems,
    overlap,
    polarity_free,
    polarity_stepped,
    step_amplitudes,
    wheel_sprung_correlation,
)
from hiscli.io.daq import SourceOptions, read_source
from hiscli.io.daq.base import RATE_TOL
from hiscli.io.importmap import P_ATM, ImportMap, resolve_unit
from hiscli.io.segment import Span, find_events, find_steps
from hiscli.io.types import CHANNELS, MIN_DECAY_S, SPRUNG, WHEELS, Event, Recording, Step, known_dimension

MIN_STEP_CYCLES = 2.0  # fewer: the step is dropped (the format needs 2)
FEW_CYCLES = 10.0  # fewer: a warning
GIVEN_SNR = 10.0  # a step given in the map: its sine's amplitude at least this × its noise (σ_X)
PRESSURE_WARN, PRESSURE_ERROR = 0.10, 0.30  # a pressure mean this far off setup.mean_pressure (relative)


@dataclass
class SourceRecord:
    """One source mapped to rig channels, in SI, on one time base."""

    path: str
    fs: float
    t0: float
    data: dict[str, np.ndarray]
    units: dict[str, str]
    problems: list = field(default_factory=list)  # (start, end, Finding)
    notes: list = field(default_factory=list)  # Findings of the reader and the units (warnings)


@dataclass
class ImportResult:
    recording: Recording
    members: list[dict]
    findings: list[Finding]
    records: list[SourceRecord]
    spans: list[list[Span]]
    dropped: list[dict] = field(default_factory=list)  # plateaus or pushes seen and not kept, with why
    excluded: list[dict] = field(default_factory=list)  # members the map's `exclude:` left out, with reason

    def table(self) -> pd.DataFrame:
        return pd.DataFrame([{k: v for k, v in m.items() if not isinstance(v, dict)} for m in self.members])

    @property
    def warnings(self) -> list[str]:
        """The import's warnings, one line each (what the recording carries as `import_warnings`)."""
        return [f.line() for f in self.findings if f.severity == "warning"]

    def as_dict(self) -> dict:
        key = "events" if self.recording.kind == "free-decay" else "steps"
        return {"kind": self.recording.kind, key: self.members, "dropped": self.dropped,
                "excluded": self.excluded,
                "checks": [f.as_dict() for f in self.findings]}


def _options(m: ImportMap) -> SourceOptions:
    s = m.source
    return SourceOptions(format=s.format, time_column=s.time_column, sample_rate_hz=s.sample_rate,
                         group=s.group, delimiter=s.delimiter, decimal=s.decimal, encoding=s.encoding,
                         skip_rows=s.skip_rows, time_unit=s.time_unit)


def map_source(path: Path, m: ImportMap, map_where: str) -> SourceRecord:
    """Read one source and map its channels to the rig's, in SI, on one time base."""
    src = read_source(path, _options(m))
    chans = {rig: src.get(cm.source, f"{map_where}: channels.{rig}.from") for rig, cm in m.channels.items()}
    for ch in chans.values():
        if ch.rate_hz is None:
            raise InputError(f"{path}: {ch.name}", "no sample rate: give source.time_column or "
                                                  "source.sample_rate in the map")
    rates = {rig: ch.rate_hz for rig, ch in chans.items()}
    r0 = max(rates.values())
    mixed = any(abs(r - r0) > RATE_TOL * r0 for r in rates.values())
    gaps = []
    if mixed and m.source.resample is False:
        desc = ", ".join(f"{chans[r].name} {rates[r]:g} Hz" for r in rates)
        raise InputError(str(path), f"mixed sample rates ({desc}); set source.resample in the map to "
                                    "resample them to one time base")
    if mixed or (m.source.resample not in (False, True)):
        fs = r0 if m.source.resample is True else float(m.source.resample)
        t_lo = max(ch.t0_s for ch in chans.values())
        t_hi = min(ch.t0_s + (len(ch.values) - 1) / ch.rate_hz for ch in chans.values())
        t = t_lo + np.arange(int(math.floor((t_hi - t_lo) * fs)) + 1) / fs
        raw = {rig: np.interp(t, ch.time(), ch.values) for rig, ch in chans.items()}
        t0 = t_lo
    else:
        fs = r0
        n = min(len(ch.values) for ch in chans.values())
        raw = {rig: ch.values[:n] for rig, ch in chans.items()}
        t0 = next(iter(chans.values())).t0_s
        gaps = next(iter(chans.values())).gaps
    if min(len(v) for v in raw.values()) < 2:
        raise InputError(str(path), "is empty (fewer than 2 samples)")
    _check_rate(fs, path, m)
    data, units, problems = {}, {}, []
    notes = source_notes(src, {ch.name: rig for rig, ch in chans.items()})
    for rig, v in raw.items():
        fac, unit, note = _unit(rig, m.channels[rig], chans[rig], path, map_where)
        problems += data_problems(rig, v, fs, str(path), t0)  # on the stored values (flat tops are exact)
        data[rig] = v * fac - (P_ATM if m.channels[rig].absolute else 0.0)
        units[rig] = unit
        if note:
            notes.append(Finding("unit", str(path), rig, t0, 0.0, note))
    problems += gap_problems(gaps, t0, fs, str(path), "time")
    return SourceRecord(str(path), fs, t0, data, units, problems, notes)


MIN_RATE_HZ = 20.0  # the rig's modes and steps reach 20 Hz; a lower rate is a misread time base


def _check_rate(fs: float, path: Path, m: ImportMap) -> None:
    if fs < MIN_RATE_HZ:
        hint = (" (a time column in ms read as s? set source.time_unit: ms)" if m.source.time_column else
                " (check source.sample_rate)")
        raise InputError(str(path), f"sample rate {fs:.6g} Hz is below {MIN_RATE_HZ:g} Hz{hint}")


def _unit(rig: str, cm, ch, path: Path, map_where: str) -> tuple[float, str, str | None]:
    """(factor to SI, SI unit, warning) of rig channel `rig` read from source channel `ch`."""
    try:
        return resolve_unit(rig, cm, ch.unit, f"{path}: {ch.name}")
    except ValueError as exc:
        raise InputError(f"{map_where}: channels.{rig}.unit", str(exc)) from None


def source_notes(src, mapped: dict[str, str]) -> list[Finding]:
    """The reader's warnings about the file, its time base and the mapped channels (not the channels
    the map leaves out), as Findings; times in the file's time."""
    return [Finding("source", src.path, mapped.get(n, n), 0.0 if t is None else t, 0.0, msg)
            for n, t, msg in src.warnings if n in mapped or n not in src.channels]


def _filled(x: np.ndarray) -> np.ndarray:
    bad = np.isnan(x)
    if not bad.any():
        return x
    i = np.arange(len(x))
    return np.interp(i, i[~bad], x[~bad]) if (~bad).any() else np.zeros_like(x)


def _line(t: np.ndarray, x: np.ndarray) -> tuple[float, float]:
    if len(t) < 2:
        return (float(x.mean()) if len(x) else 0.0), 0.0
    c1, c0 = np.polyfit(t, x, 1)
    return float(c0), float(c1)


def _sine_trend(x: np.ndarray, fs: float, f: float) -> tuple[float, float, complex]:
    t = np.arange(len(x)) / fs
    w = 2 * np.pi * f
    A = np.column_stack([np.ones_like(t), t, np.cos(w * t), np.sin(w * t)])
    c = np.linalg.lstsq(A, x, rcond=None)[0]
    return float(c[0]), float(c[1]), complex(c[2], -c[3])


def run_import(m: ImportMap, sources: list[Path], map_where: str) -> ImportResult:
    kind = m.setup.kind
    records = [map_source(Path(p), m, map_where) for p in sources]
    fs = records[0].fs
    for r in records[1:]:
        if abs(r.fs - fs) > RATE_TOL * fs:
            raise InputError(r.path, f"sample rate {r.fs:g} Hz differs from {records[0].path} ({fs:g} Hz)")
    rigs = [c for c in CHANNELS if c in m.channels] + [c for c in m.channels if c not in CHANNELS]
    findings: list[Finding] = []
    members: list[dict] = []
    arrays: list = []
    all_spans: list[list[Span]] = []
    dropped: list[dict] = []
    excluded: list[dict] = []
    n_seen = 0  # members are named by their place among all found, excluded ones included
    for i_src, rec in enumerate(records):
        filled = {k: _filled(v) for k, v in rec.data.items()}
        lost: list[Span] = []
        spans = _segment(m, rec, filled, i_src, lost)
        names_start = len(members)
        spans = _screen(spans, rec, kind, findings, names_start, lost)
        dropped += _dropped(lost, rec, findings)
        ranges = _exclude_ranges(m, i_src, rec)
        rec.problems = [p for p in rec.problems if not any(overlap(p[0], p[1], a, b) for a, b, _ in ranges)]
        kept = []
        what = "event" if kind == "free-decay" else "step"
        for span in spans:
            name, n_seen = f"{n_seen:03d}", n_seen + 1
            why = _exclusion(m, i_src, name, span, ranges)
            if why is not None:
                t0, t1 = span.start / fs + rec.t0, span.end / fs + rec.t0
                excluded.append({"name": name, "source": rec.path, "start_s": t0, "end_s": t1, "reason": why})
                findings.append(Finding("excluded", rec.path, "", t0, t1 - t0,
                                        f"{what} {name} ({t0:.3f}–{t1:.3f} s) excluded by the map: {why}",
                                        severity="info"))
                rec.problems = [p for p in rec.problems if not overlap(p[0], p[1], span.start, span.end)]
                continue
            kept.append(span)
            for a, b, f in rec.problems:
                if overlap(a, b, span.start, span.end):
                    f.member = name
                    raise InputError(f"{rec.path}: {f.channel}", f"{f.message}, inside {what} {name} "
                                     f"({span.start / fs + rec.t0:.3f}–{span.end / fs + rec.t0:.3f} s): "
                                     f"unusable; to leave it out, add to the map exclude: "
                                     f"[{{{what}: \"{name}\", reason: ...}}]")
            block, info = _member(m, rec, filled, span, rigs)
            members.append({"name": name, "source": rec.path, "start_s": span.start / fs + rec.t0,
                            "end_s": span.end / fs + rec.t0, **info})
            arrays.append((block, span))
        for _, _, f in rec.problems:
            if f.member is None:
                findings.append(f)
        findings += rec.notes
        findings += _polarity(m, rec, members[names_start:], arrays[names_start:], rigs)
        all_spans.append(kept)
    if not members:
        raise InputError(", ".join(map(str, sources)),
                         f"no {'push (free-decay event)' if kind == 'free-decay' else 'step'} found")
    findings += _offset_summary(members, rigs, kind)
    findings += _pressure_means(m, members, rigs, ", ".join(map(str, sources)))
    rec_out = _recording(m, arrays, members, rigs, records, fs, sources)
    rec_out.attrs["import_warnings"] = [f.line() for f in findings if f.severity == "warning"]  # they travel
    return ImportResult(rec_out, members, findings, records, all_spans, dropped, excluded)


def _exclude_ranges(m: ImportMap, i_src: int, rec: SourceRecord) -> list[tuple[int, int, str]]:
    """The map's excluded time ranges in this source: (first sample, end sample, reason)."""
    out = []
    for e in m.exclude:
        if e.start is not None and e.file in (None, i_src):
            a, b = (e.start - rec.t0) * rec.fs, (e.end - rec.t0) * rec.fs
            out.append((int(math.floor(a)), int(math.ceil(b)), e.reason))
    return out


def _exclusion(m: ImportMap, i_src: int, name: str, span: Span, ranges) -> str | None:
    """Why the map leaves this member out (its name, or a time range it overlaps), or None."""
    for e in m.exclude:
        if e.name == name and e.file in (None, i_src):
            return e.reason
    for a, b, reason in ranges:
        if overlap(a, b, span.start, span.end):
            return reason
    return None


def _dropped(lost: list[Span], rec: SourceRecord, findings: list[Finding]) -> list[dict]:
    """Each plateau or push seen and not kept: a warning (stderr, checks) and an entry of `dropped`, with
    its source time, frequency and why."""
    out = []
    for s in sorted(lost, key=lambda x: x.start):
        a, b = s.info.get("plateau", (s.start, s.end))
        t0, t1 = a / rec.fs + rec.t0, b / rec.fs + rec.t0
        f = s.frequency_hz
        what = f"plateau at {f:.6g} Hz" if f is not None else "push"
        findings.append(Finding("dropped", rec.path, "", t0, t1 - t0,
                                f"{what} at t = {t0:.3f}–{t1:.3f} s dropped: {s.info['why']}"))
        out.append({"source": rec.path, "start_s": t0, "end_s": t1, "frequency_Hz": f,
                    "why": s.info["why"]})
    return out


def _segment(m: ImportMap, rec: SourceRecord, filled: dict, i_src: int, lost: list) -> list[Span]:
    fs, seg = rec.fs, m.segment
    if m.setup.kind == "free-decay":
        return find_events(np.column_stack([filled[c] for c in SPRUNG]), fs,
                           pre_trigger_s=seg.pre_trigger, threshold=seg.threshold)
    if m.setup.steps is not None:
        return _given_steps(m, rec, filled, i_src)
    ref_name = "drive" if "drive" in filled else "wheel_left"
    resp = np.column_stack([filled[c] for c in (*WHEELS, *SPRUNG)])
    return find_steps(filled[ref_name], fs, resp, ref_is_acceleration=ref_name == "wheel_left",
                      min_step_s=seg.min_step, settle_s=seg.settle, dropped=lost)


def _given_steps(m: ImportMap, rec: SourceRecord, filled: dict, i_src: int) -> list[Span]:
    """The map's step list for this source, each checked to hold a sine (not noise) at its frequency."""
    from hiscli.io.segment import as_displacement, refine_frequency

    fs = rec.fs
    name = "drive" if "drive" in filled else "wheel_left"
    ref = filled[name]
    out = []
    for j, st in enumerate(m.setup.steps):
        if st.file != i_src:
            continue
        a, b = int(round((st.start - rec.t0) * fs)), int(round((st.end - rec.t0) * fs))
        if not (0 <= a < b <= len(ref)):
            raise InputError(f"setup.steps.{j}", f"{st.start:g}–{st.end:g} s is outside {rec.path}")
        f = st.frequency
        if f is None:
            y = ref if name == "drive" else as_displacement(ref, fs)
            spec = np.abs(np.fft.rfft((y[a:b] - y[a:b].mean()) * np.hanning(b - a), 8 * (b - a)))
            f0 = float(np.fft.rfftfreq(8 * (b - a), 1 / fs)[np.argmax(spec[1:]) + 1])
            f = refine_frequency(ref, fs, f0, a, b)
        X, sig = step_amplitudes(ref[a:b, None], fs, f)
        if not abs(X[0]) >= GIVEN_SNR * sig[0]:
            raise InputError(f"setup.steps.{j}", f"{st.start:g}–{st.end:g} s holds no steady sine at {f:.4g} "
                             f"Hz in {name} (its amplitude is {abs(X[0]) / sig[0]:.2g} × its noise, "
                             f"{GIVEN_SNR:g} needed): noise, not a step")
        out.append(Span(a, b, frequency_hz=f, info={"given": True}))
    return out


def _screen(spans: list[Span], rec: SourceRecord, kind: str, findings: list, n0: int,
            lost: list) -> list[Span]:
    """Drop members too short to analyse (into `lost`, with why); warn about few cycles."""
    out = []
    for s in spans:
        if kind == "free-decay":
            after = (s.end - s.info.get("onset", s.start)) / rec.fs
            if after < MIN_DECAY_S:
                s.info["why"] = f"too short (its decay lasts {after:.3g} s before the next push or the end)"
                lost.append(s)
                continue
        else:
            cyc = (s.end - s.start) / rec.fs * s.frequency_hz
            if cyc < MIN_STEP_CYCLES:
                s.info["why"] = f"too short ({cyc:.3g} cycles of steady state, {MIN_STEP_CYCLES:g} needed)"
                s.info.setdefault("plateau", (s.start, s.end))
                lost.append(s)
                continue
            if cyc < FEW_CYCLES:
                findings.append(Finding("cycles", rec.path, "", s.start / rec.fs + rec.t0,
                                        (s.end - s.start) / rec.fs, f"step at {s.frequency_hz:.6g} Hz (t = "
                                        f"{s.start / rec.fs + rec.t0:.3f} s) holds only {cyc:.3g} cycles of "
                                        "steady state"))
        out.append(s)
    return out


def _member(m: ImportMap, rec: SourceRecord, filled: dict, span: Span, rigs: list[str]):
    fs = rec.fs
    a, b = span.start, span.end
    cols, trend = [], {}
    t = np.arange(b - a) / fs
    info: dict = {}
    if m.setup.kind == "free-decay":
        on = span.info.get("onset", a)
        quiet = np.zeros(b - a, bool)
        quiet[: max(0, on - a - int(0.02 * fs))] = True
        quiet[max(0, b - a - int(fs)):] = True
        for rig in rigs:
            x = filled[rig][a:b]
            if _kept_as_is(rig):
                cols.append(x)
                trend[rig] = {"mean": float(x.mean())}
                continue
            if quiet.sum() >= 2:
                c0, c1 = _line(t[quiet], x[quiet])
            else:
                c0, c1 = float(x[: max(1, on - a)].mean()), 0.0
            cols.append(x - (c0 + c1 * t))
            trend[rig] = {"offset": c0, "drift_per_s": c1}
        info.update(impulse_side=span.impulse_side, impulse_time_s=(span.impulse_index - a) / fs,
                    first_peak=span.info["first_peak"])
    else:
        X = {}
        for rig in rigs:
            x = filled[rig][a:b]
            c0, c1, X[rig] = _sine_trend(x, fs, span.frequency_hz)
            if _kept_as_is(rig):
                cols.append(x)
                trend[rig] = {"mean": float(x.mean())}
                continue
            cols.append(x - (c0 + c1 * t))
            trend[rig] = {"offset": c0, "drift_per_s": c1}
        amp = abs(X["drive"]) if "drive" in X else m.setup.amplitude
        if amp is None:
            raise InputError("setup.amplitude", "a stepped-sine import without a drive channel needs "
                                                "setup.amplitude (the nominal drive amplitude)")
        info.update(frequency_Hz=span.frequency_hz, amplitude_m=float(amp),
                    cycles=(b - a) / fs * span.frequency_hz)
        if "plateau" in span.info:  # the drive's full-amplitude stretch; before `start_s`: the transient
            info["drive_plateau_s"] = [p / fs + rec.t0 for p in span.info["plateau"]]
        if "drive" in X:
            info["phase_wheel_left_drive_rad"] = float(np.angle(X["wheel_left"] / X["drive"]))
    info["trend"] = trend
    return np.column_stack(cols), info


def _polarity(m: ImportMap, rec: SourceRecord, members: list[dict], arrays: list, rigs: list[str]):
    """The polarity checks (hiscli.io.checks) on one source's members: an error naming the channel and the
    scale that fixes it, or with `checks: {polarity: warn}` in the map a warning."""
    if not members:
        return []
    if m.setup.kind == "stepped-sine":
        amps = [step_amplitudes(block, rec.fs, mm["frequency_Hz"]) for (block, _), mm in zip(arrays, members,
                                                                                          strict=True)]
        X = {c: np.array([a[0][i] for a in amps]) for i, c in enumerate(rigs)}
        sig = {c: np.array([a[1][i] for a in amps]) for i, c in enumerate(rigs)}
        found = polarity_stepped(X, sig, np.array([mm["frequency_Hz"] for mm in members]), rec.path)
    else:
        events = []
        for (block, _), mm in zip(arrays, members, strict=True):
            cols = {c: block[:, i] for i, c in enumerate(rigs)}
            events.append({"side": mm["impulse_side"], "first_peak": mm["first_peak"],
                           "corr": wheel_sprung_correlation(cols, rec.fs)})
        found = polarity_free(events, rec.path)
    for f in found:
        fix = f"channels.{f.channel}.scale: {-m.channels[f.channel].scale:g}"
        if f.other is not None:
            fix += f" (or channels.{f.other}.scale: {-m.channels[f.other].scale:g})"
        f.message += f"; if it is mounted upside down, set {fix} in the map"
        if m.checks.polarity == "warn":
            f.severity = "warning"
        else:
            raise InputError(f"{rec.path}: {f.channel}", f"{f.message} (or checks: {{polarity: warn}})")
    return found


def _kept_as_is(rig: str) -> bool:
    """Pressures keep their mean (gauge Pa): the circuit's mean pressure is data, not an offset."""
    return known_dimension(rig) == "pressure"


def _pressure_means(m: ImportMap, members: list[dict], rigs: list[str], source: str) -> list[Finding]:
    """Each pressure channel's mean over the members against setup.mean_pressure: a warning beyond
    PRESSURE_WARN, an error beyond PRESSURE_ERROR (relative); not checked when the setup gives none."""
    out, p0 = [], m.setup.mean_pressure
    for rig in (r for r in rigs if _kept_as_is(r)):
        mean = float(np.mean([mm["trend"][rig]["mean"] for mm in members]))
        if p0 <= 0:
            out.append(Finding("pressure", source, rig, 0.0, 0.0, f"mean {mean / 1e5:.4g} bar (gauge) kept; "
                               "not checked: the setup gives no mean_pressure", severity="info"))
            continue
        dev = mean / p0 - 1.0
        msg = (f"mean {mean / 1e5:.4g} bar (gauge) is {100 * dev:+.3g} % off setup.mean_pressure "
               f"{p0 / 1e5:.4g} bar")
        hint = " (an absolute sensor needs absolute: true on its channel; check its unit and scale)"
        if abs(dev) > PRESSURE_ERROR:
            raise InputError(f"{source}: {rig}", msg + f", beyond {100 * PRESSURE_ERROR:g} %" + hint)
        sev = "warning" if abs(dev) > PRESSURE_WARN else "info"
        out.append(Finding("pressure", source, rig, 0.0, 0.0, msg + (hint if sev == "warning" else ""),
                           severity=sev))
    return out


def _offset_summary(members: list[dict], rigs: list[str], kind: str) -> list[Finding]:
    out = []
    for rig in (r for r in rigs if not _kept_as_is(r)):
        off = np.array([mm["trend"][rig]["offset"] for mm in members])
        dr = np.array([mm["trend"][rig]["drift_per_s"] for mm in members])
        out.append(Finding("offset", members[0]["source"], rig, 0.0, 0.0,
                           f"offset {off.min():.4g} to {off.max():.4g} and drift up to "
                           f"{np.abs(dr).max():.3g} per s (SI units) removed from {len(members)} "
                           f"{'events' if kind == 'free-decay' else 'steps'}", severity="info"))
    return out


def _recording(m: ImportMap, arrays, members, rigs, records, fs, sources) -> Recording:
    s = m.setup
    if s.impulse_sides is not None and len(s.impulse_sides) != len(members):
        raise InputError("setup.impulse_sides", f"{len(s.impulse_sides)} sides given for {len(members)} "
                                                "events found")
    events, steps = [], []
    for i, ((block, _), mm) in enumerate(zip(arrays, members, strict=True)):
        if s.kind == "free-decay":
            side = s.impulse_sides[i] if s.impulse_sides is not None else mm["impulse_side"]
            mm["impulse_side"] = side
            events.append(Event(block, side, mm["impulse_time_s"], mm["name"]))
        else:
            steps.append(Step(block, mm["frequency_Hz"], mm["amplitude_m"], mm["name"]))
    units = records[0].units
    attrs = {"description": f"imported by his import from {', '.join(Path(p).name for p in sources)}",
             "software": f"hiscli {hiscli.__version__}",
             "created": datetime.now(UTC).isoformat(timespec="seconds")}
    if s.rig:
        attrs["rig"] = s.rig
    if s.description:
        attrs["description"] = s.description
    if s.synthetic is not None:
        attrs["synthetic"] = bool(s.synthetic)
    extra = [c for c in rigs if c not in CHANNELS]
    return Recording(kind=s.kind, arrangement=s.arrangement, dampers_installed=s.dampers_installed,
                     mass_config=s.mass_config, mean_pressure_Pa=s.mean_pressure, sample_rate_Hz=fs,
                     channels=list(rigs), sprung_sensor_offset_m=s.sprung_sensor_offset, events=events,
                     steps=steps, attrs=attrs, channel_units=[units[c] for c in rigs] if extra else None)
