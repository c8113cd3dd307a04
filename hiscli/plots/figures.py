"""The results' figures in the paper's style (`hiscli.output.style`).  Frequencies are shown in Hz; roll
transmissibility in rad/m.  A result's `.plot()` reaches these through `hiscli.plots.plot`."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from hiscli.output.style import styled, subplots

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.axes import Axes

    from hiscli.analysis.decay import FreeDecayResult

PANELS = (
    ("wheel_right", "Right wheel", "|y_wr / y_wl|  (–)"),
    ("bounce", "Bounce", "|y_v / y_wl|  (–)"),
    ("roll", "Roll", "|θ / y_wl|  (rad/m)"),
)

@styled
def three_panels(title: str | None = None) -> tuple[Figure, np.ndarray]:
    fig, axes = subplots(3, 1, figsize=(6.0, 7.5), sharex=True, constrained_layout=True)
    for ax, (_, name, ylabel) in zip(axes, PANELS, strict=True):
        ax.set_title(name, loc="left", fontsize=9)
        ax.set_ylabel(ylabel)
    axes[-1].set_xlabel("Frequency (Hz)")
    if title:
        fig.suptitle(title, fontsize=10)
    return fig, axes


@styled
def plot_transmissibility(
    curves: Sequence,
    labels: Sequence[str] | None = None,
    measured: Sequence = (),
    measured_labels: Sequence[str] | None = None,
    axes: Sequence[Axes] | np.ndarray | None = None,
    title: str | None = None,
    fmax_hz: float = 20.0,
    styles: Sequence[dict] | None = None,
    measured_line: str = "none",
) -> Figure:
    """Three panels (right wheel, bounce, roll) of |T| against frequency in Hz.

    `curves` are FRFs (`hiscli.frf.FRF`, the model's: lines); `measured` FRFs (measured ones) are drawn
    as markers.
    """
    if axes is None:
        fig, axes = three_panels(title)
    else:
        fig = axes[0].figure
    labels = labels or [None] * len(curves)
    styles = styles or [{}] * len(curves)
    for curve, lab, st in zip(curves, labels, styles, strict=True):
        f = curve.frequency_hz
        for ax, (ch, _, _) in zip(axes, PANELS, strict=True):
            ax.plot(f, np.abs(getattr(curve, ch)), label=lab, **st)
    mlabels = measured_labels or [None] * len(measured)
    for i, (m, lab) in enumerate(zip(measured, mlabels, strict=True)):
        f = m.frequency_hz
        for ax, (ch, _, _) in zip(axes, PANELS, strict=True):
            ax.plot(
                f,
                np.abs(getattr(m, ch)),
                ls=measured_line,
                lw=0.8,
                marker="o",
                ms=3,
                mfc="none",
                color="k" if len(measured) == 1 and curves else f"C{i}",
                label=lab,
            )
    for ax in axes:
        ax.set_xlim(0.0, fmax_hz)
        ax.set_ylim(bottom=0.0)
    if any(labels) or any(mlabels):
        axes[0].legend(loc="upper right")
    return fig


@styled
def plot_profile(
    k: np.ndarray,
    eps: np.ndarray,
    k_opt: float,
    ci: tuple[float, float],
    k1: float | None = None,
    title: str | None = None,
) -> Figure:
    """ε (Eq. 8) against k_v around the Theory 2 optimum, with its profile interval."""
    fig, ax = subplots(figsize=(5.0, 3.4), constrained_layout=True)
    ax.plot(k / 1e9, eps * 1e2, color="C0")
    ax.axvline(k_opt / 1e9, color="C0", ls="--", lw=0.8, label=f"Theory 2: {k_opt / 1e9:.4g}")
    ax.axvspan(ci[0] / 1e9, ci[1] / 1e9, color="C0", alpha=0.15, label="95 % profile interval")
    if k1 is not None and k.min() <= k1 <= k.max():
        ax.axvline(k1 / 1e9, color="C1", ls=":", label=f"Theory 1: {k1 / 1e9:.4g}")
    ax.set_xlabel("k_v × 10⁻⁹ (kg s⁻¹ m⁻⁴)")
    ax.set_ylabel("ε × 10²")
    ax.legend()
    if title:
        ax.set_title(title, fontsize=9)
    return fig


@styled
def plot_decays(fit: FreeDecayResult, title: str | None = None, max_events: int = 8,
                channels: Sequence[str] = ("bounce", "roll")) -> Figure:
    """Each impulse's measured decay in each of `channels` (bounce and roll; a vehicle's pitch too) against
    the fitted modal sum, one trace per impulse (scaled to its measured peak, stacked downwards), its ω_n
    and ζ written above it."""
    events = fit.events[:max_events]
    fig, axes = subplots(1, len(channels), figsize=(3.75 * len(channels), 0.6 * len(events) + 1.3),
                         sharey=True, constrained_layout=True)
    units = {"bounce": "m/s²"}
    for ax, ch in zip(axes, channels, strict=True):
        unit = units.get(ch, "rad/s²")
        for i, ev in enumerate(events):
            if ch not in ev.channels:
                continue
            k = ev.channels.index(ch)
            t0, peak = ev.t[0], np.max(np.abs(ev.data_signals[:, k])) or 1.0
            ax.plot(ev.t - t0, ev.data_signals[:, k] / peak * 0.45 - i, color="0.6", lw=1.4,
                    label="measured" if i == 0 else None)
            ax.plot(ev.t - t0, ev.model_signals[:, k] / peak * 0.45 - i, color="C0", lw=0.8,
                    label="modal fit" if i == 0 else None)
            m = ev.modes.get(ch)
            txt = f"ω_n {m['omega_n']:.3g} rad/s, ζ {100 * m['zeta']:.3g} %" if m else "not identified"
            ax.text(0.99, 0.38 - i, f"{ev.event} ({ev.impulse_side}): {txt}", fontsize=6.5, ha="right",
                    va="bottom", transform=ax.get_yaxis_transform())
        ax.set_title(f"{ch} (each trace scaled to its peak, {unit})", loc="left", fontsize=8)
        ax.set_xlabel("time from the impulse (s)")
        ax.set_yticks([])
        ax.grid(axis="y", visible=False)
    axes[0].set_ylim(0.4 - len(events), 0.75)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncols=2, fontsize=7)
    if title:
        fig.suptitle(title, fontsize=9)
    return fig


@styled
def plot_zeta_vs_amplitude(tables: Sequence[pd.DataFrame], labels: Sequence[str]) -> Figure:
    """ζ of each impulse against its modal amplitude: a trend hints at a nonlinearity."""
    fig, axes = subplots(1, 2, figsize=(7.5, 3.0), constrained_layout=True)
    for i, (df, lab) in enumerate(zip(tables, labels, strict=True)):
        for ax, mode in zip(axes, ("bounce", "roll"), strict=True):
            sel = df[df["mode"] == mode]
            ax.plot(sel.amplitude, 100 * sel.zeta, "o", color=f"C{i}", ms=4, label=lab)
    for ax, mode, unit in zip(axes, ("bounce", "roll"), ("m/s²", "rad/s²"), strict=True):
        ax.set_title(mode, loc="left", fontsize=9)
        ax.set_xlabel(f"initial modal amplitude ({unit})")
        ax.set_ylabel("ζ (%)")
    axes[0].legend()
    return fig


@styled
def plot_modal_comparison(table3: pd.DataFrame) -> Figure:
    """Model (fitted and nominal) against measured ω_n and ζ across mass configs."""
    fig, axes = subplots(2, 2, figsize=(7.5, 5.0), sharex=True, constrained_layout=True)
    mc = table3.mass_config
    for j, mode in enumerate(("bounce", "roll")):
        for i, (q, unit) in enumerate((("omega_n", "rad/s"), ("zeta", "%"))):
            ax = axes[i, j]
            suffix = "_pct" if q == "zeta" else ""
            ax.plot(mc, table3[f"{mode}_{q}_measured{suffix}"], "ko", mfc="none", label="measured")
            ax.plot(mc, table3[f"{mode}_{q}_fitted{suffix}"], "C0s-", ms=4, label="Theory 1 (fitted)")
            ax.plot(mc, table3[f"{mode}_{q}_model{suffix}"], "C1^--", ms=4, label="model (config k_v)")
            ax.set_ylabel(f"{mode} {'ω_n' if q == 'omega_n' else 'ζ'} ({unit})")
            ax.set_xticks(list(mc))
    for ax in axes[-1]:
        ax.set_xlabel("mass config")
    axes[0, 0].legend(fontsize=7)
    return fig


@styled
def plot_residual_maps(before: pd.DataFrame, after: pd.DataFrame,
                       title: str = "Noise-normalised residuals (mean r² per block)",
                       remainder: list[dict] | None = None) -> Figure:
    """Heat maps of the residual map before and after adding the named effects; the blocks of a
    diagnosis' `remainder` (where the gap still sits) are boxed on the "after" map and numbered."""
    bands = [c for c in before.columns if c.endswith("Hz")]
    several = "amplitude_mm" in before and before.amplitude_mm.nunique() > 1  # then name each amplitude
    labels = [
        f"{r.setup}{f' ±{r.amplitude_mm:.3g} mm' if several else ''} · {r.channel}"
        f"{' (held out)' if r.split == 'test' else ''}"
        for r in before.itertuples()
    ]
    fig, axes = subplots(
        1, 2, figsize=(9.0, 0.28 * len(labels) + 1.6), sharey=True, constrained_layout=True
    )
    vmax = max(np.nanmax(before[bands].to_numpy()), 10.0)
    for ax, df, name in zip(axes, (before, after), ("before", "after"), strict=True):
        vals = np.log10(np.clip(df[bands].to_numpy(dtype=float), 1e-2, None))
        im = ax.imshow(vals, aspect="auto", cmap="magma_r", vmin=-1, vmax=np.log10(vmax))
        ax.grid(False)
        ax.set_xticks(range(len(bands)), bands, fontsize=7, rotation=30)
        ax.set_yticks(range(len(labels)), labels, fontsize=6)
        ax.set_title(name, fontsize=9)
    for k, item in enumerate(remainder or [], start=1):
        same = (after.setup == item["setup"]).to_numpy() & (after.channel == item["channel"]).to_numpy()
        amp = np.isclose(after.amplitude_mm.to_numpy(float), item.get("amplitude_mm", np.nan), equal_nan=True)
        rows = np.nonzero(same & amp)[0]
        if item["band"] not in bands or not rows.size:
            continue
        x, y = bands.index(item["band"]), int(rows[0])
        axes[1].add_patch(Rectangle((x - 0.5, y - 0.5), 1, 1, fill=False, ec="cyan", lw=2.2))
        axes[1].text(x + 0.42, y - 0.42, str(k), color="cyan", fontsize=7, ha="right", va="top")
    if remainder:
        axes[1].set_title("after (boxed: the remainder, largest first)", fontsize=9)
    cb = fig.colorbar(im, ax=axes, shrink=0.8)
    cb.set_label("log₁₀ mean r²  (0 = noise level)")
    fig.suptitle(title, fontsize=9)
    return fig


