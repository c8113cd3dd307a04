r"""The paper's two experiments on the virtual rig, producing `Recording` objects and their ground truth.

Free decay (as the paper ran it): 8 human pushes on the sprung mass, 4 on the left then 4 on the right, each a
half-sine force pulse F(t) = −P sin(π (t − t_0)/T) at ±b on the body (generalised force F·[0, 0, 1, ±b]),
with strength P ~ U(300, 900) N and duration T ~ U(0.05, 0.25) s drawn from the seed; 0.5 s of pre-trigger
samples, then the decay back to rest.  All events are integrated as one batch, the pushes' forcing
dropped from the first sample after the last push ends.

Stepped sine: the left wheel is displacement-controlled, y_wl = X r(t) sin ωt, with a C² quintic ramp
r(τ) = τ³(10 − 15τ + 6τ²), τ = t/T_r, over `ramp_cycles` cycles; the wheel_left channel is ÿ_wl (equal to
−ω²X sin ωt once ramped).  Every step is integrated from rest until its transient has died out: the settle
time after the ramp is ln(1/settle_tol)/σ_min, σ_min the slowest decay rate of the linearised driven system
(friction removed, valves at their lowest incremental slope, so the estimate is conservative).  Then a
steady-state record of ≥ `min_record_s` and ≥ `min_cycles` cycles is kept.  Each step runs only as long as
it needs, T_r + settle + record (not as long as the longest step, as before): the steps start at staggered
times and all end together, each in its own local time t − t0_i (its drive and ramp start at t0_i), each
step's record being the last samples of its run.  The starts are a handful (`STAGGER_GROUPS`, grouping steps
of similar need, each group run as long as its longest step; `stagger`), and between two starts only the
started steps are in the batch (one not yet started is at rest: zero state, zero drive), integrated as one
segment with its own step plan for its steps' highest drive frequency (the early segments hold only the long,
low-frequency steps).  The records differ from a full-length run by the transient residue (< settle_tol)
and the drive's phase at the record's start.

The step is dt = 1/(fs·k), samples falling on steps; k is the least integer with |λ|max·dt ≤ 1.5 (the
linearisation's spectral radius, inside RK4's stability region ≈ 2.8) and ω·dt ≤ 0.3 for the drive (the
highest of a segment's steps) or the shortest pulse; a stiff run (a stiff top mount or line compliance) is
integrated by ETDRK4 instead (`hiscli.rig.stepping`).  Accelerometer noise: white Gaussian, std per channel,
from `numpy.random.default_rng(seed)` (drawn after the impulse parameters).

Broadband (format version 2): the left wheel follows one long prescribed displacement per run, tapered in
and out by the quintic ramp (so y, ẏ, ÿ start and end at 0):
- random: band-limited Gaussian noise by FFT synthesis, a flat displacement spectrum on [f_lo, f_hi] with
  complex-normal coefficients from the seed, scaled to the RMS `amplitude` before the taper; its exact
  derivatives come from the same spectrum (jω, −ω²);
- chirp: y = X sin φ(t), a log (or linear) sweep φ̇ = 2π f(t) from f_lo/1.2 to 1.1 f_hi, X the peak.
The drive is tabulated on the half-step grid of RK4 (all stage times fall on it).  Several runs go as one
batch; each has its own drive (random) and noise.

Extra channels (any kind, format version 2): `drive` (the left wheel's prescribed displacement, 0 in free
decay: the actuator holds still), `pressure_A`, `pressure_B` (gauge circuit pressures at each circuit's
junction, the accumulator's port: p_m + Δp_J, Δp_J = p_gas − p_m + k_v,acc ṅ, `RigSystem.circuit_pressure`;
0 without hydraulics), with transducer noise of std 100 Pa (a 0–40 bar transducer on a 16-bit channel is
61 Pa a bit).  Their noise comes from a second stream, SeedSequence(seed, spawn_key=(1,)), so the
accelerometer data do not change when extras are added.

Every experiment resolves its setup through `resolve_setup` (`hiscli.config.setup.resolve_setup_si`, shared
with the model); `pressure_source` names the option or file that gave the mean pressure, should it be at or
below the accumulator precharge.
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
from hiscli.effects.base import RigLaw
from hiscli.errors import InputError
from hiscli.io.types import CHANNELS, Event, Recording, Run, Step
from hiscli.rig.equations import RigOptions, RigSystem, Setup, build_system, resolve_setup
from hiscli.rig.integrate import GridDrive
from hiscli.rig.stepping import StepPlan, plan_steps
from hiscli.units import P_ATM

if TYPE_CHECKING:
    from collections.abc import Callable

    from numpy.typing import ArrayLike

EXTRA_CHANNELS = ("drive", "pressure_A", "pressure_B")  # what the virtual rig can record beyond the four
EXTRA_UNITS = {"drive": "m", "pressure_A": "Pa", "pressure_B": "Pa"}
EXTRA_NOISE = {"drive": 1e-6, "pressure_A": 100.0, "pressure_B": 100.0}  # m, Pa: LVDT and transducer noise
FREE_DECAY_MOUNT_LOSS_REFERENCE_HZ = 3.0  # ω_ref/2π of a mount loss factor in free decay (body modes)
STAGGER_GROUPS = 6  # distinct start times of the stepped sine's steps (segments of its integration)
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
                        options: RigOptions | None = None, extra_channels: tuple[str, ...] = (),
                        pressure_source: str = "--pressure",
                        laws: dict[str, RigLaw] | None = None) -> tuple[Recording, dict]:
    """Free-decay recording: `n_events` pushes (first half left, then right), integrated as one batch.

    Each event lasts `duration_s` (default: pre-trigger + longest pulse + ln(1/decay_tol)/σ_min, within
    6–30 s).  `impulse_peaks_N` / `impulse_durations_s` override the drawn pulses.  `extra_channels`
    (from `EXTRA_CHANNELS`) are recorded too (format version 2).  `laws` (name -> `RigLaw`) adds rig laws
    outside the effects library (named in the truth).  Returns (recording, truth).
    """
    opts = options or RigOptions()
    extra = check_extra_channels(extra_channels)
    if n_events < 1:
        raise InputError("--events", f"need at least one event, got {n_events}")
    setup = resolve_setup(cfg, mass_config, arrangement, mean_pressure, effects, dampers_installed, opts,
                          pressure_source, laws)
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

    def observe(t, x, dx):
        gas = system.gas_pressure(x, None)
        acc = system.accelerations(dx, None)
        return acc if gas is None else np.concatenate([acc, gas, system.circuit_pressure(x, None)], axis=1)

    # two segments: the pushes, then from the first sample after the last push ends without them (exactly 0)
    n_push = min(n_samples - 1, int(math.ceil((t0 + durs.max()) * fs)))
    x = np.zeros((n_events, system.n_states))
    x, rec1 = plan.run(system.make_rhs(pulses=pulses), x, dt, n_push * k, record_every=k, observe=observe)
    _, rec2 = plan.run(system.make_rhs(), x, dt, (n_samples - 1 - n_push) * k, t0=n_push / fs,
                       record_every=k, observe=observe)
    rec = np.concatenate([rec1[:-1], rec2])
    _check_finite(rec, "free-decay")
    data = _channels(rec[:, :, :4], sprung_sensor_offset_m)  # (n_samples, n_events, 4)
    events = []
    xrng = _extra_rng(seed)
    circ = rec[:, :, 6:8] if rec.shape[2] > 4 else None
    for i in range(n_events):
        acc = _add_noise(data[:, i, :], std, rng)
        acc = _with_extras(acc, np.zeros(n_samples), None if circ is None else circ[:, i],
                           extra, setup.mean_pressure, xrng)
        events.append(Event(acceleration=acc, impulse_side=sides[i], impulse_time_s=float(t0 + durs[i] / 2),
                            name=f"{i:03d}"))
    root = _root(cfg, setup, "free-decay", fs, sprung_sensor_offset_m,
                 f"virtual-rig free decay: {n_events} pushes, mass config {mass_config}, {setup.arrangement}",
                 extra)
    rec_out = Recording(**root, events=events)
    truth = _truth("free-decay", seed, cfg, setup, system, std, dt, plan,
                   rec[:, :, 4:6] if rec.shape[2] > 4 else None,
                   mount_loss_reference_hz=ref_hz, event_duration_s=n_samples / fs, decay_rate_per_s=sigma,
                   extra_channels_noise_std={c: EXTRA_NOISE[c] for c in extra},
                   events=[{"name": e.name, "side": s, "peak_force_N": float(p), "duration_s": float(d),
                            "start_s": t0, "impulse_Ns": float(2.0 * p * d / math.pi), "direction": "down"}
                           for e, s, p, d in zip(events, sides, peaks, durs, strict=True)])
    return rec_out, truth


# --- stepped sine -----------------------------------------------------------------------------------


def _observer(system: RigSystem, drive: Callable[[float], np.ndarray]):
    """Records [ÿ_wl, ÿ_wr, ÿ_v, θ̈, y_drive (, p_gas − p_m for A, B, Δp_J for A, B)] per run."""
    def observe(t, x, dx):
        u = drive(t)
        gas = system.gas_pressure(x, u)
        acc = system.accelerations(dx, u)
        parts = [acc, u[:, :1]] + ([] if gas is None else [gas, system.circuit_pressure(x, u)])
        return np.concatenate(parts, axis=1)

    return observe



def ramped_sine_drive(amplitude: float, omega: np.ndarray,
                      t_ramp: np.ndarray) -> Callable[[float], np.ndarray]:
    """u(t) = [y, ẏ, ÿ] (steps, 3) of y = X r(t/T_r) sin ωt with the quintic ramp r; last value cached."""
    X = float(amplitude)
    cache: dict = {}

    def u(t: float) -> np.ndarray:
        if cache.get("t") == t:
            return cache["u"]
        r, rd, rdd = _ramp(t / t_ramp)
        out = ramped_sine(X, omega, t, r, rd / t_ramp, rdd / t_ramp**2)
        cache["t"], cache["u"] = t, out
        return out

    return u


def ramped_sine(X: float, omega: np.ndarray, t, r, rd, rdd) -> np.ndarray:
    """[y, ẏ, ÿ] (…, steps, 3) of y = X r(t) sin ωt, from the envelope r and its time derivatives ṙ, r̈
    (t, r, ṙ, r̈ scalars or arrays broadcasting against ω)."""
    s, c = np.sin(omega * t), np.cos(omega * t)
    out = np.empty(np.broadcast_shapes(s.shape, np.shape(r)) + (3,))
    out[..., 0] = X * r * s
    out[..., 1] = X * (rd * s + r * omega * c)
    out[..., 2] = X * (rdd * s + 2.0 * rd * omega * c - r * omega**2 * s)
    return out


def _sine_table(amplitude: float, omega: np.ndarray, t_ramp: np.ndarray, t_start: np.ndarray):
    """table(t (m,)) -> u (m, steps, 3): each step's ramped sine in its own time t − t_start (GridDrive)."""
    def table(t: np.ndarray) -> np.ndarray:
        tl = t[:, None] - t_start
        r, rd, rdd = _ramp(tl / t_ramp)
        return ramped_sine(amplitude, omega, tl, r, rd / t_ramp, rdd / t_ramp**2)

    return table


