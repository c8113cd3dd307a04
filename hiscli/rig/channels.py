"""What every virtual-rig experiment records: the four accelerometer channels with their noise, the extra
channels, the recording's root attributes and the truth sidecar, the observer of a driven run and the
quintic ramp.

Extra channels (any kind, format version 2): `drive` (the left wheel's prescribed displacement, 0 in free
decay: the actuator holds still), `pressure_A`, `pressure_B` (gauge circuit pressures at each circuit's
junction, the accumulator's port: p_m + Δp_J, Δp_J = p_gas − p_m + k_v,acc ṅ, `RigSystem.circuit_pressure`;
0 without hydraulics), with transducer noise of std 100 Pa (a 0–40 bar transducer on a 16-bit channel is
61 Pa a bit).  Their noise comes from a second stream, SeedSequence(seed, spawn_key=(1,)), so the
accelerometer data do not change when extras are added.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from datetime import UTC, datetime
from typing import TYPE_CHECKING

import numpy as np

import hiscli
from hiscli.config.schema import RigConfig
from hiscli.errors import InputError
from hiscli.io.types import CHANNELS
from hiscli.rig.equations import RigSystem, Setup
from hiscli.rig.stepping import StepPlan
from hiscli.units import P_ATM

if TYPE_CHECKING:
    from collections.abc import Callable

EXTRA_CHANNELS = ("drive", "pressure_A", "pressure_B")  # what the virtual rig can record beyond the four
EXTRA_UNITS = {"drive": "m", "pressure_A": "Pa", "pressure_B": "Pa"}
EXTRA_NOISE = {"drive": 1e-6, "pressure_A": 100.0, "pressure_B": 100.0}  # m, Pa: LVDT and transducer noise


def _noise_std(noise_std: float | Mapping[str, float]) -> dict[str, float]:
    if isinstance(noise_std, Mapping):
        unknown = set(noise_std) - set(CHANNELS)
        if unknown:
            raise InputError("--noise", f"unknown channel(s) {sorted(unknown)} "
                             f"(channels: {', '.join(CHANNELS)})")
        out = {ch: float(noise_std.get(ch, 0.02)) for ch in CHANNELS}
    else:
        out = {ch: float(noise_std) for ch in CHANNELS}
    if any(v < 0 or not math.isfinite(v) for v in out.values()):
        raise InputError("--noise", f"noise std must be finite and not negative, got {out}")
    return out


def _channels(acc: np.ndarray, offset: float) -> np.ndarray:
    """[ÿ_wl, ÿ_wr, ÿ_v, θ̈] (…, 4) -> CHANNELS order: sprung_left, sprung_right, wheel_left, wheel_right."""
    return np.stack([acc[..., 2] + offset * acc[..., 3], acc[..., 2] - offset * acc[..., 3],
                     acc[..., 0], acc[..., 1]], axis=-1)


def _add_noise(data: np.ndarray, std: dict[str, float], rng: np.random.Generator) -> np.ndarray:
    sig = np.array([std[ch] for ch in CHANNELS])
    if not np.any(sig > 0):
        return data
    return data + rng.standard_normal(data.shape) * sig


def check_extra_channels(extra) -> tuple[str, ...]:
    """Names of extra channels the rig can record, each once, in the order given."""
    out = tuple(dict.fromkeys(c.strip() for c in (extra or ()) if c.strip()))
    bad = [c for c in out if c not in EXTRA_CHANNELS]
    if bad:
        raise InputError("--extra-channels", f"unknown channel(s) {', '.join(bad)} "
                         f"(the virtual rig records: {', '.join(EXTRA_CHANNELS)})")
    return out


def _with_extras(acc4: np.ndarray, drive: np.ndarray, circuit: np.ndarray | None, extra: tuple[str, ...],
                 mean_pressure: float, rng: np.random.Generator) -> np.ndarray:
    """Accelerometer columns (n, 4) followed by the extra channels (n, len(extra)), noise added; `circuit`
    (n, 2) the circuits' junction pressure perturbations."""
    cols = []
    for name in extra:
        if name == "drive":
            v = drive
        else:
            j = 0 if name == "pressure_A" else 1
            v = mean_pressure + circuit[:, j] if circuit is not None else np.zeros_like(drive)
        cols.append(v + EXTRA_NOISE[name] * rng.standard_normal(v.shape))
    return np.column_stack([acc4, *cols]) if cols else acc4


