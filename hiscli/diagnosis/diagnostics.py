"""Where model and measurement disagree, and model-free hints, computed before any candidate is fitted.

- Residual map: mean squared noise-normalised residual r = (|T_model| − |T_meas|)/σ per setup × channel
  × frequency band; ≈ 1 where the model is at the noise level.
- Peak table: each measured resonance's frequency, magnitude and half-power damping against the model.
- Harmonic distortion of the raw steps, odd and even apart (odd: symmetric nonlinearity such as dry
  friction or a symmetric valve knee; even: asymmetry).
- ζ against amplitude across the free-decay pushes: a slope says the damping depends on amplitude
  (friction: falls as amplitude grows; blow-off: falls as amplitude grows at high flow).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from scipy import stats

BANDS_HZ = ((0.0, 3.0), (3.0, 8.0), (8.0, 15.0), (15.0, 20.0))
CHANNELS = ("wheel_right", "bounce", "roll")


def residual_map(data, curves: Sequence) -> pd.DataFrame:
    """Rows: setup × channel; columns: bands; values: mean r² (NaN where a band holds no data)."""
    rows = []
    for i, c in enumerate(curves):
        d = data.frf[i]
        r = (c.magnitudes() - d.magnitude) / data.sigma(i)
        for j, ch in enumerate(CHANNELS):
            row = {"setup": d.label(), "split": data.split[i], "channel": ch}
            for lo, hi in BANDS_HZ:
                sel = (d.frequency_hz > lo) & (d.frequency_hz <= hi)
                row[f"{lo:g}-{hi:g} Hz"] = float(np.mean(r[sel, j] ** 2)) if sel.any() else np.nan
            rows.append(row)
    return pd.DataFrame(rows)


def _peak(f: np.ndarray, y: np.ndarray) -> tuple[float, float, float] | None:
    """(frequency, magnitude, half-power ζ) of the largest interior maximum, by a quadratic in ln|T|."""
    if f.size < 5:
        return None
    k = int(np.argmax(y))
    if k == 0 or k == f.size - 1:
        return None
    x, ly = f[k - 1 : k + 2], np.log(y[k - 1 : k + 2])
    a, b, c0 = np.polyfit(x, ly, 2)
    fp = -b / (2 * a) if a < 0 else f[k]
    yp = float(np.exp(np.polyval([a, b, c0], fp)))
    half = yp / np.sqrt(2)
    lo = np.where(y[:k] < half)[0]
    hi = np.where(y[k:] < half)[0]
    zeta = np.nan
    if lo.size and hi.size:
        f1 = np.interp(half, [y[lo[-1]], y[lo[-1] + 1]], [f[lo[-1]], f[lo[-1] + 1]])
        j = k + hi[0]
        f2 = np.interp(half, [y[j], y[j - 1]], [f[j], f[j - 1]])
        zeta = (f2 - f1) / (2 * fp)
    return float(fp), yp, float(zeta)


def peak_table(data, nominal_dense: Sequence, dense_f: np.ndarray) -> pd.DataFrame:
    """Per setup and channel: the measured resonance against the model's (frequency, |T|, damping)."""
    rows = []
    for i, c in enumerate(nominal_dense):
        d = data.frf[i]
        for j, ch in enumerate(CHANNELS):
            pm = _peak(d.frequency_hz, d.magnitude[:, j])
            inside = (dense_f >= d.frequency_hz.min()) & (dense_f <= d.frequency_hz.max())
            pt = _peak(dense_f[inside], np.abs(getattr(c, ch))[inside])
            if pm is None or pt is None:
                continue
            rows.append(
                {
                    "setup": d.label(),
                    "channel": ch,
                    "f_measured_Hz": pm[0],
                    "f_model_Hz": pt[0],
                    "frequency_shift_pct": 100 * (pm[0] / pt[0] - 1),
                    "peak_measured": pm[1],
                    "peak_model": pt[1],
                    "magnitude_error_pct": 100 * (pm[1] / pt[1] - 1),
                    "zeta_measured": pm[2],
                    "zeta_model": pt[2],
                    "damping_error_pct": (
                        100 * (pm[2] / pt[2] - 1) if np.isfinite(pm[2] * pt[2]) else np.nan
                    ),
                }
            )
    return pd.DataFrame(rows)


def distortion(processed: Sequence, labels: Sequence[str]) -> pd.DataFrame:
    """Median odd and even THD (%) of the output channels per setup and band."""
    rows = []
    for res, lab in zip(processed, labels, strict=True):
        if res is None:
            continue
        for lo, hi in BANDS_HZ:
            sel = (res.frequency_hz > lo) & (res.frequency_hz <= hi) & res.usable
            if not sel.any():
                continue
            for k, s in enumerate(res.series):
                if s not in ("wheel_right", "bounce", "roll"):
                    continue
                rows.append(
                    {
                        "setup": lab,
                        "band": f"{lo:g}-{hi:g} Hz",
                        "series": s,
                        "thd_odd_pct": 100 * float(np.nanmedian(res.thd_odd[sel, k])),
                        "thd_even_pct": 100 * float(np.nanmedian(res.thd_even[sel, k])),
                    }
                )
    return pd.DataFrame(rows)


def zeta_amplitude_trend(decays: Sequence, labels: Sequence[str]) -> pd.DataFrame:
    """Per recording and mode: the slope of ζ against ln(amplitude) over the pushes, with its p-value."""
    rows = []
    for res, lab in zip(decays, labels, strict=True):
        z = res.zeta_vs_amplitude
        for mode in ("bounce", "roll"):
            sel = z[z["mode"] == mode]
            if len(sel) < 4:
                continue
            fit = stats.linregress(np.log(sel.amplitude.to_numpy()), sel.zeta.to_numpy())
            rows.append(
                {
                    "recording": lab,
                    "mode": mode,
                    "n": len(sel),
                    "zeta_mean": float(sel.zeta.mean()),
                    "dzeta_dlnA": float(fit.slope),
                    "p_value": float(fit.pvalue),
                }
            )
    return pd.DataFrame(rows)
