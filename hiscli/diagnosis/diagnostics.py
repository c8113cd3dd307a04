"""Where model and measurement disagree, and model-free hints, computed before any candidate is fitted.

- Residual map: mean squared noise-normalised residual r = (|T_model| − |T_meas|)/σ per setup × channel
  × frequency band; ≈ 1 where the model is at the noise level.  Its largest blocks after the named
  effects are the `remainder` of a `partial` or `unexplained` diagnosis.
- Peak table: each measured resonance's frequency, magnitude and half-power damping against the model.
- Harmonic distortion of the raw steps, odd and even apart (odd: symmetric nonlinearity such as dry
  friction or a symmetric valve knee; even: asymmetry).
- ζ against amplitude across the free-decay pushes: a slope says the damping depends on amplitude
  (friction: falls as amplitude grows; blow-off: falls as amplitude grows at high flow).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from hiscli.distributions import t_sf

BANDS_HZ = ((0.0, 3.0), (3.0, 8.0), (8.0, 15.0), (15.0, 20.0))
CHANNELS = ("wheel_right", "bounce", "roll")

if TYPE_CHECKING:
    from hiscli.diagnosis.data import DiagnosisData
    from hiscli.frf import FRF


def residual_map(data: DiagnosisData, curves: Sequence[FRF]) -> pd.DataFrame:
    """Rows: setup × channel; columns: bands; values: mean r² (NaN where a band holds no data)."""
    rows = []
    for i, c in enumerate(curves):
        d = data.frf[i]
        r = (c.magnitudes() - d.magnitude) / data.sigma(i)
        for j, ch in enumerate(d.names):  # the half-car's CHANNELS, or a vehicle's outputs
            amp = d.amplitude_m * 1e3 if d.amplitude_m is not None else np.nan
            row = {"setup": d.label(), "amplitude_mm": amp, "split": data.split[i], "channel": ch}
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


def peak_table(
    data: DiagnosisData, nominal_dense: Sequence[FRF], dense_f: np.ndarray
) -> pd.DataFrame:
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


def linear_trend(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Least-squares slope b of y = a + b x and the two-sided p of b = 0 (as `scipy.stats.linregress`):
    t = b / se(b), se(b)² = Σ(y − a − b x)² / ((n − 2) Σ(x − x̄)²), p = 2 P(t_{n−2} > |t|)."""
    dx, dy = x - x.mean(), y - y.mean()
    sxx = float(dx @ dx)
    if sxx == 0.0:
        return float("nan"), float("nan")
    b = float(dx @ dy) / sxx
    dof = len(x) - 2
    se = np.sqrt(float(np.sum((dy - b * dx) ** 2)) / dof / sxx)
    return b, (float(2.0 * t_sf(abs(b) / se, dof)) if se > 0 else 0.0)


def zeta_amplitude_trend(decays: Sequence, labels: Sequence[str]) -> pd.DataFrame:
    """Per recording and mode: the slope of ζ against ln(amplitude) over the pushes, with its p-value."""
    rows = []
    for res, lab in zip(decays, labels, strict=True):
        z = res.zeta_vs_amplitude
        for mode in ("bounce", "roll"):
            sel = z[z["mode"] == mode]
            if len(sel) < 4:
                continue
            slope, p = linear_trend(np.log(sel.amplitude.to_numpy()), sel.zeta.to_numpy())
            rows.append(
                {
                    "recording": lab,
                    "mode": mode,
                    "n": len(sel),
                    "zeta_mean": float(sel.zeta.mean()),
                    "dzeta_dlnA": slope,
                    "p_value": p,
                }
            )
    return pd.DataFrame(rows)