def _extra_rng(seed: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(1,)))


def _recorded(data: np.ndarray, drive: np.ndarray | None, circuit: np.ndarray | None, std: dict[str, float],
              rng: np.random.Generator, extra: tuple[str, ...], mean_pressure: float, seed: int,
              keeps: list[slice] | None = None) -> list[np.ndarray]:
    """Each run's recorded columns, run by run: the accelerometers `data` (n, runs, 4) with noise from
    `rng`, then the extra channels of the `drive` (n, runs; None: 0, the actuator holds still) and the
    `circuit` pressures (n, runs, 2), their noise from the seed's second stream; `keeps`: each run's
    samples (all by default)."""
    xrng = _extra_rng(seed)
    out = []
    for i in range(data.shape[1]):
        k = keeps[i] if keeps is not None else slice(None)
        acc = _add_noise(data[k, i, :], std, rng)
        d = drive[k, i] if drive is not None else np.zeros(acc.shape[0])
        c = None if circuit is None else circuit[k, i]
        out.append(_with_extras(acc, d, c, extra, mean_pressure, xrng))
    return out


def _root(cfg: RigConfig, setup: Setup, kind: str, fs: float, offset: float, description: str,
          extra: tuple[str, ...] = ()) -> dict:
    units = [*(["m/s^2"] * len(CHANNELS)), *(EXTRA_UNITS[c] for c in extra)] if extra else None
    return dict(kind=kind, arrangement=setup.arrangement, dampers_installed=setup.dampers_installed,
                mass_config=setup.mass_config, mean_pressure_Pa=float(setup.mean_pressure),
                sample_rate_Hz=float(fs), channels=[*CHANNELS, *extra], channel_units=units,
                sprung_sensor_offset_m=float(offset),
                attrs={"synthetic": True, "rig": cfg.name, "description": description,
                       "software": f"hiscli {hiscli.__version__}",
                       "created": datetime.now(UTC).isoformat(timespec="seconds")})


def _truth(kind: str, seed: int, cfg: RigConfig, setup: Setup, system: RigSystem, std: dict, dt: float,
           plan: StepPlan, gas: np.ndarray | None, **extra) -> dict:
    out = {
        "kind": kind, "seed": int(seed), "rig": cfg.name, "synthetic": True,
        "software": f"hiscli {hiscli.__version__}",
        "effects": setup.effects.model_dump(mode="json", exclude_none=True),
        "valve_loss_coefficient": setup.valve_loss.tolist(),
        "setup": setup.as_dict(), "options": system.options.as_dict(),
        "noise_std": std, "integrator": plan.record(dt),
        "mount_damping_Ns_per_m": system.mount_damping, **system.info, **extra,
    }
    if setup.outside_laws:
        out["outside_laws"] = list(setup.outside_laws)
    if gas is not None:  # the model holds only while the diaphragm is off its seat (p > p_0)
        lo, hi = float(np.min(gas)) + setup.mean_pressure, float(np.max(gas)) + setup.mean_pressure
        out["gas_pressure_range_Pa"] = {"gauge_min": lo, "gauge_max": hi}
        out["diaphragm_bottomed"] = lo <= setup.precharge_abs - P_ATM
    return out


def _check_finite(arr: np.ndarray, what: str) -> None:
    if not np.all(np.isfinite(arr)):
        raise InputError("simulate", f"the {what} integration diverged (non-finite state); "
                         "the motion may be too large for the gas volume, or the step too long")


def _observer(system: RigSystem, drive: Callable[[float], np.ndarray]):
    """Records [ÿ_wl, ÿ_wr, ÿ_v, θ̈, y_drive (, p_gas − p_m for A, B, Δp_J for A, B)] per run."""
    def observe(t, x, dx):
        u = drive(t)
        gas = system.gas_pressure(x, u)
        acc = system.accelerations(dx, u)
        parts = [acc, u[:, :1]] + ([] if gas is None else [gas, system.circuit_pressure(x, u)])
        return np.concatenate(parts, axis=1)

    return observe


def _ramp(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic ramp r(τ) = τ³(10 − 15τ + 6τ²) on [0, 1] (clipped) and its first two τ-derivatives."""
    tau = np.clip(tau, 0.0, 1.0)
    return (tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau)), 30.0 * tau**2 * (1.0 - tau) ** 2,
            60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau))
