"""The typed results of the free-decay fit: one event (`DecayFit`), a recording (`FreeDecayResult`), and
the error of an event that cannot be used (`UnusableEvent`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from hiscli.errors import InputError
from hiscli.units import rad_to_hz


class UnusableEvent(InputError):
    """An event whose decay cannot be fitted, or that the fit-quality gates refuse (several pushes, a
    knock, clipping, an implausible mode); bad data (NaN, a missing channel) stays a plain InputError."""


@dataclass
class DecayFit:
    """The modal fit of one free-decay event.

    `modes[name]` holds `omega_n` (rad/s), `zeta`, `omega_n_se`, `zeta_se` for `bounce` and `roll` (a mode
    that could not be identified is absent).  `amplitude[name]` is |R| of the mode in its own channel at
    the start of the fitted window (m/s² for bounce, rad/s² for roll).  `window` = (start, end) sample
    indices of the fitted free decay (end exclusive); `t` the times of those samples (s, event time base
    i/fs); `model_signals` (n_window, n_channels) the fitted model in channel units, for `channels`;
    `data_signals` the measured channels on the same window; `residual_rms` per channel.  `poles` holds
    every fitted pole s_k (rad/s, Im > 0) with `pole_names` ("bounce", "roll" or "mode<k>") and
    `residues` (n_channels, n_poles), complex, channel units.  `quality`: the gates' measures
    (`decay_quality`; the table carries `residual_ratio`, residual RMS over the noise, ≈ 1 when good).
    """

    event: str
    impulse_side: str
    modes: dict[str, dict[str, float]]
    amplitude: dict[str, float]
    window: tuple[int, int]
    onset: int
    sample_rate_Hz: float
    channels: tuple[str, ...]
    t: np.ndarray
    model_signals: np.ndarray
    data_signals: np.ndarray
    residual_rms: np.ndarray
    poles: np.ndarray
    pole_names: list[str]
    residues: np.ndarray
    pole_cov: np.ndarray = field(repr=False, default_factory=lambda: np.empty((0, 0)))
    noise_std: np.ndarray = field(default_factory=lambda: np.empty(0))  # per output channel, channel units
    quality: dict[str, float] = field(default_factory=dict)  # the measures of `decay_quality_problem`

    @property
    def window_s(self) -> tuple[float, float]:
        return self.window[0] / self.sample_rate_Hz, self.window[1] / self.sample_rate_Hz

    def table(self) -> pd.DataFrame:
        rows = []
        for name, m in self.modes.items():
            rows.append({"event": self.event, "impulse_side": self.impulse_side, "mode": name,
                         "omega_n_rad_s": m["omega_n"], "frequency_Hz": rad_to_hz(m["omega_n"]),
                         "zeta": m["zeta"], "omega_n_se": m["omega_n_se"], "zeta_se": m["zeta_se"],
                         "amplitude": self.amplitude[name], "window_start_s": self.window_s[0],
                         "window_end_s": self.window_s[1],
                         "residual_ratio": self.quality.get("residual_ratio", float("nan"))})
        return pd.DataFrame(rows)


@dataclass
class FreeDecayResult:
    """All events of a free-decay recording.

    `mean[mode]` / `std[mode]`: {"omega_n", "zeta"} over the events that identified the mode (the mean
    weighted by each event's inverse variance, std
    ddof = 1; NaN for a single event), as the paper averaged its eight impulses.  `n_events[mode]` counts
    them.  `zeta_vs_amplitude`: one row per event and mode (event, impulse_side, mode, amplitude, zeta,
    omega_n).
    """

    source: str
    events: list[DecayFit]
    mean: dict[str, dict[str, float]]
    std: dict[str, dict[str, float]]
    n_events: dict[str, int]
    zeta_vs_amplitude: pd.DataFrame
    skipped: list[str] = field(default_factory=list)  # unusable events left out ("<where>: <why>")
    import_warnings: list[str] = field(default_factory=list)  # the recording's (`his import`'s warnings)

    def table(self) -> pd.DataFrame:
        """One row per event and mode."""
        frames = [e.table() for e in self.events]
        return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()

    def summary(self) -> pd.DataFrame:
        """One row per mode: mean and std over the events."""
        rows = [{"mode": m, "omega_n_rad_s": self.mean[m]["omega_n"], "omega_n_std": self.std[m]["omega_n"],
                 "zeta": self.mean[m]["zeta"], "zeta_std": self.std[m]["zeta"], "n_events": self.n_events[m]}
                for m in self.mean]
        return pd.DataFrame(rows)