# --- figures of the typed results (`Result.plot()`): each draws its result's `.table()` -----------------
def _mode_pair(fig: Figure, axes, ylabel: str, xlabel: str, title: str | None) -> Figure:
    """Labels, legend and title of a (frequency, ζ %) pair of panels."""
    axes[0].set_ylabel(ylabel)
    axes[1].set_ylabel("ζ (%)")
    for ax in axes:
        ax.set_xlabel(xlabel)
    axes[0].legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=9)
    return fig


@styled
def plot_modes_vs_pressure(table: pd.DataFrame, title: str | None = None) -> Figure:
    """Predicted f_n and ζ of each mode against the mean pressure (`PredictResult.table()`)."""
    fig, axes = subplots(1, 2, figsize=(7.5, 3.0), constrained_layout=True)
    for i, (mode, g) in enumerate(table.groupby("mode", sort=False)):
        x = g.mean_pressure_bar.to_numpy(float)
        axes[0].plot(x, g.frequency_Hz, "o-", color=f"C{i}", ms=4, label=mode)
        axes[1].plot(x, 100 * g.zeta.to_numpy(float), "o-", color=f"C{i}", ms=4, label=mode)
    return _mode_pair(fig, axes, "f_n (Hz)", "mean pressure, gauge (bar)", title)


