"""Study figures: design maps (contours of roll f_n and ζ over two keys), lines over one key, and
histograms of a Monte Carlo study's modes.  Values are shown in the unit the study file used."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from hiscli.output.style import styled, subplots

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

    from hiscli.study.design import Design

MAP_OUTPUTS = (("roll_frequency_Hz", "roll natural frequency (Hz)", 1.0),
               ("roll_zeta", "roll damping ratio ζ (%)", 100.0))


def _numeric(design: Design) -> list:
    return [a for a in design.axes if a.values is not None and all(isinstance(v, float) for v in a.values)]


def _slice(table: pd.DataFrame, design: Design, keep: list[str]) -> tuple[pd.DataFrame, str]:
    """Rows with every other axis at its first value (named in the title)."""
    sel = table
    fixed = []
    for a in design.axes:
        if a.key not in keep:
            sel = sel[sel[a.key] == a.values[0]]
            v = a.values[0]
            fixed.append(f"{a.key} = {v / a.factor:g} {a.unit}".strip() if isinstance(v, float) else
                         f"{a.key} = {v}")
    return sel, "; ".join(fixed)


@styled
def design_map(table: pd.DataFrame, design: Design, title: str = "") -> Figure:
    """Contours of roll f_n and ζ over the first two numeric grid keys (failed points left blank)."""
    ax_x, ax_y = _numeric(design)[:2]
    sel, fixed = _slice(table, design, [ax_x.key, ax_y.key])
    xs = np.array(ax_x.values) / ax_x.factor
    ys = np.array(ax_y.values) / ax_y.factor
    fig, axes = subplots(1, 2, figsize=(9.0, 3.8), constrained_layout=True)
    for ax, (col, label, scale) in zip(axes, MAP_OUTPUTS, strict=True):
        piv = sel.pivot_table(index=ax_y.key, columns=ax_x.key, values=col, dropna=False)
        piv = piv.reindex(index=list(ax_y.values), columns=list(ax_x.values))
        Z = piv.to_numpy(float) * scale
        cf = ax.contourf(xs, ys, Z, levels=14, cmap="viridis")
        cs = ax.contour(xs, ys, Z, levels=7, colors="k", linewidths=0.6)
        ax.clabel(cs, fmt="%.3g", fontsize=7)
        fig.colorbar(cf, ax=ax, label=label)
        ax.set_xlabel(ax_x.label())
        ax.set_ylabel(ax_y.label())
        ax.set_title(label, loc="left", fontsize=9)
        ax.grid(False)
    fig.suptitle(title + (f"  ({fixed})" if fixed else ""), fontsize=10)
    return fig


@styled
def design_lines(table: pd.DataFrame, design: Design, title: str = "") -> Figure:
    """Bounce and roll f_n and ζ along the first numeric grid key."""
    ax_x = _numeric(design)[0]
    sel, fixed = _slice(table, design, [ax_x.key])
    x = sel[ax_x.key].to_numpy(float) / ax_x.factor
    fig, axes = subplots(1, 2, figsize=(9.0, 3.4), constrained_layout=True)
    for mode in ("bounce", "roll"):
        axes[0].plot(x, sel[f"{mode}_frequency_Hz"], marker=".", label=mode)
        axes[1].plot(x, 100 * sel[f"{mode}_zeta"], marker=".", label=mode)
    axes[0].set_ylabel("natural frequency (Hz)")
    axes[1].set_ylabel("damping ratio ζ (%)")
    for ax in axes:
        ax.set_xlabel(ax_x.label())
        ax.legend()
    fig.suptitle(title + (f"  ({fixed})" if fixed else ""), fontsize=10)
    return fig


@styled
def histograms(table: pd.DataFrame, title: str = "") -> Figure:
    """Bounce and roll f_n and ζ over a random design, with the central 95 % marked."""
    ok = table[table.status == "ok"]
    fig, axes = subplots(2, 2, figsize=(8.0, 5.6), constrained_layout=True)
    for row, mode in enumerate(("bounce", "roll")):
        for ax, (col, label, scale) in zip(axes[row], ((f"{mode}_frequency_Hz", "f_n (Hz)", 1.0),
                                                       (f"{mode}_zeta", "ζ (%)", 100.0)), strict=True):
            v = ok[col].to_numpy(float) * scale
            v = v[np.isfinite(v)]
            ax.hist(v, bins=min(40, max(5, v.size // 10)), color="C0", alpha=0.8)
            if v.size > 1:
                for q in np.percentile(v, [2.5, 97.5]):
                    ax.axvline(q, color="k", ls="--", lw=0.8)
            ax.set_title(f"{mode}: {label}", loc="left", fontsize=9)
            ax.set_xlabel(label)
    axes[0, 0].set_ylabel("points")
    axes[1, 0].set_ylabel("points")
    fig.suptitle(title + "  (dashed: central 95 %)", fontsize=10)
    return fig


def study_figures(table: pd.DataFrame, design: Design, title: str) -> dict[str, Figure]:
    """The figures that suit the design, by file stem."""
    if (table.status == "ok").sum() == 0 or not {"roll_frequency_Hz", "roll_zeta"} <= set(table.columns):
        return {}
    if design.kind != "grid":
        return {"histograms": histograms(table, title)}
    numeric = _numeric(design)
    if len(numeric) >= 2 and all(len(a.values) >= 2 for a in numeric[:2]):
        return {"design_map": design_map(table, design, title)}
    if numeric and len(numeric[0].values) >= 2:
        return {"design_lines": design_lines(table, design, title)}
    return {}


@styled
def add_bands(fig: Figure, uncertain: list) -> None:
    """Shade each `Uncertainty`'s 95 % band of |T| on the three panels of a transmissibility figure."""
    from hiscli.units import rad_to_hz

    axes = fig.axes[:3]
    for i, u in enumerate(uncertain):
        if u.band is None:
            continue
        f = rad_to_hz(u.omega)
        for j, ax in enumerate(axes):
            ax.fill_between(f, u.band[0][:, j], u.band[1][:, j], color=f"C{i}", alpha=0.25, lw=0,
                            label="95 % from the fit" if j == 0 and i == 0 else None)
    axes[0].legend(loc="upper right")
