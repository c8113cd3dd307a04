"""The typed result every reader returns, and the time-base checks they share."""

from __future__ import annotations

import contextlib
import io
import logging
import warnings
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from hiscli.errors import InputError

GAP_FACTOR = 1.5  # a time step above this multiple of the median step is a gap (dropout)
RATE_TOL = 1e-6  # relative: rates that differ by less are the same rate
UNIFORM_TOL = 1e-3  # relative: time steps further from the median step make a non-uniform time base


@dataclass
class SourceOptions:
    """What a reader needs from the map's `source` section (all optional)."""

    format: str | None = None
    time_column: str | None = None
    sample_rate_hz: float | None = None
    group: str | None = None
    delimiter: str | None = None  # csv: None sniffed among ",", ";", tab
    decimal: str = "."  # csv
    encoding: str = "utf-8"  # csv
    skip_rows: int | None = None  # csv: preamble lines before the header row (None: none, checked)
    time_unit: str | None = None  # csv: the time column's unit (None: its header's [unit], else s)


@dataclass
class SourceChannel:
    """One channel of a file: samples, the unit the file states ('' if none) and its time base."""

    name: str
    values: np.ndarray  # float64
    unit: str
    rate_hz: float | None  # None: the file gives no rate (csv without time column or map sample_rate)
    t0_s: float = 0.0  # time of the first sample
    gaps: list[tuple[float, float]] = field(default_factory=list)  # (time, duration) of time-base gaps

    def time(self) -> np.ndarray:
        return self.t0_s + np.arange(len(self.values)) / self.rate_hz

    def listing(self) -> str:
        rate = f"{self.rate_hz:g} Hz" if self.rate_hz else "rate unknown"
        return f"{self.name}\t{self.unit or '-'}\t{rate}\t{len(self.values)} samples"


@dataclass
class Source:
    """A whole acquisition file as read: its channels by their unique (long) names.

    `aliases` are the other names a channel goes by (a bare TDMS channel name, a UFF `node:direction`,
    an MDF signal name): alias -> every channel it names.  `warnings` are (channel, t_s, message) of what
    the reader noticed (a non-uniform time base, a truncated record, the reader library's own warnings);
    t_s in the file's time, or None."""

    path: str
    format: str
    channels: dict[str, SourceChannel]
    aliases: dict[str, list[str]] = field(default_factory=dict)
    warnings: list[tuple[str, float | None, str]] = field(default_factory=list)
    time_column: tuple[str, str, int] | None = None  # csv: (name, unit, samples) of the time base

    def add_alias(self, alias: str, name: str) -> None:
        if alias != name and name not in self.aliases.setdefault(alias, []):
            self.aliases[alias].append(name)

    def get(self, name: str, where: str) -> SourceChannel:
        if name in self.channels:  # a unique long name always works
            return self.channels[name]
        hits = self.aliases.get(name, [])
        if len(hits) > 1:
            raise InputError(where, f"{name!r} names {len(hits)} channels of {self.path} "
                                    f"({', '.join(map(repr, hits))}): give one of these names")
        if not hits:
            near = ", ".join(list(self.channels)[:12])
            raise InputError(where, f"channel {name!r} is not in {self.path} (it has: {near}"
                                    f"{', ...' if len(self.channels) > 12 else ''})")
        return self.channels[hits[0]]

    def listing(self) -> list[str]:
        out = [f"{self.path}\t{ch.listing()}" for ch in self.channels.values()]
        if self.time_column:
            name, unit, n = self.time_column
            out.insert(0, f"{self.path}\t{name}\t{unit}\ttime column\t{n} samples")
        return out


