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
POLARITY_LOW = 2.0  # steps up to this × the lowest frequency may be quasi-static (polarity_stepped)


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
    other: str | None = None  # polarity: the other channel that may be the one inverted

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


def _flip(channel: str, source: str, message: str, other: str | None = None) -> Finding:
    return Finding("polarity", source, channel, 0.0, 0.0, message, severity="error", other=other)


def step_amplitudes(block: np.ndarray, fs: float, f: float) -> tuple[np.ndarray, np.ndarray]:
    """Complex amplitudes X (x ≈ Re[X e^{jωt}]) of the columns of one step, and their noise σ_X."""
    t = np.arange(len(block)) / fs
    w = 2 * np.pi * f
    A = np.column_stack([np.ones_like(t), np.cos(w * t), np.sin(w * t)])
    c, *_ = np.linalg.lstsq(A, block, rcond=None)
    res = block - A @ c
    sig = np.sqrt((res**2).sum(axis=0) / max(1, len(t) - 3)) * np.sqrt(2.0 / max(1, len(t)))
    return c[1] - 1j * c[2], sig


def polarity_stepped(X: dict[str, np.ndarray], sig: dict[str, np.ndarray], freqs: np.ndarray,
                     source: str) -> list[Finding]:
    """Polarity from physics, per step k the complex amplitudes X[channel][k] (noise sig):
    1. wheel_left is the acceleration of the drive displacement: ÿ = −ω² y, in opposite phase;
    2. below the first resonance (`_quasi_static`) the body corner above the driven wheel follows it:
       statically the body turns about the other wheel, sprung_left / wheel_left → +1;
    3. below the wheel hop a wheel moves with the body corner above it (the suspension pushes it the
       same way; the tyre is stiffer): wheel_right / sprung_right in phase on the steps up to
       POLARITY_LOW × the lowest frequency, once those are known to lie below the first resonance.
    Only amplitudes above 5 σ count; without two quasi-static steps 2 and 3 are not made."""
    out, sign = [], 1.0
    if "drive" in X:
        c = np.cos(np.angle(X["wheel_left"] / X["drive"]))
        if (c > 0).sum() > len(c) / 2:
            out.append(_flip("wheel_left", source, f"polarity disagrees with drive: in phase with the drive "
                             f"displacement in {int((c > 0).sum())} of {len(c)} steps (an acceleration is in "
                             "opposite phase, ÿ = −ω² y)"))
            sign = -1.0
    k = _quasi_static(X, sig, freqs, sign)
    if not len(k):
        return out
    r = X["sprung_left"][k] / (sign * X["wheel_left"][k])
    if (np.cos(np.angle(r)) < 0).all():
        out.append(_flip("sprung_left", source, f"polarity disagrees with wheel_left: in opposite phase at "
                         f"{', '.join(f'{f:.3g}' for f in freqs[k])} Hz, quasi-static steps where the body "
                         "corner follows the driven wheel" + ("" if "drive" in X else " (without a drive "
                                                            "channel, wheel_left may be the one inverted)"),
                         None if "drive" in X else "wheel_left"))
    low = (freqs <= POLARITY_LOW * freqs.min()) & (np.abs(X["wheel_right"]) > 5 * sig["wheel_right"]) & (
        np.abs(X["sprung_right"]) > 5 * sig["sprung_right"])  # below the first resonance, so the wheel hop
    r = X["wheel_right"][low] / X["sprung_right"][low]
    if low.any() and (np.cos(np.angle(r)) < 0).sum() > low.sum() / 2:
        out.append(_flip("wheel_right", source, f"polarity disagrees with sprung_right: in opposite phase at "
                         f"{', '.join(f'{f:.3g}' for f in freqs[low])} Hz, where a wheel moves with the "
                         "body corner above it (or sprung_right is the one inverted)", "sprung_right"))
    return out


def _quasi_static(X: dict, sig: dict, freqs: np.ndarray, sign: float) -> np.ndarray:
    """The two lowest steps (within POLARITY_LOW × the lowest frequency, amplitudes above 5 σ) if they are
    quasi-static: T = sprung_left / wheel_left nearly real (|sin arg T| < 0.5) and flat (|T| within 15 %
    from one to the other; above a resonance |T| falls as f⁻²); else none."""
    good = (np.abs(X["sprung_left"]) > 5 * sig["sprung_left"]) & (
        np.abs(X["wheel_left"]) > 5 * sig["wheel_left"])
    k = np.array([i for i in np.argsort(freqs) if good[i] and freqs[i] <= POLARITY_LOW * freqs.min()][:2],
                 int)
    if len(k) < 2:
        return k[:0]
    T = X["sprung_left"][k] / (sign * X["wheel_left"][k])
    if np.all(np.abs(np.sin(np.angle(T))) < 0.5) and abs(abs(T[1]) / abs(T[0]) - 1) < 0.15:
        return k
    return k[:0]


def wheel_sprung_correlation(cols: dict[str, np.ndarray], fs: float) -> dict[str, float]:
    """Per side, the correlation coefficient of the wheel with the sprung channel above it in one free
    decay, both low-passed (order 4, zero phase) at 2.5 × the sprung pair's spectral peak: the body modes,
    below the wheel hop, where a wheel moves with the body corner above it."""
    from scipy.signal import butter, sosfiltfilt

    s = cols["sprung_left"] + 0j
    spec = np.abs(np.fft.rfft(cols["sprung_left"])) + np.abs(np.fft.rfft(cols["sprung_right"]))
    f = np.fft.rfftfreq(len(s), 1.0 / fs)
    fp = float(f[1 + np.argmax(spec[1:])]) if len(f) > 1 else fs / 4
    sos = butter(4, min(2.5 * fp, 0.45 * fs), fs=fs, output="sos")
    out = {}
    for side in ("left", "right"):
        w, b = (f"wheel_{side}", f"sprung_{side}")
        if w in cols and len(cols[w]) > 30:
            x, y = sosfiltfilt(sos, cols[w]), sosfiltfilt(sos, cols[b])
            out[side] = float(np.dot(x, y) / max(np.sqrt(np.dot(x, x) * np.dot(y, y)), 1e-300))
    return out


def polarity_free(events: list[dict], source: str) -> list[Finding]:
    """Polarity from physics in free decays, each event {"side", "first_peak", "corr": {side: r}}:
    1. pushes go down: the pushed corner's sprung sensor goes down first (a_corner = −F (1/m + s d/I));
    2. at the body modes a wheel moves with the body corner above it (`wheel_sprung_correlation` > 0).
    A majority of the events decides."""
    out, flipped = [], set()
    for side in ("left", "right"):
        peaks = [e["first_peak"] for e in events if e["side"] == side]
        up = sum(p > 0 for p in peaks)
        if peaks and up > len(peaks) / 2:
            flipped.add(side)
            out.append(_flip(f"sprung_{side}", source, f"polarity disagrees with the other channels: the "
                             f"first peak is up in {up} of {len(peaks)} pushes on its side (pushes go down)"))
    for side in ("left", "right"):
        rs = [e["corr"][side] for e in events if side in e.get("corr", {})]
        if not rs:
            continue
        sgn = -1.0 if side in flipped else 1.0
        neg = sum(sgn * r < 0 for r in rs)
        if neg > len(rs) / 2:
            out.append(_flip(f"wheel_{side}", source, f"polarity disagrees with sprung_{side}: they move in "
                             f"opposite directions at the body modes in {neg} of {len(rs)} pushes (a wheel "
                             "moves with the body corner above it)"))
    return out
