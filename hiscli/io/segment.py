r"""Finding free-decay events and stepped-sine steps in a continuous record (specs/daq-import.md).

Free decay (`find_events`), on the sprung channels (m/s², offsets not yet removed):
  1. bursts: the RMS envelope over 1 s (longer than a body period, so a decay does not dip at its zero
     crossings) of the channels less their 4 s moving mean (of the idle samples only, 1 s away from a
     burst, and of those there are at the record's ends: `_slow_mean`), above `threshold` × the idle
     noise (the 20th percentile of that envelope);
  2. onset: the last sample before the burst's peak where a 10 ms envelope is below
     max(4 N₁₀, 0.05 peak) (N₁₀ its idle level), as `hiscli.analysis.decay.find_impulse` does; a burst
     holds further pushes where the bounce or roll signal jumps above 3 × its last half-cycle (`_jumps`:
     a push given while another decays);
  3. an event runs from `pre_trigger` before the onset (not before the previous event's end) to the
     next push's pre-trigger, or to the time the decay is back at the noise plus twice as long again
     (at least 3 s), whichever comes first;
  4. impulse_side: the sprung channel with the larger first peak (the 0.3 s after onset);
     impulse_time_s: the time of that peak.

Stepped sine (`find_steps`), on the drive displacement, or on the left wheel's acceleration in three
bands (`_reference_bands`: never integrated over the record, whose back-to-back jumps would swamp it):
  1. analytic signal z = y + j·H[y] (Hilbert); envelope |z|, phase φ = unwrap(arg z);
  2. local frequency f_h(t) = [φ(t + h) − φ(t − h)] / (2π·2h); a sample is steady where the drive is on
     and f_h(t − h), f_h(t), f_h(t + h) agree within max(0.8 % f, 0.05 Hz), on any scale h of 1, 0.5,
     0.25, 0.125 s whose 2h holds 2 cycles (so short dwells at high frequency are seen);
  3. steps: runs of steady samples (a cycle at least); the drive's plateau is the part of a run whose
     lock-in envelope (|mean over 2 cycles of y e^{−jωt}|, ω from the run's median f) is within 0.3 %
     (or 4 median absolute deviations, if larger) of its median (the ramps are dropped), grown
     (`_extend`) to the dwell's own ends when the run's ±h cut it (dwells back to back); a plateau
     shorter than `min_step`, or none, is dropped with its reason (too short, transient);
  4. frequency: least-squares phase slope — the complex amplitude at the coarse f of whole-cycle blocks,
     then f ← f + (d arg X / dt)/2π, three times (`refine_frequency`); on a clean drive the error is far below
     0.1 %;
  5. settling: per block of whole cycles (≥ 0.5 s) the complex amplitude X_k of every response channel at
     f; the steady value X_ss from the plateau's second half; the response has settled at the first block
     after which every |X_k − X_ss| < 4 σ_k + 0.2 % |X_ss| (σ_k the block's noise, from the fit residual).
     The step starts at twice that settling time after the plateau start (a margin for a transient
     below the block noise), or at `settle` after it when the map gives one, and keeps whole cycles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import maximum_filter1d, uniform_filter1d
from scipy.signal import hilbert

F_LO = 0.2  # Hz: below this a wheel acceleration is not turned into displacement
PLATEAU_TOL = 0.003  # relative envelope spread of a drive plateau (at least; 4 MADs of a noisy one)
RAMP_TOL = 0.006  # a plateau grows into a ramp while the drive is within this of its amplitude
STEADY_SCALES_S = (1.0, 0.5, 0.25, 0.125)  # half-windows of the local frequency (longest first)
ACC_BANDS = ((None, 6.4, None), (10.0, 1.6, 6.4), (2.5, 0.0, 1.6))  # (low-pass Hz, f from, f to)
MIN_SEEN_S = 0.2  # steady runs shorter than this (or a cycle) are blips, not plateaus
UNSEEN_S = 0.5  # a flat stretch of running drive in no step is reported as dropped from this long


@dataclass
class Span:
    """One event or step found in a source: sample indices [start, end) of that source's record."""

    start: int
    end: int
    impulse_side: str | None = None
    impulse_index: int | None = None  # sample of the impulse peak (free decay)
    frequency_hz: float | None = None  # stepped sine
    info: dict = field(default_factory=dict)