def time_base(t: np.ndarray, where: str) -> tuple[float, float, list[tuple[float, float]], str | None]:
    """(rate Hz, t0 s, gaps, non-uniformity) of stored time stamps `t`.

    The rate is 1/median(Δt): a cut file's short first step or a gap does not bias it.  Where every
    step is within UNIFORM_TOL of the median, the mean step (t_last − t_0)/(n − 1) refines it (the same
    rate, free of the rounding of single stamps).  Time going backwards or standing still is an error
    naming the sample; a step longer than GAP_FACTOR·median is a gap (a dropout, reported by the
    checks); other steps off the median by more than UNIFORM_TOL give the non-uniformity warning, which
    names where (in the file's time)."""
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        raise InputError(where, f"only {t.size} time stamp(s): no time base")
    bad = ~np.isfinite(t)
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(where, f"time stamp {i} is not a number")
    dt = np.diff(t)
    back = dt <= 0
    if back.any():
        i = int(np.argmax(back)) + 1
        what = "goes backwards" if dt[i - 1] < 0 else "stands still"
        raise InputError(where, f"time {what} at sample {i} ({t[i - 1]:.6g} s -> {t[i]:.6g} s)")
    step = float(np.median(dt))
    big = np.nonzero(dt > GAP_FACTOR * step)[0]
    gaps = [(float(t[i]), float(dt[i] - step)) for i in big]
    off = np.abs(dt / step - 1.0) > UNIFORM_TOL
    off[big] = False
    note = None
    if off.any():
        i = int(np.argmax(off))
        worst = float(np.max(np.abs(dt[off] / step - 1.0)))
        note = (f"time base not uniform within {UNIFORM_TOL:.1%}: {int(off.sum())} of {dt.size} steps "
                f"differ from the median step {step:.6g} s (by up to {worst:.2%}), the first at "
                f"t = {t[i]:.6g} s; the rate is taken as {1.0 / step:.6g} Hz")
        rate = 1.0 / step
    else:
        rate = (t.size - 1) / (t[-1] - t[0]) if not gaps else 1.0 / step
    return float(rate), float(t[0]), gaps, note


def header_unit(label: str) -> tuple[str, str]:
    """'AI0 body L [g]' -> ('AI0 body L [g]', 'g'); a label without [unit] or (unit) has unit ''."""
    s = label.strip()
    for o, c in ("[]", "()"):
        if s.endswith(c) and o in s:
            return label, s[s.rindex(o) + 1:-1].strip()
    return label, ""


def as_float(values, where: str) -> np.ndarray:
    """Samples as float64; text that is not a number is an error naming the sample."""
    raw = pd.Series(values)
    if raw.dtype.kind in "fiub":
        return raw.to_numpy(dtype=float)
    arr = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float)
    text = raw.astype(str).str.strip().str.lower()
    bad = np.isnan(arr) & raw.notna().to_numpy() & (text != "nan").to_numpy()
    if bad.any():
        i = int(np.argmax(bad))
        cell = str(raw.iloc[i]).strip()
        hint = ""
        if pd.Series([cell]).str.fullmatch(r"[-+]?\d+,\d+([eE][-+]?\d+)?").iloc[0]:
            hint = ": a decimal comma? set source.decimal: \",\" in the map"
        raise InputError(where, f"sample {i} is not a number ({cell[:30]!r}){hint}")
    return arr


@contextlib.contextmanager
def quiet(notes: list[str]):
    """Run a reader library with its stdout and stderr discarded (pyuff prints debug dumps) and its
    warnings (`warnings`, and `logging` at WARNING and above) appended to `notes`, once each.  While it
    runs, the log records reach only `notes`: the libraries' own handlers and the root's are set aside."""

    class _Keep(logging.Handler):
        def emit(self, record):
            notes.append(record.getMessage())

    root = logging.getLogger()
    saved_root = root.handlers
    saved = [(lg, lg.propagate, lg.handlers) for lg in _library_loggers()]
    root.handlers = [_Keep(logging.WARNING)]
    for lg, _, _ in saved:
        lg.propagate, lg.handlers = True, []
    sink = io.StringIO()
    try:
        with warnings.catch_warnings(record=True) as caught, contextlib.redirect_stdout(sink), \
                contextlib.redirect_stderr(sink):
            warnings.simplefilter("always")
            yield
        notes.extend(str(w.message) for w in caught)
    finally:
        root.handlers = saved_root
        for lg, prop, handlers in saved:
            lg.propagate, lg.handlers = prop, handlers
    notes[:] = list(dict.fromkeys(n.strip() for n in notes if n.strip()))


LIBRARIES = ("nptdms", "asammdf", "pyuff")


def _library_loggers() -> list[logging.Logger]:
    """The reader libraries' loggers and their modules' (npTDMS gives each module a handler of its own)."""
    names = [n for n in logging.root.manager.loggerDict if n.split(".")[0] in LIBRARIES]
    return [logging.getLogger(n) for n in sorted(set(names) | set(LIBRARIES))]
