"""Figures of a vehicle's forced-vibration fit (`his fit-forced VEHICLE.yaml`): measured transmissibilities
against the drive pattern's reference displacement, with the fitted and the config's model curves."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from hiscli.output.style import styled, subplots

UNITS = {"roll": "rad/m", "pitch": "rad/m"}


@styled
def plot_vehicle_fit(data, dense_hz: np.ndarray, fitted: np.ndarray, config: np.ndarray,
                     labels: Sequence[str], title: str) -> Figure:
    """One panel per output of `data` (`FRFData` of a vehicle sweep): |T| measured (markers, ±2σ bars),
    `fitted` and `config` (complex (n_dense, k) on `dense_hz`) as lines labelled `labels`."""
    k = len(data.names)
    ncol = 2 if k > 3 else 1
    nrow = int(np.ceil(k / ncol))
    fig, axes = subplots(nrow, ncol, figsize=(4.0 * ncol, 2.2 * nrow + 0.6), sharex=True, squeeze=False,
                         constrained_layout=True)
    for j, (ax, name) in enumerate(zip(axes.ravel(), data.names, strict=False)):
        ax.errorbar(data.frequency_hz, data.magnitude[:, j], yerr=2 * data.sigma[:, j], fmt="o", ms=3,
                    color="k", label="measured")
        ax.plot(dense_hz, np.abs(fitted[:, j]), color="C0", label=labels[0])
        ax.plot(dense_hz, np.abs(config[:, j]), color="C1", ls="--", label=labels[1])
        ax.set_title(name, loc="left", fontsize=9)
        ax.set_ylabel(f"|T|  ({UNITS.get(name, 'm/m')})")
    for ax in axes.ravel()[k:]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("Frequency (Hz)")
    axes.ravel()[0].legend(fontsize=7)
    fig.suptitle(title, fontsize=10)
    return fig
