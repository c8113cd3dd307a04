"""The segmentation figure of `his import`: the raw record with its events or steps shaded."""

from __future__ import annotations

import numpy as np


def _minmax(t: np.ndarray, x: np.ndarray, bins: int = 4000) -> tuple[np.ndarray, np.ndarray]:
    """Min/max per bin, so a long record plots fast and keeps its peaks."""
    if len(x) <= 2 * bins:
        return t, x
    q = len(x) // bins
    xs = x[: q * bins].reshape(bins, q)
    ts = t[: q * bins: q]
    return np.repeat(ts, 2), np.column_stack([xs.min(axis=1), xs.max(axis=1)]).ravel()


def plot_segmentation(result, channels=("sprung_left", "sprung_right", "wheel_left", "drive")):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    recs = result.records
    kind = result.recording.kind
    fig, axes = plt.subplots(len(recs), 1, figsize=(11, 2.8 * len(recs)), squeeze=False)
    members = iter(result.members)
    for ax, rec, spans in zip(axes[:, 0], recs, result.spans, strict=True):
        t = rec.t0 + np.arange(len(next(iter(rec.data.values())))) / rec.fs
        for j, ch in enumerate(c for c in channels if c in rec.data):
            x = rec.data[ch]
            scale = np.nanmax(np.abs(x - np.nanmedian(x))) or 1.0
            tt, xx = _minmax(t, (x - np.nanmedian(x)) / scale)
            ax.plot(tt, xx - 2.2 * j, lw=0.4, color=f"C{j}", label=f"{ch} ({rec.units[ch]})")
        every = max(1, -(-len(spans) // 20))  # at most ~20 labels
        for j in range(len(spans)):
            mm = next(members)
            ax.axvspan(mm["start_s"], mm["end_s"], color="C2" if kind == "free-decay" else "C1", alpha=0.2)
            if j % every:
                continue
            label = mm["name"] + (f" {mm['impulse_side'][0].upper()}" if kind == "free-decay"
                                  else f" {mm['frequency_Hz']:.4g} Hz")
            ax.text((mm["start_s"] + mm["end_s"]) / 2, 0.98, label, ha="center", va="top", fontsize=6,
                    rotation=0 if kind == "free-decay" else 90, transform=ax.get_xaxis_transform())
        ax.set_ylim(top=1.6 if kind == "free-decay" else 3.2)
        ax.set_yticks([])
        ax.set_xlabel("time in the source (s)")
        ax.set_title(f"{rec.path}: {len(spans)} {'events' if kind == 'free-decay' else 'steps'} "
                     "(shaded: kept)", fontsize=9)
        ax.legend(loc="lower right", fontsize=6, ncol=4)
    fig.tight_layout()
    return fig
