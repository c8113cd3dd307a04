"""The typed result every reader returns, and the time-base checks they share."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from hiscli.errors import InputError

GAP_FACTOR = 1.5  # a time step above this multiple of the median step is a gap (dropout)
RATE_TOL = 1e-6  # relative: rates that differ by less are the same rate


@dataclass
class SourceOptions:
    """What a reader needs from the map's `source` section (all optional)."""

    format: str | None = None
    time_column: str | None = None
    sample_rate_hz: float | None = None
    group: str | None = None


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
    """A whole acquisition file as read: its channels by name."""

    path: str
    format: str
    channels: dict[str, SourceChannel]
    aliases: dict[str, str] = field(default_factory=dict)  # other names of channels (uff node:dir)

    def get(self, name: str, where: str) -> SourceChannel:
        name = self.aliases.get(name, name)
        if name not in self.channels:
            near = ", ".join(list(self.channels)[:12])
            raise InputError(where, f"channel {name!r} is not in {self.path} (it has: {near}"
                                    f"{', ...' if len(self.channels) > 12 else ''})")
        return self.channels[name]

    def listing(self) -> list[str]:
        return [f"{self.path}\t{ch.listing()}" for ch in self.channels.values()]


def time_base(t: np.ndarray, where: str) -> tuple[float, float, list[tuple[float, float]]]:
    """(rate Hz, t0 s, gaps) of stored time stamps `t`.

    The rate is 1/median(Δt).  Time going backwards or standing still is an error naming the sample;
    a step longer than GAP_FACTOR·median is a gap (a dropout, reported by the checks)."""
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
    # the rate from the ends when there are no gaps (more precise than one median step)
    rate = (t.size - 1) / (t[-1] - t[0]) if not gaps else 1.0 / step
    return float(rate), float(t[0]), gaps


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
        raise InputError(where, f"sample {i} is not a number ({str(raw.iloc[i])[:30]!r})")
    return arr