# ----------------------------------------------------------------------------------------- free decay
def _rms(x: np.ndarray, w: int) -> np.ndarray:
    return np.sqrt(np.maximum(uniform_filter1d((x * x).sum(axis=1), size=max(1, w), mode="nearest"), 0.0))


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) of the runs of True in `mask`."""
    d = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return list(zip(np.nonzero(d == 1)[0].tolist(), np.nonzero(d == -1)[0].tolist(), strict=True))


def _slow_mean(x: np.ndarray, w: int, quiet: np.ndarray | None = None) -> np.ndarray:
    """The running mean of x (n, k) over w samples, of the samples there are (at the ends the window is cut,
    not padded) and, given `quiet` (n,) bool, of the quiet ones only (interpolated across the rest): a
    push does not pull the offset and drift estimated around it, nor does a record that ends in one."""
    wt = np.ones(len(x)) if quiet is None else quiet.astype(float)
    num = uniform_filter1d(x * wt[:, None], size=w, axis=0, mode="constant")
    den = uniform_filter1d(wt, size=w, mode="constant")
    ok = den > 1e-3
    if not ok.any():
        return np.broadcast_to(np.median(x, axis=0), x.shape)
    mean = num[ok] / den[ok, None]
    i = np.arange(len(x))
    return np.column_stack([np.interp(i, i[ok], mean[:, j]) for j in range(x.shape[1])])


def find_events(sprung: np.ndarray, fs: float, *, pre_trigger_s: float = 0.5,
                threshold: float = 8.0) -> list[Span]:
    """Pushes in the sprung accelerations (n, 2) [sprung_left, sprung_right]; see the module docstring."""
    x = np.nan_to_num(np.asarray(sprung, dtype=float))
    n = len(x)
    w = max(1, int(4 * fs))
    x0 = x
    x = x0 - _slow_mean(x0, w)
    env = _rms(x, int(fs))
    noise = max(float(np.percentile(env, 20)), 1e-12)
    loud = uniform_filter1d((env > threshold * noise).astype(float), size=int(2 * fs) + 1) > 0
    x = x0 - _slow_mean(x0, w, ~loud)  # the offset and drift from the idle time around the bursts
    env = _rms(x, int(fs))
    bursts = [(a, b) for a, b in _runs(env > threshold * noise) if b - a > 0.05 * fs]
    short = _rms(x, int(round(0.01 * fs)))
    n10 = max(float(np.percentile(short, 20)), 1e-12)
    quiet = env < 2.0 * noise
    onsets, quiet_at = [], []
    jump = _jumps(x, fs, 8.0 * n10)
    for a, b in bursts:
        pk = a + int(np.argmax(short[a:b]))
        thr = max(4.0 * n10, 0.05 * short[pk])
        lo = max(0, a - int(fs))
        below = np.nonzero(short[lo:pk] < thr)[0]
        q = np.nonzero(quiet[b:])[0]
        first = lo + int(below[-1]) + 1 if len(below) else lo
        for on in sorted([first, *_other_pushes(jump, fs, lo, b, first)]):
            onsets.append(on)
            quiet_at.append(b + int(q[0]) if len(q) else n)
    spans: list[Span] = []
    pre = int(round(pre_trigger_s * fs))
    for i, on in enumerate(onsets):
        start = max(0, on - pre, spans[-1].end if spans else 0)
        tail = max(int(3 * fs), 2 * (quiet_at[i] - on))
        end = min(n, quiet_at[i] + tail)
        if i + 1 < len(onsets):
            end = min(end, max(onsets[i + 1] - pre, (on + onsets[i + 1]) // 2))
        seg = x[on:min(end, on + int(0.3 * fs))]
        peaks = np.abs(seg).max(axis=0)
        side = "left" if peaks[0] >= peaks[1] else "right"
        col = 0 if side == "left" else 1
        ipk = on + int(np.argmax(np.abs(seg[:, col])))
        first = int(np.argmax(np.abs(seg[:, col]) >= 0.5 * peaks[col]))  # the first large excursion
        spans.append(Span(start, end, side, ipk, info={"onset": on, "first_peak": float(seg[first, col]),
                                                       "noise_rms": noise}))
    return spans


def _other_pushes(jump: np.ndarray, fs: float, lo: int, b: int, first: int) -> list[int]:
    """Onsets of the pushes in one burst [lo, b) besides the one at `first` (a push given while another's
    decay still runs, before or after the burst's peak): where `jump` (`_jumps`) holds, at least 0.5 s from
    `first` and a second from each other."""
    out: list[int] = []
    for j in np.nonzero(jump[lo:b])[0] + lo:
        if abs(j - first) >= 0.5 * fs and (not out or j >= out[-1] + fs):
            out.append(int(j))
    return out


def _jumps(x: np.ndarray, fs: float, floor: float) -> np.ndarray:
    """(n,) bool: the bounce or the roll signal (|sum|, |difference| of the sprung channels x (n, 2): each
    one mode's decay, whose envelope only falls) exceeds 3 × its own maximum over 0.75 s (half a period
    of 0.67 Hz: the last half-cycle's peak, larger than the next in a decay) ending 0.15 s before (a push's
    response rises within that), and `floor`: a new push."""
    modes = np.abs(np.column_stack([x[:, 0] + x[:, 1], x[:, 0] - x[:, 1]]))
    w = int(0.75 * fs)
    k = w // 2 + 1 + int(0.15 * fs)  # the centred running maximum, shifted
    c = maximum_filter1d(modes, size=w, axis=0, mode="nearest")
    back = np.vstack([np.full((k, 2), np.inf), c[:-k]])
    return np.any((modes > 3.0 * back) & (modes > floor), axis=1)


# --------------------------------------------------------------------------------------- stepped sine
def as_displacement(acc: np.ndarray, fs: float, f_lo: float = F_LO) -> np.ndarray:
    """A displacement-like signal from an acceleration: spectrum / (−ω²), zero below f_lo (linear trend
    removed first)."""
    a = np.nan_to_num(np.asarray(acc, dtype=float))
    t = np.arange(len(a))
    a = a - np.polyval(np.polyfit(t, a, 1), t)
    spec = np.fft.rfft(a)
    f = np.fft.rfftfreq(len(a), 1.0 / fs)
    w2 = (2 * np.pi * f) ** 2
    out = np.zeros_like(spec)
    keep = f >= f_lo
    out[keep] = -spec[keep] / w2[keep]
    return np.fft.irfft(out, len(a))


def _highpass(y: np.ndarray, fs: float, f_lo: float) -> np.ndarray:
    y = np.nan_to_num(np.asarray(y, dtype=float))
    t = np.arange(len(y))
    y = y - np.polyval(np.polyfit(t, y, 1), t)
    spec = np.fft.rfft(y)
    spec[np.fft.rfftfreq(len(y), 1.0 / fs) < f_lo] = 0.0
    return np.fft.irfft(spec, len(y))


def block_amplitudes(x: np.ndarray, fs: float, f: float, start: int, end: int,
                     block_s: float = 0.5) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Complex amplitudes X_k (x ≈ c + Re[X_k e^{jωt}], t from `start`) of x (n,) or (n, c) on blocks of
    whole cycles in [start, end): (block starts, X (k, c), noise σ of each X (k, c), block length)."""
    x = np.asarray(x, dtype=float)
    x2 = x[:, None] if x.ndim == 1 else x
    cyc = max(1, math.ceil(block_s * f))
    nb = max(2, int(round(cyc * fs / f)))
    k = max(1, (end - start) // nb)
    idx = start + np.arange(k * nb).reshape(k, nb)
    t = (idx - start) / fs
    w = 2 * np.pi * f
    c, s = np.cos(w * t), np.sin(w * t)
    out = np.empty((k, x2.shape[1]), complex)
    sig = np.empty((k, x2.shape[1]))
    for j in range(x2.shape[1]):
        y = x2[idx, j]
        y = y - y.mean(axis=1, keepdims=True)
        a = 2 * (y * c).mean(axis=1)
        b = 2 * (y * s).mean(axis=1)
        out[:, j] = a - 1j * b
        res = y - a[:, None] * c - b[:, None] * s
        sig[:, j] = np.sqrt((res**2).sum(axis=1) / max(1, nb - 3)) * math.sqrt(2.0 / nb)
    return idx[:, 0], out, sig, nb


def refine_frequency(y: np.ndarray, fs: float, f0: float, start: int, end: int, iters: int = 3) -> float:
    """Frequency of the sinusoid in y[start:end] near f0 by the least-squares slope of the block phases:
    arg X_k = φ₀ + 2π (f − f0) t_k, so f = f0 + slope/2π (repeated: the blocks are re-cut at each f)."""
    f = float(f0)
    for _ in range(iters):
        starts, X, _, nb = block_amplitudes(y, fs, f, start, end)
        if len(starts) < 2:
            return f
        ph = np.unwrap(np.angle(X[:, 0]))
        tc = (starts - start + nb / 2) / fs
        wgt = np.abs(X[:, 0])
        slope = np.polyfit(tc, ph, 1, w=wgt)[0]
        # the block phases are taken with t restarted at `start`, so a frequency error shows as the slope
        f = f + slope / (2 * np.pi)
    return f


def _settle_index(resp: np.ndarray, fs: float, f: float, a: int, b: int) -> int:
    """First sample (≥ a) from which the responses (n, c) hold their steady amplitude (docstring, 5)."""
    starts, X, sig, nb = block_amplitudes(resp, fs, f, a, b)
    k = len(starts)
    if k < 4:
        return a
    ss = X[k // 2:].mean(axis=0)
    dev = np.abs(X - ss) / (4 * sig + 0.002 * np.abs(ss) + 1e-300)
    bad = np.nonzero((dev >= 1).any(axis=1))[0]
    if not len(bad):
        return a
    k0 = int(bad[-1]) + 1
    return int(starts[k0]) if k0 < k else b


def _local_frequency(phi: np.ndarray, fs: float, h: int) -> np.ndarray:
    """f(t) = [φ(t + h) − φ(t − h)] / (2π · 2h/fs); NaN within h of the ends."""
    f = np.full(len(phi), np.nan)
    if len(phi) > 2 * h:
        f[h:-h] = (phi[2 * h:] - phi[:-2 * h]) / (2 * np.pi * (2 * h / fs))
    return f


def _steady(phi: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """(steady mask, local frequency): f(t − h), f(t) and f(t + h) agree within max(0.8 % f, 0.05 Hz), on the
    longest scale h ∈ {1, 0.5, 0.25, 0.125} s whose window 2h holds ≥ 2 cycles (1 s: any frequency)."""
    steady = np.zeros(len(phi), bool)
    floc = np.full(len(phi), np.nan)
    for hs in STEADY_SCALES_S:
        h = max(1, int(round(hs * fs)))
        f = _local_frequency(phi, fs, h)
        fa, fb = np.roll(f, h), np.roll(f, -h)
        tol = np.maximum(0.008 * np.abs(f), 0.05)
        ok = (np.abs(fa - fb) < tol) & (np.abs(fa - f) < tol) & (np.abs(fb - f) < tol) & (f > 0)
        if hs != STEADY_SCALES_S[0]:
            ok &= f * 2 * hs >= 2.0
        ok = _closing(ok, max(1, h // 2))  # bridge noisy instants (a junction: a 4h gap)
        ok[:2 * h] = ok[-2 * h:] = False
        new = ok & ~steady
        floc[new] = f[new]
        steady |= ok
    return steady, floc


def _closing(mask: np.ndarray, k: int) -> np.ndarray:
    """`scipy.ndimage.binary_closing(mask, np.ones(k, bool))` of a 1-D mask (outside it False) by window
    counts, O(n) for any k (scipy's is O(n k): 0.07 s a call at k = 500 on a 79-step record): dilated where
    [i − ⌊(k−1)/2⌋, +k) holds a True, then eroded where [i − ⌊k/2⌋, +k) lies inside and holds k."""
    n = len(mask)
    i = np.arange(n)

    def count(y: np.ndarray, start: np.ndarray) -> np.ndarray:
        c = np.concatenate([[0], np.cumsum(y, dtype=np.int64)])
        return c[np.clip(start + k, 0, n)] - c[np.clip(start, 0, n)]

    return count(count(np.asarray(mask, bool), i - (k - 1) // 2) > 0, i - k // 2) == k


def _lockin(y: np.ndarray, fs: float, f: float, a: int, b: int, cycles: float,
            passes: int = 2) -> np.ndarray:
    """y e^{−jωt} on [a, b) averaged by a box of `cycles` whole cycles, `passes` times (twice: a triangle of
    twice that): the box nulls y's DC and 2ω terms, and a second pass squares away the residue that a
    non-integer number of samples per box leaves."""
    ph = np.exp(-2j * np.pi * f * np.arange(a, b) / fs)
    w = max(1, int(round(cycles * fs / f)))
    z = y[a:b] * ph
    for _ in range(passes):
        z = uniform_filter1d(z.real, w, mode="nearest") + 1j * uniform_filter1d(z.imag, w, mode="nearest")
    return z


def _extend(y: np.ndarray, fs: float, f: float, pa: int, pb: int, lo: int, hi: int, tol: float):
    """The plateau [pa, pb) grown within [lo, hi) while the lock-in value q of y at f (y e^{−jωt} over
    two cycles, `_lockin`) stays near its course on the plateau (| |q|/mean |q| − 1 | ≤ min(tol, 0.6 %), arg q
    within 1.5 tol of the line fitted to it there, whose slope is the error of f):
    out to a neighbouring dwell at another frequency or phase (back to back, no transient), or into a
    ramp while it is within 0.6 % of the plateau (noise only stops it sooner).  q is taken on a window
    around the plateau, doubled while the growth ends within 2 boxes of a window edge inside [lo, hi):
    q's two one-cycle boxes reach w = fs/f samples, so beyond that q is the run's own (a back-to-back
    file is one run: q over all of it per step made the import quadratic in the number of steps)."""
    w = max(1, int(round(fs / f)))
    m = max(pb - pa, 8 * w)
    while True:
        wa, wb = max(lo, pa - m), min(hi, pb + m)
        a, b = _grow(y, fs, f, pa, pb, wa, wb, lo, tol)
        if (wa == lo or a > wa + 2 * w) and (wb == hi or b < wb - 2 * w):
            return a, b
        m *= 2


def _grow(y, fs, f, pa, pb, wa, wb, lo, tol):
    """`_extend` with q taken on [wa, wb) alone (the phase line in samples from lo, as over the run)."""
    q = _lockin(y, fs, f, wa, wb, 1.0)
    i = np.arange(wa - lo, wb - lo)
    k = slice(pa - wa, pb - wa)
    line = np.polyfit(i[k], np.unwrap(np.angle(q[k])), 1)  # the phase's slope: what f misses (noise)
    r = q * np.exp(-1j * np.polyval(line, i))
    r = r / np.abs(q[k]).mean()
    ok = (np.abs(np.abs(r) - 1.0) <= min(tol, RAMP_TOL)) & (np.abs(np.angle(r)) <= 1.5 * tol)
    a, b = pa - wa, pb - wa
    while a > 0 and ok[a - 1]:
        a -= 1
    while b < len(ok) and ok[b]:
        b += 1
    return wa + a, wa + b


def _candidates(y: np.ndarray, fs: float, on: np.ndarray | None = None):
    """(runs of steady reference, local frequency, reference on): see the module docstring (1–3).  `on`:
    given, or the Hilbert envelope above the idle level."""
    z = hilbert(y)
    if on is None:
        env = uniform_filter1d(np.abs(z), size=max(1, int(0.2 * fs)), mode="nearest")
        p5, p99 = np.percentile(env, [5, 99])
        on = env > (5 * p5 if 5 * p5 < 0.5 * p99 else 0.5 * p5)
    steady, floc = _steady(np.unwrap(np.angle(z)), fs)
    return _runs(on & steady), floc, on


def _reference_bands(ref: np.ndarray, fs: float, ref_is_acceleration: bool):
    """[(y, y for the phase, on, f_lo, f_hi)]: where steps of local frequency in [f_lo, f_hi) are sought.

    A drive displacement: itself (on: its Hilbert envelope above the idle level).  A wheel acceleration
    a (never integrated over the whole record: a back-to-back file's jumps between dwells, ∝ ω², would
    swamp the low frequencies): a high-passed gently (order 2 at 0.1 Hz, no brick wall, no ringing); above
    6.4 Hz a itself, below it zero-phase low-passed (order 4 at 10 and 2.5 Hz) for the noise.  Each band y
    is on where its 2 s RMS r exceeds 5 × its white noise (σ_w, from the quietest second's first
    differences: σ_w = min std(Δa)/√2); its phase is taken of y / r (unit amplitude everywhere, so the
    Hilbert transform's 1/t tails of large dwells do not reach small ones)."""
    if not ref_is_acceleration:
        y = _highpass(ref, fs, 0.05)
        return [(y, y, None, 0.0, math.inf)]
    from scipy.signal import butter, sosfiltfilt

    i = np.arange(len(ref))
    a = np.nan_to_num(ref - np.polyval(np.polyfit(i, ref, 1), i))
    pad = min(len(a) - 1, int(10 * fs))  # even (mirrored) ends: no step for the high-pass to settle from
    a = sosfiltfilt(butter(2, F_LO / 2, "highpass", fs=fs, output="sos"), a, padtype="even", padlen=pad)
    nb = max(3, int(fs))
    blocks = np.diff(a[: len(a) // nb * nb].reshape(-1, nb), axis=1)
    sig_w = float(blocks.std(axis=1).min()) / math.sqrt(2.0) if len(blocks) else float(np.std(np.diff(a)))
    out = []
    for cut, lo, hi in ACC_BANDS:
        y, sig = a, sig_w
        if cut is not None:
            y = sosfiltfilt(butter(4, min(cut, 0.45 * fs), fs=fs, output="sos"), a)
            sig = sig_w * math.sqrt(2.0 * min(cut, 0.45 * fs) / fs)
        r = np.sqrt(np.maximum(uniform_filter1d(y * y, max(1, int(2 * fs)), mode="nearest"), 0.0))
        on = r > 5.0 * sig
        out.append((y, y / np.maximum(r, 1e-300), on, lo, math.inf if hi is None else hi))
    return out


def find_steps(ref: np.ndarray, fs: float, responses: np.ndarray, *, ref_is_acceleration: bool,
               min_step_s: float = 1.0, settle_s: float | None = None,
               dropped: list | None = None) -> list[Span]:
    """Steps in a stepped-sine record: `ref` the drive displacement or the left wheel acceleration,
    `responses` (n, c) the channels whose transients must have died out.  See the module docstring.
    Plateaus seen but not kept are appended to `dropped` as Spans with info["why"]."""
    ref = np.asarray(ref, dtype=float)
    kept, lost = [], []
    covered = np.zeros(len(ref), bool)
    seen_on = y_seen = None
    for y, yp, on, f_lo, f_hi in _reference_bands(ref, fs, ref_is_acceleration):
        runs, floc, on = _candidates(yp, fs, on)
        if seen_on is None:
            seen_on, y_seen = on, y  # the broadest band: where the drive is on at all
        on_runs = _runs(on)
        prev = 0
        for a0, b0 in runs:
            fc = float(np.nanmedian(floc[a0:b0])) if np.isfinite(floc[a0:b0]).any() else 0.0
            if not (f_lo <= fc < f_hi and fc > 0 and b0 - a0 >= max(MIN_SEEN_S, 1.0 / fc) * fs):
                continue  # a blip (under a cycle), not a plateau; or another band's
            h = max(1, int(round(min(STEADY_SCALES_S[0], max(0.5 / fc, STEADY_SCALES_S[-1])) * fs)))
            lo, hi = next(((c, d) for c, d in on_runs if c <= a0 < d), (0, len(y)))
            lo = max(lo, prev)
            a, b = max(lo, a0 - h), min(hi, b0 + h)  # the test looked ±h around each sample
            span = _step(y, ref, fs, responses, fc, a, b, lo, hi, min_step_s, settle_s)
            (lost if span.info.get("why") else kept).append(span)
            covered[a:b] = True
            covered[slice(*span.info.get("plateau", (a, a)))] = True
            prev = span.info.get("plateau", (0, prev))[1]
    spans = sorted(kept, key=lambda s: s.start)
    if dropped is not None:
        dropped += sorted(lost + _unseen(seen_on & ~covered, y_seen, fs), key=lambda s: s.start)
    return spans


def _unseen(mask: np.ndarray, y: np.ndarray, fs: float) -> list[Span]:
    """Plateaus in no step and no candidate: stretches of running drive (0.5 s at least) whose lock-in
    envelope at their frequency (the peak of the Hann-windowed spectrum of y there) holds within 10 % for
    3 cycles (ramps and junctions do not); dropped as dwells too short to measure a frequency in."""
    out = []
    for a, b in _runs(mask):
        if b - a < UNSEEN_S * fs:
            continue
        n = 8 * (b - a)
        spec = np.abs(np.fft.rfft((y[a:b] - y[a:b].mean()) * np.hanning(b - a), n))
        fm = float(np.fft.rfftfreq(n, 1 / fs)[np.argmax(spec[1:]) + 1])
        e = np.abs(_lockin(y, fs, fm, a, b, 1.0))
        flat = [r for r in _runs(np.abs(e / np.median(e) - 1.0) <= 0.1) if r[1] - r[0] >= 3.0 * fs / fm]
        if not flat:
            continue  # a ramp or a junction, not a plateau
        out.append(Span(a, b, frequency_hz=fm, info={"plateau": (a, b), "why": (
            f"too short ({(b - a) / fs:.3g} s, too little to measure a steady frequency in)")}))
    return out


def _step(y, ref, fs, responses, fc, a, b, lo, hi, min_step_s, settle_s) -> Span:
    """The step in the steady run [a, b) (docstring, 3–5), or a Span with info["why"] it is not one."""
    why = {"run": (a, b), "coarse_hz": fc}
    # lock-in envelope at fc over 2 cycles: narrow-band, so a noisy reference still shows its plateau
    e = 2 * np.abs(_lockin(y, fs, fc, a, b, 2.0, passes=1))
    mid = e[len(e) // 3: max(len(e) // 3 + 1, 2 * len(e) // 3)]
    med = float(np.median(mid))
    tol_e = max(PLATEAU_TOL, 4.0 * float(np.median(np.abs(mid - med))) / med)
    flat = _closing(np.abs(e - med) <= tol_e * med, max(1, int(min(fs, (b - a) / 4))))
    runs = [r for r in _runs(flat) if r[1] - r[0] >= 2 * fs / fc]
    if not runs:
        return Span(a, b, frequency_hz=fc, info={**why, "why": "transient (no plateau of the drive "
                                                                 "amplitude of 2 cycles)"})
    pa, pb = max(runs, key=lambda r: r[1] - r[0])
    f = refine_frequency(ref, fs, fc, a + pa, a + pb)
    pa, pb = a + pa, a + pb
    for _ in range(3):  # each longer plateau gives a better f, and f a longer plateau
        pa, pb = _extend(y, fs, f, pa, pb, lo, hi, tol_e)
        f = refine_frequency(ref, fs, f, pa, pb)
    if pb - pa < min_step_s * fs:
        return Span(pa, pb, frequency_hz=f, info={**why, "plateau": (pa, pb), "why": (
            f"too short ({(pb - pa) / fs:.3g} s at the drive amplitude; segment.min_step is "
            f"{min_step_s:g} s)")})
    if settle_s is not None:
        s0 = pa + int(round(settle_s * fs))
    else:
        s1 = pa + _settle_index(np.column_stack([ref[pa:pb], responses[pa:pb]]), fs, f, 0, pb - pa)
        s0 = min(pa + 2 * (s1 - pa), pa + (pb - pa) // 2)
    n_cyc = max(0, math.floor((pb - s0) * f / fs))
    end = s0 + int(round(n_cyc * fs / f))
    return Span(s0, end, frequency_hz=f, info={**why, "plateau": (pa, pb), "cycles": n_cyc})
