r"""Effects that the candidate library does not hold, implemented only here, for the power study and tests.

Both act on the virtual rig's recorded channels (post-processing of its output), each block (free-decay
event or stepped-sine step) filtered in the frequency domain, x → IFFT(H(f)·FFT(x)):

- `fixture_resonance`: the accelerometer of one channel sits on a bracket with a mode at f_f (ζ_f); a
  fraction μ of the sensor's response rides on it:  H(ω) = 1 + μ·(B(ω) − 1),
  B = (ω_f² + 2iζ_fω_fω)/(ω_f² − ω² + 2iζ_fω_fω) (base-excited oscillator: B → 1 at low frequency,
  |B| ≈ 1/(2ζ_f) at ω_f).
- `body_bending`: the body's first bending mode (f_b, ζ_b), driven by the bounce acceleration, adds the
  same motion to both sprung sensors: x_s → x_s + μ·(B(ω) − 1)·(x_sl + x_sr)/2.  It moves bounce only (roll
  = (sl − sr)/2d is unchanged), above the rigid-body modes.
"""

from __future__ import annotations

import copy

import numpy as np


def _oscillator(f: np.ndarray, f0: float, zeta: float) -> np.ndarray:
    w, w0 = 2 * np.pi * f, 2 * np.pi * f0
    return (w0**2 + 2j * zeta * w0 * w) / (w0**2 - w**2 + 2j * zeta * w0 * w)


def _filter(x: np.ndarray, fs: float, H) -> np.ndarray:
    """Each column of x (n, k) through the frequency response H(f) (a callable)."""
    f = np.fft.rfftfreq(x.shape[0], 1.0 / fs)
    return np.fft.irfft(np.fft.rfft(x, axis=0) * H(f)[:, None], n=x.shape[0], axis=0)


def fixture_resonance(rec, channel: str, f_hz: float = 14.0, zeta: float = 0.03,
                      participation: float = 0.005):
    """A copy of `rec` with a bracket resonance on `channel` (see the module docstring)."""
    out = copy.deepcopy(rec)
    j = out.channels.index(channel)
    fs = float(out.sample_rate_Hz)
    for block in (*out.events, *out.steps):
        acc = np.array(block.acceleration, dtype=float)
        acc[:, [j]] = _filter(acc[:, [j]], fs, lambda f: 1 + participation * (_oscillator(f, f_hz, zeta) - 1))
        block.acceleration = acc.astype(np.asarray(block.acceleration).dtype)
    return out


def body_bending(rec, f_hz: float = 17.0, zeta: float = 0.02, participation: float = 0.01):
    """A copy of `rec` with the body's bending mode on both sprung sensors (see the module docstring)."""
    out = copy.deepcopy(rec)
    jl, jr = out.channels.index("sprung_left"), out.channels.index("sprung_right")
    fs = float(out.sample_rate_Hz)
    for block in (*out.events, *out.steps):
        acc = np.array(block.acceleration, dtype=float)
        bounce = 0.5 * (acc[:, [jl]] + acc[:, [jr]])
        extra = _filter(bounce, fs, lambda f: participation * (_oscillator(f, f_hz, zeta) - 1))[:, 0]
        acc[:, jl] += extra
        acc[:, jr] += extra
        block.acceleration = acc.astype(np.asarray(block.acceleration).dtype)
    return out


OUTSIDE = {  # name -> (function, keyword arguments, the channel and band where it shows)
    "fixture_resonance": (fixture_resonance, {"channel": "wheel_right"}, ("wheel_right", "8-15 Hz")),
    "body_bending": (body_bending, {}, ("bounce", "15-20 Hz")),
}