def stagger(n_need: np.ndarray, n_groups: int = STAGGER_GROUPS) -> np.ndarray:
    """Run length (samples) of each step: the steps sorted by their need `n_need`, cut into ≤ `n_groups`
    consecutive groups, each run as long as its longest step; the cut minimises Σ run lengths (the
    integrated step-samples), by dynamic programming over the sorted needs."""
    order = np.argsort(-n_need, kind="stable")
    v = n_need[order].astype(float)
    m, G = v.size, min(n_groups, v.size)
    best = np.full((G + 1, m + 1), np.inf)
    best[0, 0] = 0.0
    cut = np.zeros((G + 1, m + 1), dtype=int)
    for g in range(1, G + 1):
        for b in range(g, m + 1):
            a = np.arange(g - 1, b)
            c = best[g - 1, a] + v[a] * (b - a)
            cut[g, b] = a[np.argmin(c)]
            best[g, b] = c.min()
    out, b = np.empty(m, dtype=int), m
    for g in range(G, 0, -1):
        a = cut[g, b]
        out[order[a:b]] = n_need[order[a]]
        b = a
    return out


def _run_staggered(system: RigSystem, fs: float, omega: np.ndarray, cb: np.ndarray | None, amplitude: float,
                   t_ramp: np.ndarray, n_run: np.ndarray, n_keep: int) -> tuple[np.ndarray, list, list]:
    """Integrate every step from rest for its own `n_run` samples, all ending at sample N = max n_run.

    Steps start at samples N − n_run (a few distinct starts); between starts only the started steps are in
    the batch (one not started is at rest: zero state, zero drive), each segment with its own plan for its
    steps' highest drive frequency.  Returns the observer's records of the last `n_keep` samples (n_keep,
    steps, …) (zero for a step before its start), the plans and the segments' summaries."""
    N = int(n_run.max())
    start = N - n_run
    bounds = [*np.unique(start).tolist(), N]
    first = N - n_keep + 1  # first sample kept
    x, idx = np.zeros((0, system.n_states)), np.zeros(0, dtype=int)
    out, plans, segs, known = None, [], [], {}
    for s, e in zip(bounds[:-1], bounds[1:], strict=True):
        new = np.flatnonzero(start == s)
        idx = np.concatenate([idx, new])
        x = np.vstack([x, np.zeros((new.size, system.n_states))])
        cbi = None if cb is None else cb[idx]
        w = float(omega[idx].max())
        key = math.ceil(w / (fs * system.options.drive_phase_limit))  # ω enters a plan only through this
        plan = known.get(key) if cb is None else None  # (a per-run mount damping: its own step matrices)
        if plan is None:
            plan = known[key] = plan_steps(system, fs, w, cbi)
        k = plan.substeps
        dt = 1.0 / (fs * k)
        drive = GridDrive(_sine_table(amplitude, omega[idx], t_ramp[idx], start[idx] / fs), s / fs, dt / 2.0)
        f = system.make_rhs(drive=drive, mount_damping_extra=cbi)
        r0 = max(first, s) - s  # the segment's first kept sample; its last (e) is the next segment's first
        last = e if e == N else e - 1
        obs = _observer(system, drive) if s + r0 <= last else None
        x, rec = plan.run(f, x, dt, (e - s) * k, t0=s / fs, record_every=k, record_start=r0 * k,
                          observe=obs)
        if rec is not None:
            if out is None:
                out = np.zeros((n_keep, omega.size, rec.shape[2]))
            n = last - s - r0 + 1
            out[s + r0 - first:s + r0 - first + n, idx] = rec[:n]
        plans.append((plan, dt))
        segs.append({"start_s": s / fs, "steps": int(idx.size), "method": plan.method, "substeps": k})
    return out, plans, segs


