r"""The paper's two experiments on the virtual rig, producing `Recording` objects and their ground truth.

Free decay (as the paper ran it): 8 human pushes on the sprung mass, 4 on the left then 4 on the right, each a
half-sine force pulse F(t) = −P sin(π (t − t_0)/T) at ±b on the body (generalised force F·[0, 0, 1, ±b]),
with strength P ~ U(300, 900) N and duration T ~ U(0.05, 0.25) s drawn from the seed; 0.5 s of pre-trigger
samples, then the decay back to rest.  All events are integrated as one batch.

Stepped sine: the left wheel is displacement-controlled, y_wl = X r(t) sin ωt, with a C² quintic ramp
r(τ) = τ³(10 − 15τ + 6τ²), τ = t/T_r, over `ramp_cycles` cycles; the wheel_left channel is ÿ_wl (equal to
−ω²X sin ωt once ramped).  Every step is integrated from rest until its transient has died out: the settle
time after the ramp is ln(1/settle_tol)/σ_min, σ_min the slowest decay rate of the linearised driven system
(friction removed, valves at their lowest incremental slope, so the estimate is conservative).  Then a
steady-state record of ≥ `min_record_s` and ≥ `min_cycles` cycles is kept.  All steps run as one batch to
the same end time, each step's record being the last samples of its run.

The step is dt = 1/(fs·k), samples falling on steps; k is the least integer with |λ|max·dt ≤ 1.5 (the
linearisation's spectral radius, inside RK4's stability region ≈ 2.8) and ω·dt ≤ 0.3 for the drive or the
shortest pulse; a stiff run (a stiff top mount or line compliance) is integrated by ETDRK4 instead
(`hiscli.rig.stepping`).  Accelerometer noise: white Gaussian, std per channel, from
`numpy.random.default_rng(seed)` (drawn after the impulse parameters).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from datetime import UTC, datetime
from typing import TYPE_CHECKING

import numpy as np

import hiscli
from hiscli.config.schema import RigConfig
from hiscli.errors import InputError
from hiscli.io.types import CHANNELS, Event, Recording, Step
from hiscli.rig.equations import RigOptions, RigSystem, Setup, build_system, resolve_setup
from hiscli.rig.stepping import StepPlan, plan_steps
from hiscli.units import P_ATM

if TYPE_CHECKING:
    from collections.abc import Callable

    from numpy.typing import ArrayLike

FREE_DECAY_MOUNT_LOSS_REFERENCE_HZ = 3.0  # ω_ref/2π of a mount loss factor in free decay (body modes)
MAX_SETTLE_S = 60.0  # cap on the stepped-sine settle time (reached only by undamped setups)


# --- shared helpers ---------------------------------------------------------------------------------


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


def _settle_rate(setup: Setup, options: RigOptions, prescribe: bool, mount_omega: float) -> float:
    """Slowest decay rate σ_min (1/s) of the linearised system without friction, valves at r·k_v."""
    law = setup.law
    r = law.valve_slope if law.valve_excess is not None else 1.0
    lin = replace(setup, law=replace(law, strut_friction=0.0, valve_excess=None, valve_slope=1.0),
                  valve_loss=setup.valve_loss * r)
    sysl = build_system(lin, replace(options, guide_friction_force=0.0), prescribe_left_wheel=prescribe,
                        mount_loss_omega=mount_omega)
    ev = np.linalg.eigvals(sysl.jacobian())
    return float(np.min(-ev.real))


def _root(cfg: RigConfig, setup: Setup, kind: str, fs: float, offset: float, description: str) -> dict:
    return dict(kind=kind, arrangement=setup.arrangement, dampers_installed=setup.dampers_installed,
                mass_config=setup.mass_config, mean_pressure_Pa=float(setup.mean_pressure),
                sample_rate_Hz=float(fs), channels=list(CHANNELS), sprung_sensor_offset_m=float(offset),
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
    if gas is not None:  # the model holds only while the diaphragm is off its seat (p > p_0)
        lo, hi = float(np.min(gas)) + setup.mean_pressure, float(np.max(gas)) + setup.mean_pressure
        out["gas_pressure_range_Pa"] = {"gauge_min": lo, "gauge_max": hi}
        out["diaphragm_bottomed"] = lo <= setup.precharge_abs - P_ATM
    return out


def _check_finite(arr: np.ndarray, what: str) -> None:
    if not np.all(np.isfinite(arr)):
        raise InputError("simulate", f"the {what} integration diverged (non-finite state); "
                         "the motion may be too large for the gas volume, or the step too long")


# --- free decay -------------------------------------------------------------------------------------


def simulate_free_decay(cfg: RigConfig, mass_config: int, arrangement: str | None = None,
                        mean_pressure: float | None = None, seed: int = 0, fs: float = 500.0,
                        noise_std: float | Mapping[str, float] = 0.02, n_events: int = 8, *,
                        effects: dict | None = None, dampers_installed: bool = True,
                        sprung_sensor_offset_m: float = 0.6, pre_trigger_s: float = 0.5,
                        duration_s: float | None = None, impulse_peaks_N: ArrayLike | None = None,
                        impulse_durations_s: ArrayLike | None = None,
                        peak_range_N: tuple[float, float] = (300.0, 900.0),
                        duration_range_s: tuple[float, float] = (0.05, 0.25), decay_tol: float = 1e-4,
                        options: RigOptions | None = None) -> tuple[Recording, dict]:
    """Free-decay recording: `n_events` pushes (first half left, then right), integrated as one batch.

    Each event lasts `duration_s` (default: pre-trigger + longest pulse + ln(1/decay_tol)/σ_min, within
    6–30 s).  `impulse_peaks_N` / `impulse_durations_s` override the drawn pulses.
    Returns (recording, truth).
    """
    opts = options or RigOptions()
    if n_events < 1:
        raise InputError("--events", f"need at least one event, got {n_events}")
    setup = resolve_setup(cfg, mass_config, arrangement, mean_pressure, effects, dampers_installed, opts)
    ref_hz = opts.mount_loss_reference_hz or FREE_DECAY_MOUNT_LOSS_REFERENCE_HZ
    omega_ref = 2.0 * math.pi * ref_hz
    system = build_system(setup, opts, mount_loss_omega=omega_ref)
    std = _noise_std(noise_std)
    rng = np.random.default_rng(seed)
    peaks = rng.uniform(*peak_range_N, n_events)
    durs = rng.uniform(*duration_range_s, n_events)
    if impulse_peaks_N is not None:
        peaks = np.broadcast_to(np.asarray(impulse_peaks_N, dtype=float), (n_events,)).copy()
    if impulse_durations_s is not None:
        durs = np.broadcast_to(np.asarray(impulse_durations_s, dtype=float), (n_events,)).copy()
    if np.any(durs <= 0) or np.any(peaks < 0):
        raise InputError("--impulse", "impulse durations must be positive and strengths not negative")
    sides = ["left"] * (n_events // 2) + ["right"] * (n_events - n_events // 2)
    b = setup.half_track
    direction = np.array([[0.0, 0.0, 1.0, b if s == "left" else -b] for s in sides])

    sigma = _settle_rate(setup, opts, False, omega_ref)
    if duration_s is None:
        tail = math.log(1.0 / decay_tol) / sigma if sigma > 0 else 30.0
        duration_s = min(30.0, max(6.0, pre_trigger_s + durs.max() + tail))
    plan = plan_steps(system, fs, math.pi / durs.min())
    k = plan.substeps
    dt = 1.0 / (fs * k)
    n_samples = int(round(duration_s * fs))
    t0 = pre_trigger_s
    amp = -peaks[:, None] * direction  # pushes are downward

    def pulses(t: float) -> np.ndarray:
        ph = (t - t0) / durs
        w = np.where((ph >= 0.0) & (ph <= 1.0), np.sin(np.pi * np.clip(ph, 0.0, 1.0)), 0.0)
        return w[:, None] * amp

    f = system.make_rhs(pulses=pulses)

    def observe(t, x, dx):
        gas = system.gas_pressure(x, None)
        acc = system.accelerations(dx, None)
        return acc if gas is None else np.concatenate([acc, gas], axis=1)

    x0 = np.zeros((n_events, system.n_states))
    _, rec = plan.run(f, x0, dt, (n_samples - 1) * k, record_every=k, observe=observe)
    _check_finite(rec, "free-decay")
    data = _channels(rec[:, :, :4], sprung_sensor_offset_m)  # (n_samples, n_events, 4)
    events = []
    for i in range(n_events):
        acc = _add_noise(data[:, i, :], std, rng)
        events.append(Event(acceleration=acc, impulse_side=sides[i], impulse_time_s=float(t0 + durs[i] / 2),
                            name=f"{i:03d}"))
    root = _root(cfg, setup, "free-decay", fs, sprung_sensor_offset_m,
                 f"virtual-rig free decay: {n_events} pushes, mass config {mass_config}, {setup.arrangement}")
    rec_out = Recording(**root, events=events)
    truth = _truth("free-decay", seed, cfg, setup, system, std, dt, plan,
                   rec[:, :, 4:] if rec.shape[2] > 4 else None,
                   mount_loss_reference_hz=ref_hz, event_duration_s=n_samples / fs, decay_rate_per_s=sigma,
                   events=[{"name": e.name, "side": s, "peak_force_N": float(p), "duration_s": float(d),
                            "start_s": t0, "impulse_Ns": float(2.0 * p * d / math.pi), "direction": "down"}
                           for e, s, p, d in zip(events, sides, peaks, durs, strict=True)])
    return rec_out, truth


# --- stepped sine -----------------------------------------------------------------------------------


def ramped_sine_drive(amplitude: float, omega: np.ndarray,
                      t_ramp: np.ndarray) -> Callable[[float], np.ndarray]:
    """u(t) = [y, ẏ, ÿ] (steps, 3) of y = X r(t/T_r) sin ωt with the quintic ramp r; last value cached."""
    X = float(amplitude)
    cache: dict = {}

    def u(t: float) -> np.ndarray:
        if cache.get("t") == t:
            return cache["u"]
        tau = np.clip(t / t_ramp, 0.0, 1.0)
        r = tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))
        rd = 30.0 * tau**2 * (1.0 - tau) ** 2 / t_ramp
        rdd = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / t_ramp**2
        s, c = np.sin(omega * t), np.cos(omega * t)
        out = np.empty((omega.size, 3))
        out[:, 0] = X * r * s
        out[:, 1] = X * (rd * s + r * omega * c)
        out[:, 2] = X * (rdd * s + 2.0 * rd * omega * c - r * omega**2 * s)
        cache["t"], cache["u"] = t, out
        return out

    return u


def simulate_stepped_sine(cfg: RigConfig, mass_config: int, arrangement: str | None = None,
                          mean_pressure: float | None = None, seed: int = 0, fs: float = 500.0,
                          amplitude: float = 2.6e-3, f_start: float = 0.5, f_stop: float = 20.0,
                          f_step: float = 0.25, noise_std: float | Mapping[str, float] = 0.02, *,
                          frequencies_hz: ArrayLike | None = None, effects: dict | None = None,
                          dampers_installed: bool = True,
                          sprung_sensor_offset_m: float = 0.6, ramp_cycles: float = 3.0,
                          settle_tol: float = 1e-4, min_record_s: float = 3.0, min_cycles: float = 10.0,
                          options: RigOptions | None = None) -> tuple[Recording, dict]:
    """Stepped-sine recording: left wheel driven at X = `amplitude` over f_start…f_stop in f_step
    (or `frequencies_hz`), all steps integrated at once.  Returns (recording, truth)."""
    opts = options or RigOptions()
    if frequencies_hz is None:
        if not (0 < f_start <= f_stop and f_step > 0):
            raise InputError("--frequencies", f"need 0 < f_start ≤ f_stop and f_step > 0, got "
                             f"{f_start:g}, {f_stop:g}, {f_step:g}")
        frequencies_hz = np.arange(f_start, f_stop + f_step / 2.0, f_step)
    freqs = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    if np.any(freqs <= 0) or np.any(freqs >= fs / 2):
        raise InputError("--frequencies", f"frequencies must lie in (0, fs/2 = {fs / 2:g}) Hz")
    if not amplitude > 0:
        raise InputError("--amplitude", f"amplitude must be positive, got {amplitude:g}")
    setup = resolve_setup(cfg, mass_config, arrangement, mean_pressure, effects, dampers_installed, opts)
    omega = 2.0 * np.pi * freqs
    tm = setup.law.mount if setup.hydraulic else None  # (k, c, η)
    per_step_loss = tm is not None and tm[2] > 0 and opts.mount_loss_reference_hz is None
    omega_ref = None if per_step_loss else 2.0 * math.pi * (opts.mount_loss_reference_hz or 3.0)
    system = build_system(setup, opts, prescribe_left_wheel=True, mount_loss_omega=omega_ref)
    cb = tm[2] * tm[0] / omega if per_step_loss else None
    std = _noise_std(noise_std)
    rng = np.random.default_rng(seed)

    sigma = _settle_rate(setup, opts, True, omega_ref if omega_ref is not None else float(omega.min()))
    if per_step_loss:  # the least-damped step: the highest frequency has the smallest c_b
        sigma = min(sigma, _settle_rate(setup, opts, True, float(omega.max())))
    settle = min(MAX_SETTLE_S, math.log(1.0 / settle_tol) / sigma) if sigma > 0 else MAX_SETTLE_S
    t_ramp = ramp_cycles / freqs
    t_rec = np.maximum(min_record_s, min_cycles / freqs)
    n_rec = np.ceil(t_rec * fs).astype(int)
    n_total = int(math.ceil(np.max(t_ramp + t_rec) * fs + settle * fs))
    plan = plan_steps(system, fs, float(omega.max()), cb)
    k = plan.substeps
    dt = 1.0 / (fs * k)
    drive = ramped_sine_drive(amplitude, omega, t_ramp)
    f = system.make_rhs(drive=drive, mount_damping_extra=cb)
    first = n_total - int(n_rec.max()) + 1  # first sample index kept

    def observe(t, x, dx):
        u = drive(t)
        gas = system.gas_pressure(x, u)
        acc = system.accelerations(dx, u)
        return acc if gas is None else np.concatenate([acc, gas], axis=1)

    _, rec = plan.run(f, np.zeros((freqs.size, system.n_states)), dt, n_total * k, record_every=k,
                      record_start=first * k, observe=observe)
    _check_finite(rec, "stepped-sine")
    data = _channels(rec[:, :, :4], sprung_sensor_offset_m)  # (n_kept, steps, 4)
    steps = []
    for i, fr in enumerate(freqs):
        acc = _add_noise(data[data.shape[0] - n_rec[i]:, i, :], std, rng)
        steps.append(Step(acceleration=acc, frequency_hz=float(fr), amplitude_m=float(amplitude),
                          name=f"{i:03d}"))
    root = _root(cfg, setup, "stepped-sine", fs, sprung_sensor_offset_m,
                 f"virtual-rig stepped sine: left wheel ±{amplitude * 1e3:g} mm, {freqs.size} steps "
                 f"{freqs.min():g}–{freqs.max():g} Hz, mass config {mass_config}, {setup.arrangement}")
    truth = _truth("stepped-sine", seed, cfg, setup, system, std, dt, plan,
                   rec[:, :, 4:] if rec.shape[2] > 4 else None,
                   amplitude_m=float(amplitude), frequencies_Hz=freqs.tolist(), ramp_cycles=ramp_cycles,
                   settle_s=settle, settle_tol=settle_tol, decay_rate_per_s=sigma,
                   record_s=(n_rec / fs).tolist(), run_length_s=n_total / fs,
                   mount_loss_reference_hz=None if per_step_loss else omega_ref / (2 * math.pi))
    return Recording(**root, steps=steps), truth