def amplitude_dependence(data: DiagnosisData, curves: Sequence[FRF] | None = None
                         ) -> pd.DataFrame:
    """Homogeneity where one setup was swept at two drive amplitudes.

    HI(f) = ln|T_A2| − ln|T_A1| on the common frequencies; a linear system gives HI = 0 within the noise
    σ_HI = √((σ₁/|T₁|)² + (σ₂/|T₂|)²).  Reported per channel and band as the mean HI (%) and χ²/n.
    With model `curves` (one per sweep) the model's own HI is subtracted: what is left is the amplitude
    dependence the model misses.
    """
    rows = []
    groups: dict = {}
    for i, d in enumerate(data.frf):
        groups.setdefault((d.arrangement, round(d.mean_pressure_Pa), d.mass_config), []).append(i)
    for idx in groups.values():
        idx = sorted(idx, key=lambda i: data.frf[i].amplitude_m or 0.0)
        for a, b in zip(idx[:-1], idx[1:], strict=True):
            da, db = data.frf[a], data.frf[b]
            if not da.amplitude_m or not db.amplitude_m or db.amplitude_m < 1.1 * da.amplitude_m:
                continue
            f, ia, ib = np.intersect1d(
                np.round(da.frequency_hz, 6), np.round(db.frequency_hz, 6), return_indices=True
            )
            if f.size < 3:
                continue
            hi = np.log(db.magnitude[ib] / da.magnitude[ia])
            if curves is not None:
                hi = hi - np.log(curves[b].magnitudes()[ib] / curves[a].magnitudes()[ia])
            sa, sb = data.sigma(a)[ia] / da.magnitude[ia], data.sigma(b)[ib] / db.magnitude[ib]
            s = np.sqrt(sa**2 + sb**2)
            for j, ch in enumerate(CHANNELS):
                for lo, hi_f in BANDS_HZ:
                    sel = (f > lo) & (f <= hi_f)
                    if sel.any():
                        rows.append(
                            {
                                "setup": da.label(),
                                "amplitudes_mm": f"{1e3 * da.amplitude_m:.3g} → {1e3 * db.amplitude_m:.3g}",
                                "channel": ch,
                                "band": f"{lo:g}-{hi_f:g} Hz",
                                "mean_change_pct": 100 * float(np.mean(hi[sel, j])),
                                "chi2_per_point": float(np.mean((hi[sel, j] / s[sel, j]) ** 2)),
                            }
                        )
    return pd.DataFrame(rows)


def remainder(resmap: pd.DataFrame, threshold: float, homogeneity: pd.DataFrame | None = None,
              top: int = 6) -> list[dict]:
    """The blocks of a residual map above `threshold` (mean r²: a reduced χ²), largest first.

    Each: {setup, channel, band, reduced_chi2, amplitude_mm, split} and, where the setup was swept at two
    amplitudes, the amplitude dependence the model misses in that block (`amplitude_dependence` with the
    model subtracted): its mean change (%) and χ²/point (1 = within the noise)."""
    long = resmap.melt(id_vars=["setup", "amplitude_mm", "split", "channel"], var_name="band",
                       value_name="reduced_chi2").dropna(subset=["reduced_chi2"])
    long = long[long.reduced_chi2 > threshold].sort_values("reduced_chi2", ascending=False).head(top)
    out = []
    for r in long.itertuples():
        item = {"setup": r.setup, "channel": r.channel, "band": r.band, "reduced_chi2": float(r.reduced_chi2),
                "amplitude_mm": float(r.amplitude_mm), "split": r.split}
        if homogeneity is not None and not homogeneity.empty:
            h = homogeneity[(homogeneity.setup == r.setup) & (homogeneity.channel == r.channel)
                            & (homogeneity.band == r.band)]
            if len(h):
                item["amplitude_dependence"] = {
                    "amplitudes_mm": str(h.iloc[0].amplitudes_mm),
                    "mean_change_pct": float(h.iloc[0].mean_change_pct),
                    "chi2_per_point": float(h.iloc[0].chi2_per_point)}
        out.append(item)
    return out


def describe_remainder(items: Sequence[dict], limit: int = 3) -> str:
    """The remainder in words: "the gap sits in wheel_right 8–15 Hz at anti-synchronous, 20 bar, …"."""
    if not items:
        return "no block of the residual map stays above the threshold"
    parts = []
    for it in items[:limit]:
        band = it["band"].replace("-", "–")
        held = " (held out)" if it.get("split") == "test" else ""
        txt = f"{it['channel']} {band} at {it['setup']}{held}, reduced χ² {it['reduced_chi2']:.3g}"
        amp = it.get("amplitude_dependence")
        if amp and amp["chi2_per_point"] > 2:
            txt += (f", changing with amplitude ({amp['amplitudes_mm']} mm: {amp['mean_change_pct']:+.2g} % "
                    f"beyond the model, χ²/point {amp['chi2_per_point']:.3g})")
        parts.append(txt)
    return "the gap sits in " + "; ".join(parts)
