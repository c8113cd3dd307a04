"""Finding the event in a free-decay record: its channels checked (finite, not clipped), the impulse
(onset and a conservative end of the push) and the pre-trigger noise (module docstring, steps 1–3)."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import uniform_filter1d

from hiscli.analysis.decay.params import MAX_FORCE_S, MIN_FORCE_S
from hiscli.errors import InputError
from hiscli.io.types import SPRUNG, WHEELS


def _longest_run(mask: np.ndarray) -> int:
    if not mask.any():
        return 0
    d = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return int((np.nonzero(d == -1)[0] - np.nonzero(d == 1)[0]).max())


def clipping_problem(x: np.ndarray) -> str | None:
    """Why channel `x` looks clipped or flat, or None.

    Clipped: ≥ 5 consecutive samples, or ≥ max(3, 0.5 % of the samples), sitting exactly at the channel's
    maximum or minimum (a saturated sensor flat-tops; real noisy data never repeats its extreme exactly).
    A run of 3 at the extreme suffices when the channel is not coarsely quantised (fewer than 1 % of
    consecutive samples equal): a sensor saturated for 15 ms at 200 Hz.  Clipping under noise added after
    the saturation (no exact repeats) is not seen here; the residual gates of the fit refuse it where it
    distorts the free decay.
    """
    hi, lo = float(np.max(x)), float(np.min(x))
    if hi == lo:
        return f"is flat (constant {hi:.6g})"
    repeats = float(np.mean(x[1:] == x[:-1])) if len(x) > 1 else 0.0
    for val in (hi, lo):
        at = x == val
        count = int(at.sum())
        run = _longest_run(at)
        if run >= 5 or count >= max(3, 0.005 * len(x)) or (run >= 3 and repeats < 0.01):
            return f"is clipped: {count} samples sit at {val:+.6g} (longest run {run})"
    return None


def _envelope(x: np.ndarray, w: int) -> np.ndarray:
    """Centred moving RMS over w samples of the rows of x (summed over columns)."""
    return np.sqrt(np.maximum(uniform_filter1d((x * x).sum(axis=1), size=w, mode="nearest"), 0.0))


def find_impulse(accel_sprung: np.ndarray, fs: float, hint_s: float | None = None, *,
                 where: str = "") -> tuple[int, int]:
    """Locate the impulse in the sprung-mass accelerations (n, 2) (or (n,)): (start_idx, end_idx).

    e(t) = moving RMS (10 ms, centred) of the bias-free channels, summed over channels.  The peak e_pk
    is searched in the whole record, or in [hint − 0.25 s, hint + 0.5 s] with a hint.  The noise floor N
    is the median of e over the record up to 0.3 s before the peak (the pre-trigger), or its 10th
    percentile if that is lower or there is no pre-trigger.  The impulse is detectable if e_pk > 10 N.
    start = the last sample before the peak where e < max(4 N, 0.05 e_pk), less half the smoothing window.

    end is a conservative (late) end of the forced part: start + clip(3 (t_pk − t_start), 0.35 s, 0.6 s)
    (pushes last 0.05–0.3 s; the acceleration peaks during the push or in the first half cycle after it).
    The decay fit moves it back to where the force really ends (see the module docstring, step 6).

    Raises InputError(where, "no detectable impulse ...") when the signal never rises clearly above noise.
    """
    x = np.asarray(accel_sprung, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    n = len(x)
    w = max(3, int(round(0.01 * fs)))
    if n < 4 * w:
        raise InputError(where, f"no detectable impulse (record of {n} samples is too short)")
    x = x - np.median(x, axis=0)
    e = _envelope(x, w)
    lo, hi = 0, n
    if hint_s is not None:
        ih = int(round(float(hint_s) * fs))
        lo, hi = max(0, ih - int(0.25 * fs)), min(n, ih + int(0.5 * fs))
        if hi - lo < w:
            raise InputError(where, f"no detectable impulse: impulse_time_s = {hint_s} s is outside the "
                                    "record")
    i_pk = lo + int(np.argmax(e[lo:hi]))
    e_pk = float(e[i_pk])
    floor = float(np.percentile(e, 10))
    pre = e[: max(0, i_pk - int(0.3 * fs))]
    if len(pre) >= 5 * w:
        floor = min(floor, float(np.median(pre)))
    if not e_pk > 10.0 * floor:
        ratio = e_pk / max(floor, 1e-300)
        raise InputError(where, f"no detectable impulse (peak of the smoothed |a| is {ratio:.3g} times the "
                                "noise level, need > 10)")
    thr = max(4.0 * floor, 0.05 * e_pk)
    below = np.nonzero(e[:i_pk] < thr)[0]
    start = int(below[-1]) + 1 if len(below) else 0
    start = max(0, start - w // 2)
    dur = min(max(MIN_FORCE_S, 3.0 * (i_pk - start) / fs), MAX_FORCE_S)
    end = min(n - 1, start + int(round(dur * fs)))
    return start, end


def _noise_std(y: np.ndarray, onset: int, fs: float) -> np.ndarray:
    """Per-channel noise std: pre-trigger std if ≥ 0.1 s of it, else from the 2nd difference (MAD)."""
    pre = y[: max(0, onset - int(0.02 * fs))]
    if len(pre) >= max(20, int(0.1 * fs)):
        sig = np.std(pre, axis=0)
    else:
        d2 = np.diff(y[onset:], n=2, axis=0)
        sig = np.median(np.abs(d2 - np.median(d2, axis=0)), axis=0) / 0.6745 / np.sqrt(6.0)
    peak = np.max(np.abs(y - np.median(y, axis=0)), axis=0)
    return np.maximum(sig, 1e-6 * peak)  # noise-free (synthetic) data: as if 1e-6 of the peak


def _event_channels(data: np.ndarray, channels: list[str], use_wheels: bool,
                    where: str) -> tuple[list[str], np.ndarray]:
    """The fitted channels (sprung_left, sprung_right, and the wheels with `use_wheels`) and their data,
    checked: the right shape, finite, not clipped."""
    if data.ndim != 2 or data.shape[1] != len(channels):
        raise InputError(where, f"acceleration has shape {data.shape}, expected (n, {len(channels)})")
    for ch in SPRUNG:
        if ch not in channels:
            raise InputError(where, f"missing channel {ch} (a free-decay recording needs sprung_left and "
                                    "sprung_right)")
    used = list(SPRUNG)
    if use_wheels:
        used += [c for c in WHEELS if c in channels]
    return used, checked_columns(data, channels, used, where)


def checked_columns(data: np.ndarray, channels: list[str], used: list[str], where: str) -> np.ndarray:
    """The columns `used` of an event's data (n, len(channels)), each finite and not clipped."""
    y = np.column_stack([data[:, channels.index(c)] for c in used])
    for c, x in zip(used, y.T, strict=True):
        bad = ~np.isfinite(x)
        if bad.any():
            raise InputError(where, f"channel {c} has {int(bad.sum())} NaN/inf samples "
                                    f"(first at sample {int(np.argmax(bad))})")
        why = clipping_problem(x)
        if why:
            raise InputError(where, f"channel {c} {why}")
    return y