def simulate_stepped_sine(cfg: RigConfig, mass_config: int, arrangement: str | None = None,
                          mean_pressure: float | None = None, seed: int = 0, fs: float = 500.0,
                          amplitude: float = 2.6e-3, f_start: float = 0.5, f_stop: float = 20.0,
                          f_step: float = 0.25, noise_std: float | Mapping[str, float] = 0.02, *,
                          frequencies_hz: ArrayLike | None = None, effects: dict | None = None,
                          dampers_installed: bool = True,
                          sprung_sensor_offset_m: float = 0.6, ramp_cycles: float = 3.0,
                          settle_tol: float = 1e-4, min_record_s: float = 3.0, min_cycles: float = 10.0,
                          options: RigOptions | None = None, extra_channels: tuple[str, ...] = (),
                          pressure_source: str = "--pressure", stagger_groups: int = STAGGER_GROUPS,
                          laws: dict[str, RigLaw] | None = None) -> tuple[Recording, dict]:
    """Stepped-sine recording: left wheel driven at X = `amplitude` over f_start…f_stop in f_step
    (or `frequencies_hz`), the steps integrated as one staggered batch in ≤ `stagger_groups` start times
    (1: every step as long as the longest); `extra_channels` recorded too (version 2); `laws` as in
    `simulate_free_decay`.  Returns (recording, truth)."""
    opts = options or RigOptions()
    extra = check_extra_channels(extra_channels)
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
    if stagger_groups < 1:
        raise InputError("stagger_groups", f"need at least one start time, got {stagger_groups}")
    setup = resolve_setup(cfg, mass_config, arrangement, mean_pressure, effects, dampers_installed, opts,
                          pressure_source, laws)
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
    n_need = np.ceil((t_ramp + t_rec) * fs + settle * fs).astype(int)
    n_run = stagger(n_need, int(stagger_groups))
    rec, plans, segments = _run_staggered(system, fs, omega, cb, amplitude, t_ramp, n_run, int(n_rec.max()))
    plan, dt = plans[-1]  # the last segment holds every step
    _check_finite(rec, "stepped-sine")
    data = _channels(rec[:, :, :4], sprung_sensor_offset_m)  # (n_kept, steps, 4)
    gas_all, circ = (rec[:, :, 5:7], rec[:, :, 7:9]) if rec.shape[2] > 5 else (None, None)
    steps = []
    xrng = _extra_rng(seed)
    for i, fr in enumerate(freqs):
        keep = slice(data.shape[0] - n_rec[i], None)
        acc = _add_noise(data[keep, i, :], std, rng)
        acc = _with_extras(acc, rec[keep, i, 4], None if circ is None else circ[keep, i], extra,
                           setup.mean_pressure, xrng)
        steps.append(Step(acceleration=acc, frequency_hz=float(fr), amplitude_m=float(amplitude),
                          name=f"{i:03d}"))
    root = _root(cfg, setup, "stepped-sine", fs, sprung_sensor_offset_m,
                 f"virtual-rig stepped sine: left wheel ±{amplitude * 1e3:g} mm, {freqs.size} steps "
                 f"{freqs.min():g}–{freqs.max():g} Hz, mass config {mass_config}, {setup.arrangement}",
                 extra)
    truth = _truth("stepped-sine", seed, cfg, setup, system, std, dt, plan, gas_all,
                   extra_channels_noise_std={c: EXTRA_NOISE[c] for c in extra},
                   amplitude_m=float(amplitude), frequencies_Hz=freqs.tolist(), ramp_cycles=ramp_cycles,
                   settle_s=settle, settle_tol=settle_tol, decay_rate_per_s=sigma,
                   record_s=(n_rec / fs).tolist(), run_length_s=int(n_run.max()) / fs,
                   step_run_s=(n_run / fs).tolist(), segments=segments,
                   mount_loss_reference_hz=None if per_step_loss else omega_ref / (2 * math.pi))
    return Recording(**root, steps=steps), truth


