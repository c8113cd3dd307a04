r"""Finding free-decay events and stepped-sine steps in a continuous record (specs/daq-import.md).

Free decay (`find_events`), on the sprung channels (m/s², offsets not yet removed):
  1. bursts: the RMS envelope over 1 s (longer than a body period, so a decay does not dip at its zero
     crossings) of the channels less their 4 s moving mean, above `threshold` × the idle noise (the 20th
     percentile of that envelope);
  2. onset: the last sample before the burst's peak where a 10 ms envelope is below
     max(4 N₁₀, 0.05 peak) (N₁₀ its idle level), as `hiscli.analysis.decay.find_impulse` does;
  3. an event runs from `pre_trigger` before the onset (not before the previous event's end) to the
     next push's pre-trigger, or to the time the decay is back at the noise plus twice as long again
     (at least 3 s), whichever comes first;
  4. impulse_side: the sprung channel with the larger first peak (the 0.3 s after onset);
     impulse_time_s: the time of that peak.

Stepped sine (`find_steps`), on the drive displacement (or the left wheel's acceleration turned into a
displacement by dividing its spectrum by −ω², below `F_LO` set to zero):
  1. analytic signal z = y + j·H[y] (Hilbert); envelope |z|, phase φ = unwrap(arg z);
  2. local frequency over 1 s: f(t) = [φ(t + ½ s) − φ(t − ½ s)] / 2π; a sample is steady where the drive
     is on (envelope above the idle level) and f(t ± ½ s) agree within max(0.8 % f, 0.05 Hz), gaps
     under 0.5 s bridged;
  3. steps: runs of steady samples at least `min_step` long; the drive's plateau is the part of a run
     whose lock-in envelope (|mean over 2 cycles of y e^{−jωt}|, ω from the run's median f) is within
     0.3 % (or 4 median absolute deviations, if larger) of its median (the ramps are dropped);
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
from scipy.ndimage import binary_closing, uniform_filter1d
from scipy.signal import hilbert

F_LO = 0.2  # Hz: below this a wheel acceleration is not turned into displacement
PLATEAU_TOL = 0.003  # relative envelope spread of a drive plateau (at least; 4 MADs of a noisy one)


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


def find_events(sprung: np.ndarray, fs: float, *, pre_trigger_s: float = 0.5,
                threshold: float = 8.0) -> list[Span]:
    """Pushes in the sprung accelerations (n, 2) [sprung_left, sprung_right]; see the module docstring."""
    x = np.nan_to_num(np.asarray(sprung, dtype=float))
    n = len(x)
    x = x - uniform_filter1d(x, size=max(1, int(4 * fs)), axis=0, mode="nearest")
    env = _rms(x, int(fs))
    noise = max(float(np.percentile(env, 20)), 1e-12)
    bursts = [(a, b) for a, b in _runs(env > threshold * noise) if b - a > 0.05 * fs]
    short = _rms(x, int(round(0.01 * fs)))
    n10 = max(float(np.percentile(short, 20)), 1e-12)
    quiet = env < 2.0 * noise
    onsets, quiet_at = [], []
    for a, b in bursts:
        pk = a + int(np.argmax(short[a:b]))
        thr = max(4.0 * n10, 0.05 * short[pk])
        lo = max(0, a - int(fs))
        below = np.nonzero(short[lo:pk] < thr)[0]
        onsets.append(lo + int(below[-1]) + 1 if len(below) else lo)
        q = np.nonzero(quiet[b:])[0]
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


def find_steps(ref: np.ndarray, fs: float, responses: np.ndarray, *, ref_is_acceleration: bool,
               min_step_s: float = 1.0, settle_s: float | None = None) -> list[Span]:
    """Steps in a stepped-sine record: `ref` the drive displacement or the left wheel acceleration,
    `responses` (n, c) the channels whose transients must have died out.  See the module docstring."""
    ref = np.asarray(ref, dtype=float)
    y = as_displacement(ref, fs) if ref_is_acceleration else _highpass(ref, fs, 0.05)
    z = hilbert(y)
    env = uniform_filter1d(np.abs(z), size=max(1, int(0.2 * fs)), mode="nearest")
    p5, p99 = np.percentile(env, [5, 99])
    on = env > (5 * p5 if 5 * p5 < 0.5 * p99 else 0.5 * p5)
    phi = np.unwrap(np.angle(z))
    h = max(1, int(round(0.5 * fs)))
    floc = np.full(len(y), np.nan)
    floc[h:-h] = (phi[2 * h:] - phi[:-2 * h]) / (2 * np.pi * (2 * h / fs))
    fa, fb = np.roll(floc, h), np.roll(floc, -h)
    tol = np.maximum(0.008 * np.abs(floc), 0.05)
    steady = (np.abs(fa - fb) < tol) & (floc > 0)
    steady = on & binary_closing(steady, np.ones(max(1, int(0.5 * fs)), bool))  # bridge noisy instants
    steady[:2 * h] = steady[-2 * h:] = False
    spans = []
    for a, b in _runs(steady):
        if b - a < min_step_s * fs:
            continue
        a, b = max(0, a - h), min(len(y), b + h)  # the test looked ±h around each sample
        fc = float(np.nanmedian(floc[a:b]))
        # lock-in envelope at fc over 2 cycles: narrow-band, so a noisy reference still shows its plateau
        ph = np.exp(-2j * np.pi * fc * np.arange(a, b) / fs)
        w2 = max(1, int(round(2 * fs / fc)))
        e = 2 * np.abs(uniform_filter1d((y[a:b] * ph).real, w2, mode="nearest")
                       + 1j * uniform_filter1d((y[a:b] * ph).imag, w2, mode="nearest"))
        mid = e[len(e) // 3: 2 * len(e) // 3]
        med = float(np.median(mid))
        tol_e = max(PLATEAU_TOL, 4.0 * float(np.median(np.abs(mid - med))) / med)
        flat = binary_closing(np.abs(e - med) <= tol_e * med, np.ones(max(1, int(fs)), bool))
        runs = [r for r in _runs(flat) if r[1] - r[0] >= 2 * fs / fc]
        if not runs:
            continue
        pa, pb = max(runs, key=lambda r: r[1] - r[0])
        pa, pb = a + pa, a + pb
        f = refine_frequency(ref if not ref_is_acceleration else ref, fs, fc, pa, pb)
        if settle_s is not None:
            s0 = pa + int(round(settle_s * fs))
        else:
            s1 = _settle_index(np.column_stack([ref, responses]), fs, f, pa, pb)
            s0 = min(pa + 2 * (s1 - pa), pa + (pb - pa) // 2)
        n_cyc = math.floor((pb - s0) * f / fs)
        end = s0 + int(round(n_cyc * fs / f))
        spans.append(Span(s0, end, frequency_hz=f,
                          info={"plateau": (pa, pb), "run": (a, b), "coarse_hz": fc, "cycles": n_cyc}))
    return spans
