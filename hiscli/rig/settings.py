"""The settings of a virtual-rig experiment, in frozen dataclasses: what every experiment shares (`RigRun`)
and what each one adds (`Pushes` for the free decay, `SineSteps` for the stepped sine, `BroadbandDrive`
for the broadband runs).

A simulator takes them as `run=` and its own object, or as the keyword arguments they are named by
(`simulate_free_decay(cfg, 1, seed=3, n_events=2)`); keywords override the objects' fields
(`settings_from`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from hiscli.config.setup import SPRUNG_SENSOR_OFFSET_M

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from hiscli.effects.base import RigLaw
    from hiscli.rig.equations import RigOptions

STAGGER_GROUPS = 6  # distinct start times of the stepped sine's steps (segments of its integration)
# a vehicle's pushes on the post rig: the half-car rig's peak forces (300–900 N on its 649 kg sprung mass,
# 4.7–14 % of its weight) per kg of body, P ∈ U(0.46, 1.39) N/kg × m_body: a heavier body pushed as far
VEHICLE_PUSH_N_PER_KG = (300.0 / 648.8, 900.0 / 648.8)
VEHICLE_PUSHES_PER_STATION = 4  # pushes at each station (rounds of one push per station)


@dataclass(frozen=True)
class RigRun:
    """What every virtual-rig experiment shares: the seed, the sampling rate (Hz), the accelerometer noise
    std (m/s², one value or per channel), hidden effects and rig laws outside the library (name ->
    `RigLaw`), dampers, the sprung sensors' offset from the centre line (m), the rig's numerical options,
    extra channels (`EXTRA_CHANNELS`) and the name of the option or file that gave the mean pressure."""

    seed: int = 0
    fs: float = 500.0
    noise_std: float | Mapping[str, float] = 0.02
    effects: dict | None = None
    laws: dict[str, RigLaw] | None = None
    dampers_installed: bool = True
    sprung_sensor_offset_m: float = SPRUNG_SENSOR_OFFSET_M
    options: RigOptions | None = None
    extra_channels: tuple[str, ...] = ()
    pressure_source: str = "--pressure"


@dataclass(frozen=True)
class Pushes:
    """The free decay's pushes: `n_events` (first half left, then right), each event `duration_s` long
    (None: pre-trigger + longest pulse + ln(1/decay_tol)/σ_min, within 6–30 s) after `pre_trigger_s`;
    peak force (N) and duration (s) drawn uniformly from the ranges, or given (`impulse_peaks_N`,
    `impulse_durations_s`: one value or one per event)."""

    n_events: int = 8
    pre_trigger_s: float = 0.5
    duration_s: float | None = None
    impulse_peaks_N: ArrayLike | None = None
    impulse_durations_s: ArrayLike | None = None
    peak_range_N: tuple[float, float] = (300.0, 900.0)
    duration_range_s: tuple[float, float] = (0.05, 0.25)
    decay_tol: float = 1e-4

    def event_duration(self, pulse_durations: np.ndarray, settle_rate: float) -> float:
        """`duration_s`, or pre-trigger + the longest pulse + ln(1/decay_tol)/σ_min within 6–30 s (σ_min:
        the slowest mode's decay rate, 1/s)."""
        if self.duration_s is not None:
            return self.duration_s
        tail = math.log(1.0 / self.decay_tol) / settle_rate if settle_rate > 0 else 30.0
        return min(30.0, max(6.0, self.pre_trigger_s + float(np.max(pulse_durations)) + tail))


@dataclass(frozen=True)
class SineSteps:
    """The stepped sine: the left wheel at ±`amplitude` (m) from `f_start` to `f_stop` in `f_step` (Hz), or
    at `frequencies_hz`; a quintic ramp over `ramp_cycles`, settling to `settle_tol`, a record of ≥
    `min_record_s` and ≥ `min_cycles`; the steps start at ≤ `stagger_groups` times."""

    amplitude: float = 2.6e-3
    f_start: float = 0.5
    f_stop: float = 20.0
    f_step: float = 0.25
    frequencies_hz: ArrayLike | None = None
    ramp_cycles: float = 3.0
    settle_tol: float = 1e-4
    min_record_s: float = 3.0
    min_cycles: float = 10.0
    stagger_groups: int = STAGGER_GROUPS


@dataclass(frozen=True)
class BroadbandDrive:
    """The broadband drive: `n_runs` runs of `duration_s`, the left wheel driven by a tapered `excitation`
    (random: RMS `amplitude`; chirp: peak `amplitude`, `sweep` log or linear) over `band_hz`."""

    excitation: str = "random"
    band_hz: tuple[float, float] = (0.5, 20.0)
    amplitude: float = 2.6e-3
    duration_s: float = 30.0
    n_runs: int = 4
    sweep: str = "log"


S = TypeVar("S")


def settings_from(run: RigRun, own: S, kw: dict[str, Any]) -> tuple[RigRun, S]:
    """`run` and the experiment's `own` settings with the keyword arguments `kw` put in their fields; a
    keyword that is neither's is a TypeError, as for any function."""
    names = [{f.name for f in fields(x)} for x in (run, own)]
    unknown = sorted(set(kw) - names[0] - names[1])
    if unknown:
        raise TypeError(f"unexpected keyword argument(s) {', '.join(unknown)}")
    return (replace(run, **{k: v for k, v in kw.items() if k in names[0]}),
            replace(own, **{k: v for k, v in kw.items() if k in names[1]}))