# --- broadband ---------------------------------------------------------------------------------------

CHIRP_EXTEND = (1.2, 1.1)  # the sweep runs from f_lo/1.2 to 1.1·f_hi, so the band's edges get full drive


def _ramp(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic ramp r(τ) = τ³(10 − 15τ + 6τ²) on [0, 1] (clipped) and its first two τ-derivatives."""
    tau = np.clip(tau, 0.0, 1.0)
    return (tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau)), 30.0 * tau**2 * (1.0 - tau) ** 2,
            60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau))


def _taper(t: np.ndarray, duration: float, t_in: float, t_out: float) -> np.ndarray:
    """w, ẇ, ẅ (3, n) of the taper r(t/t_in)·r((T − t)/t_out): 0 at both ends with two derivatives."""
    a, ad, add = _ramp(t / t_in)
    b, bd, bdd = _ramp((duration - t) / t_out)
    ad, add, bd, bdd = ad / t_in, add / t_in**2, -bd / t_out, bdd / t_out**2
    return np.stack([a * b, ad * b + a * bd, add * b + 2.0 * ad * bd + a * bdd])


def _apply_taper(y: np.ndarray, w: np.ndarray) -> np.ndarray:
    """[y, ẏ, ÿ] (3, n) of w·y0 from y0's (3, n) and the taper's (3, n)."""
    return np.stack([w[0] * y[0], w[0] * y[1] + w[1] * y[0], w[0] * y[2] + 2.0 * w[1] * y[1] + w[2] * y[0]])


def random_drive(t: np.ndarray, band_hz: tuple[float, float], rms: float,
                 rng: np.random.Generator) -> np.ndarray:
    """Band-limited Gaussian displacement [y, ẏ, ÿ] (3, n) on the uniform grid `t` (before the taper).

    FFT synthesis: coefficients Y_k ~ CN(0, 1) for f_k in [f_lo, f_hi] (f_k = k/(n h)), 0 elsewhere;
    y = irfft(Y), ẏ = irfft(jω Y), ÿ = irfft(−ω² Y), scaled so that RMS(y) = `rms`."""
    n, h = t.size, float(t[1] - t[0])
    f = np.fft.rfftfreq(n, h)
    band = (f >= band_hz[0]) & (f <= band_hz[1])
    Y = np.zeros(f.size, complex)
    Y[band] = rng.standard_normal(band.sum()) + 1j * rng.standard_normal(band.sum())
    w = 2.0 * np.pi * f
    y = np.stack([np.fft.irfft(Y, n), np.fft.irfft(1j * w * Y, n), np.fft.irfft(-(w**2) * Y, n)])
    return y * (rms / np.sqrt(np.mean(y[0] ** 2)))


def chirp_drive(t: np.ndarray, f0: float, f1: float, duration: float, peak: float,
                sweep: str = "log") -> np.ndarray:
    """Swept sine y = X sin φ(t) [y, ẏ, ÿ] (3, n), φ̇ = 2π f(t) from f0 to f1 over `duration`:
    log f = f0 r^(t/T), r = f1/f0, φ = 2π f0 T (r^(t/T) − 1)/ln r; linear f = f0 + (f1 − f0) t/T."""
    T = duration
    if sweep == "log":
        lr = math.log(f1 / f0)
        fr = f0 * np.exp(lr * t / T)
        phi, fdot = 2.0 * np.pi * f0 * T * (np.exp(lr * t / T) - 1.0) / lr, fr * lr / T
    else:
        fr = f0 + (f1 - f0) * t / T
        phi, fdot = 2.0 * np.pi * (f0 * t + 0.5 * (f1 - f0) * t**2 / T), np.full_like(t, (f1 - f0) / T)
    pd, pdd = 2.0 * np.pi * fr, 2.0 * np.pi * fdot
    s, c = np.sin(phi), np.cos(phi)
    return peak * np.stack([s, c * pd, -s * pd**2 + c * pdd])


def simulate_broadband(cfg: RigConfig, mass_config: int, arrangement: str | None = None,
                       mean_pressure: float | None = None, seed: int = 0, fs: float = 200.0,
                       excitation: str = "random", band_hz: tuple[float, float] = (0.5, 20.0),
                       amplitude: float = 2.6e-3, duration_s: float = 30.0, n_runs: int = 4,
                       noise_std: float | Mapping[str, float] = 0.02, *, sweep: str = "log",
                       effects: dict | None = None, dampers_installed: bool = True,
                       sprung_sensor_offset_m: float = 0.6, extra_channels: tuple[str, ...] = (),
                       options: RigOptions | None = None,
                       pressure_source: str = "--pressure") -> tuple[Recording, dict]:
    """Broadband recording (format version 2): `n_runs` runs of `duration_s`, the left wheel driven by a
    tapered random (RMS `amplitude`) or chirp (peak `amplitude`) displacement over `band_hz`, integrated as
    one batch from rest.  Channels: the four accelerometers, `drive`, then any other `extra_channels`.
    Returns (recording, truth)."""
    opts = options or RigOptions()
    extra = tuple(dict.fromkeys(("drive", *check_extra_channels(extra_channels))))
    lo, hi = (float(b) for b in band_hz)
    if excitation not in ("random", "chirp"):
        raise InputError("--excitation", f"{excitation!r}: expected random or chirp")
    if sweep not in ("log", "linear"):
        raise InputError("--sweep", f"{sweep!r}: expected log or linear")
    if not (0 < lo < hi and CHIRP_EXTEND[1] * hi < fs / 2):
        raise InputError("--band", f"need 0 < low < high < {fs / 2 / CHIRP_EXTEND[1]:.4g} Hz "
                         f"(Nyquist/{CHIRP_EXTEND[1]:g}), got {lo:g}–{hi:g} Hz")
    if not amplitude > 0:
        raise InputError("--amplitude", f"amplitude must be positive, got {amplitude:g}")
    if n_runs < 1:
        raise InputError("--runs", f"need at least one run, got {n_runs}")
    t_in, t_out = (2.0 / lo, 2.0 / lo) if excitation == "random" else (CHIRP_EXTEND[0] / lo, 10.0 / hi)
    if duration_s < 2.0 * (t_in + t_out):
        raise InputError("--duration", f"{duration_s:g} s is too short for a {lo:g} Hz band edge "
                         f"(at least {2.0 * (t_in + t_out):.3g} s)")
    setup = resolve_setup(cfg, mass_config, arrangement, mean_pressure, effects, dampers_installed, opts,
                          pressure_source)
    omega_ref = 2.0 * math.pi * (opts.mount_loss_reference_hz or 3.0)
    system = build_system(setup, opts, prescribe_left_wheel=True, mount_loss_omega=omega_ref)
    std = _noise_std(noise_std)
    rng = np.random.default_rng(seed)
    f0, f1 = lo / CHIRP_EXTEND[0], hi * CHIRP_EXTEND[1]
    plan = plan_steps(system, fs, 2.0 * math.pi * f1)
    k = plan.substeps
    dt = 1.0 / (fs * k)
    n_samples = int(round(duration_s * fs))
    n_steps = (n_samples - 1) * k
    h = dt / 2.0  # RK4 and ETDRK4 evaluate the drive at t, t + dt/2, t + dt: all on this grid
    t = np.arange(2 * n_steps + 1) * h
    w = _taper(t, t[-1], t_in, t_out)
    drive_rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2,)))
    if excitation == "random":
        tables = [random_drive(t, (lo, hi), amplitude, drive_rng) for _ in range(n_runs)]
    else:
        tables = [chirp_drive(t, f0, f1, float(t[-1]), amplitude, sweep)] * n_runs
    U = np.stack([_apply_taper(y, w).T for y in tables], axis=1)  # (n_grid, runs, 3)

    def drive(tt: float) -> np.ndarray:
        return U[int(round(tt / h))]

    f = system.make_rhs(drive=drive)
    _, rec = plan.run(f, np.zeros((n_runs, system.n_states)), dt, n_steps, record_every=k,
                      observe=_observer(system, drive))
    _check_finite(rec, "broadband")
    data = _channels(rec[:, :, :4], sprung_sensor_offset_m)
    gas_all, circ = (rec[:, :, 5:7], rec[:, :, 7:9]) if rec.shape[2] > 5 else (None, None)
    xrng = _extra_rng(seed)
    runs = []
    for i in range(n_runs):
        acc = _add_noise(data[:, i, :], std, rng)
        acc = _with_extras(acc, rec[:, i, 4], None if circ is None else circ[:, i], extra,
                           setup.mean_pressure, xrng)
        runs.append(Run(acceleration=acc, excitation=excitation, band_hz=(lo, hi),
                        amplitude_m=float(amplitude), name=f"{i:03d}"))
    what = f"RMS {amplitude * 1e3:g} mm" if excitation == "random" else f"peak {amplitude * 1e3:g} mm"
    root = _root(cfg, setup, "broadband", fs, sprung_sensor_offset_m,
                 f"virtual-rig broadband: left wheel {excitation} {lo:g}–{hi:g} Hz, {what}, {n_runs} runs of "
                 f"{n_samples / fs:g} s, mass config {mass_config}, {setup.arrangement}", extra)
    truth = _truth("broadband", seed, cfg, setup, system, std, dt, plan, gas_all,
                   excitation=excitation, band_Hz=[lo, hi], amplitude_m=float(amplitude), n_runs=n_runs,
                   run_s=n_samples / fs, sweep=sweep if excitation == "chirp" else None,
                   sweep_Hz=[f0, f1] if excitation == "chirp" else None, taper_s=[t_in, t_out],
                   drive_rms_m=[float(np.sqrt(np.mean(rec[:, i, 4] ** 2))) for i in range(n_runs)],
                   extra_channels_noise_std={c: EXTRA_NOISE[c] for c in extra},
                   mount_loss_reference_hz=omega_ref / (2 * math.pi))
    return Recording(**root, runs=runs), truth