@styled
def plot_measured_modes(table: pd.DataFrame, title: str | None = None, by: str = "mass_config") -> Figure:
    """Measured ω_n and ζ (± standard error) of each mode per mass config (`FitFreeResult.table()`), or per
    the column `by`."""
    fig, axes = subplots(1, 2, figsize=(7.5, 3.0), constrained_layout=True)
    for i, (mode, g) in enumerate(table.groupby("mode", sort=False)):
        x = g[by].astype(str).to_numpy()
        axes[0].errorbar(x, g.omega_n_rad_s.to_numpy(float), yerr=g.omega_n_sem.to_numpy(float), fmt="o",
                         color=f"C{i}", ms=4, capsize=2, label=mode)
        axes[1].errorbar(x, 100 * g.zeta.to_numpy(float), yerr=100 * g.zeta_sem.to_numpy(float), fmt="o",
                         color=f"C{i}", ms=4, capsize=2, label=mode)
    return _mode_pair(fig, axes, "ω_n (rad/s)", by.replace("_", " "), title)


@styled
def plot_kv_fits(table: pd.DataFrame, k_v_theory1: float | None = None, title: str | None = None) -> Figure:
    """Theory 2 k_v of each fit with its 95 % interval, against Theory 1's (`FitForcedResult.table()`)."""
    fig, ax = subplots(figsize=(5.0, 0.4 * len(table) + 1.4), constrained_layout=True)
    y = np.arange(len(table))
    k = table.k_v.to_numpy(float) / 1e9
    lo, hi = table.k_v_lo95.to_numpy(float) / 1e9, table.k_v_hi95.to_numpy(float) / 1e9
    ax.errorbar(k, y, xerr=np.vstack([k - lo, hi - k]), fmt="o", color="C0", capsize=3, label="Theory 2")
    if k_v_theory1 is not None:
        ax.axvline(k_v_theory1 / 1e9, color="C1", ls=":", label="Theory 1")
    ax.set_yticks(y, [str(s) for s in table.setup], fontsize=7)
    ax.set_xlabel("k_v × 10⁻⁹ (kg s⁻¹ m⁻⁴)")
    ax.legend(fontsize=7)
    if title:
        ax.set_title(title, fontsize=9)
    return fig


