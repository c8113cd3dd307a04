"""Data checks of an imported record (specs/daq-import.md): clipping, dropouts (NaN runs, repeated samples,
gaps in the time base), polarity, too few cycles or too short a decay; offsets and drifts are removed by
the importer and reported here too.

A check finds `Finding`s: which check, source, channel, time and what.  The importer decides the
severity: a dropout or clipping inside an event or step makes it unusable (an error naming the channel
and the time); anywhere else it is a warning.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from hiscli.io.segment import _runs

CLIP_RUN = 3  # samples at the channel's extreme in a row: a flat top
REPEAT_S = 0.05  # identical samples in a row for this long (and ≥ 5): a held value, a dropout


@dataclass
class Finding:
    check: str  # clipping | nan | repeated | gap | offset | polarity | cycles | decay
    source: str
    channel: str
    t_s: float  # time of the start, s in the source's own time (its start time added)
    duration_s: float
    message: str
    severity: str = "warning"  # warning | error | info
    member: str | None = None  # the event or step it falls in

    def line(self) -> str:
        where = f"{self.source}: {self.channel}" if self.channel else self.source
        return f"{where}: {self.message}"

    def as_dict(self) -> dict:
        return asdict(self)


def _spans(mask: np.ndarray, min_len: int) -> list[tuple[int, int]]:
    return [(a, b) for a, b in _runs(mask) if b - a >= min_len]


def data_problems(name: str, x: np.ndarray, fs: float, source: str,
                  t0: float = 0.0) -> list[tuple[int, int, Finding]]:
    """(start, end, finding) of NaN runs, flat tops at the extremes and held values in channel x, whose
    first sample is at t0 (times in the file's time)."""
    out = []
    nan = np.isnan(x)
    for a, b in _spans(nan, 1):
        out.append((a, b, Finding("nan", source, name, t0 + a / fs, (b - a) / fs,
                                  f"{b - a} NaN sample(s) at t = {t0 + a / fs:.3f} s (a dropout)")))
    good = x[~nan]
    if good.size == 0:
        return out
    hi, lo = float(good.max()), float(good.min())
    for val in (hi, lo) if hi != lo else (hi,):
        for a, b in _spans(x == val, CLIP_RUN):
            out.append((a, b, Finding("clipping", source, name, t0 + a / fs, (b - a) / fs,
                                      f"clipped: {b - a} samples flat at its extreme {val:+.6g} from "
                                      f"t = {t0 + a / fs:.3f} s")))
    same = np.zeros(len(x), bool)
    same[1:] = x[1:] == x[:-1]
    same &= (x != hi) & (x != lo)
    for a, b in _spans(same, max(5, int(REPEAT_S * fs))):
        out.append((a - 1, b, Finding("repeated", source, name, t0 + (a - 1) / fs, (b - a + 1) / fs,
                                      f"{b - a + 1} repeated samples ({x[a]:.6g}) from "
                                      f"t = {t0 + (a - 1) / fs:.3f} s (a held value: dropout)")))
    return out


def gap_problems(gaps: list[tuple[float, float]], t0: float, fs: float, source: str,
                 channel: str) -> list[tuple[int, int, Finding]]:
    out = []
    for t, dur in gaps:
        i = int(round((t - t0) * fs))
        out.append((i, i + 2, Finding("gap", source, channel, t, dur,
                                      f"the time base jumps by {dur:.6g} s at t = {t:.3f} s "
                                      "(missing samples)")))
    return out


def overlap(a: int, b: int, start: int, end: int) -> bool:
    return a < end and b > start


def polarity_stepped(phase_wl_drive: np.ndarray, source: str) -> list[Finding]:
    """wheel_left is the acceleration of the drive displacement: opposite phase (ÿ = −ω² y)."""
    inphase = np.cos(phase_wl_drive) > 0
    if inphase.sum() > len(inphase) / 2:
        return [Finding("polarity", source, "wheel_left", 0.0, 0.0,
                        f"polarity disagrees with drive: in phase with the displacement in "
                        f"{int(inphase.sum())} of {len(inphase)} steps (an acceleration is in opposite "
                        "phase); check its sign/scale")]
    return []


def polarity_free(first_peaks: dict[str, list[float]], source: str) -> list[Finding]:
    """Pushes are downward: the pushed side's sprung sensor goes down first."""
    out = []
    for ch, peaks in first_peaks.items():
        up = sum(p > 0 for p in peaks)
        if peaks and up > len(peaks) / 2:
            out.append(Finding("polarity", source, ch, 0.0, 0.0,
                               f"polarity disagrees with the other channels: the first peak is up in {up} of "
                               f"{len(peaks)} pushes on its side (pushes go down); check its sign/scale"))
    return out