@styled
def plot_candidates(table: pd.DataFrame, eps_before: float | None, eps_after: float | None,
                    eps_noise: float | None = None, title: str | None = None) -> Figure:
    """ε (Eq. 8) of each candidate's refit against the baseline's, the final model's and the noise's
    (`DiagnosisResult.table()`); the named candidates filled."""
    fig, ax = subplots(figsize=(6.0, 0.32 * len(table) + 1.4), constrained_layout=True)
    y = np.arange(len(table))
    eps = table.epsilon.to_numpy(float) * 1e6
    named = table.named.to_numpy(bool)
    ax.plot(eps[~named], y[~named], "o", mfc="none", color="C0", label="candidate")
    ax.plot(eps[named], y[named], "o", color="C2", label="named")
    for value, style, label in ((eps_before, "--", "baseline"), (eps_after, "-", "final model"),
                                (eps_noise, ":", "noise alone")):
        if value is not None:
            ax.axvline(value * 1e6, color="0.4", ls=style, lw=0.9, label=label)
    ax.set_yticks(y, [f"{s}: {c}" for s, c in zip(table.step, table.candidate, strict=True)], fontsize=6)
    ax.set_xscale("log")
    ax.set_xlabel("ε × 10⁶ (Eq. 8)")
    ax.legend(fontsize=6)
    if title:
        ax.set_title(title, fontsize=9)
    return fig


@styled
def plot_spans(table: pd.DataFrame, title: str | None = None) -> Figure:
    """The events or steps of an import on each source's clock (`ImportResult.table()`)."""
    sources = list(dict.fromkeys(table.source)) if len(table) else []
    fig, ax = subplots(figsize=(7.5, 0.5 * max(len(sources), 1) + 1.2), constrained_layout=True)
    for i, src in enumerate(sources):
        g = table[table.source == src]
        ax.broken_barh(list(zip(g.start_s, g.end_s - g.start_s, strict=True)), (i - 0.3, 0.6), color=f"C{i}")
    ax.set_yticks(range(len(sources)), [str(s) for s in sources], fontsize=7)
    ax.set_xlabel("time (s)")
    if title:
        ax.set_title(title, fontsize=9)
    return fig


@styled
def plot_counts(counts: dict[str, float], title: str | None = None) -> Figure:
    """A bar per count (`StudyResult.plot()`: points ok, failed, computed, cached)."""
    fig, ax = subplots(figsize=(4.5, 2.8), constrained_layout=True)
    ax.bar(list(counts), list(counts.values()), color=[f"C{i}" for i in range(len(counts))])
    ax.set_ylabel("points")
    if title:
        ax.set_title(title, fontsize=9)
    return fig
