r"""The paper's two experiments on the virtual rig (free decay, stepped sine), producing `Recording` objects
and their ground truth.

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

The broadband experiment is `hiscli.rig.broadband`; what every experiment records (channels, noise, extra
channels, truth) is `hiscli.rig.channels`, the settings they share `hiscli.rig.settings`.

Every experiment resolves its setup through `resolve_setup` (`hiscli.config.setup.resolve_setup_si`, shared
with the model); `pressure_source` names the option or file that gave the mean pressure, should it be at or
below the accumulator precharge.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from hiscli.config.schema import RigConfig
from hiscli.errors import InputError
from hiscli.io.types import Event, Recording, Step
from hiscli.rig.broadband import simulate_broadband as simulate_broadband  # the broadband experiment
from hiscli.rig.channels import (
    EXTRA_NOISE,
    _channels,
    _check_finite,
    _noise_std,
    _observer,
    _ramp,
    _recorded,
    _root,
    _truth,
    check_extra_channels,
)
from hiscli.rig.equations import RigOptions, RigSystem, Setup, build_system, resolve_setup
from hiscli.rig.integrate import GridDrive
from hiscli.rig.settings import STAGGER_GROUPS, Pushes, RigRun, SineSteps, settings_from
from hiscli.rig.stepping import StepPlan, plan_steps

if TYPE_CHECKING:
    from collections.abc import Callable

FREE_DECAY_MOUNT_LOSS_REFERENCE_HZ = 3.0  # ω_ref/2π of a mount loss factor in free decay (body modes)
MAX_SETTLE_S = 60.0  # cap on the stepped-sine settle time (reached only by undamped setups)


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


# --- free decay -------------------------------------------------------------------------------------


def simulate_free_decay(cfg: RigConfig, mass_config: int, arrangement: str | None = None,
                        mean_pressure: float | None = None, *, run: RigRun | None = None,
                        pushes: Pushes | None = None, **kw) -> tuple[Recording, dict]:
    """Free-decay recording: the `pushes` (first half left, then right), integrated as one batch.

    `run`: the settings every experiment shares (seed, fs, noise, effects, laws, extra channels, ...);
    keywords set the fields of either (`settings_from`).  Extra channels make format version 2; laws
    outside the effects library are named in the truth.  Returns (recording, truth).
    """
    run, pushes = settings_from(run or RigRun(), pushes or Pushes(), kw)
    opts = run.options or RigOptions()
    extra = check_extra_channels(run.extra_channels)
    n_events, fs = pushes.n_events, run.fs
    if n_events < 1:
        raise InputError("--events", f"need at least one event, got {n_events}")
    setup = resolve_setup(cfg, mass_config, arrangement, mean_pressure, run.effects, run.dampers_installed,
                          opts, run.pressure_source, run.laws)
    ref_hz = opts.mount_loss_reference_hz or FREE_DECAY_MOUNT_LOSS_REFERENCE_HZ
    omega_ref = 2.0 * math.pi * ref_hz
    system = build_system(setup, opts, mount_loss_omega=omega_ref)
    std = _noise_std(run.noise_std)
    rng = np.random.default_rng(run.seed)
    peaks, durs = _draw_pushes(pushes, rng)
    sides = ["left"] * (n_events // 2) + ["right"] * (n_events - n_events // 2)
    sigma = _settle_rate(setup, opts, False, omega_ref)
    duration_s = pushes.event_duration(durs, sigma)
    plan = plan_steps(system, fs, math.pi / durs.min())
    dt = 1.0 / (fs * plan.substeps)
    n_samples = int(round(duration_s * fs))
    t0 = pushes.pre_trigger_s
    b = setup.half_track
    amp = -peaks[:, None] * np.array([[0.0, 0.0, 1.0, b if s == "left" else -b] for s in sides])  # downward
    rec = _integrate_pushes(system, plan, fs, n_samples, t0, durs, amp)
    data = _channels(rec[:, :, :4], run.sprung_sensor_offset_m)  # (n_samples, n_events, 4)
    circ = rec[:, :, 6:8] if rec.shape[2] > 4 else None
    accs = _recorded(data, None, circ, std, rng, extra, setup.mean_pressure, run.seed)
    events = [Event(acceleration=acc, impulse_side=sides[i], impulse_time_s=float(t0 + durs[i] / 2),
                    name=f"{i:03d}") for i, acc in enumerate(accs)]
    root = _root(cfg, setup, "free-decay", fs, run.sprung_sensor_offset_m,
                 f"virtual-rig free decay: {n_events} pushes, mass config {mass_config}, {setup.arrangement}",
                 extra)
    truth = _truth("free-decay", run.seed, cfg, setup, system, std, dt, plan,
                   rec[:, :, 4:6] if rec.shape[2] > 4 else None,
                   mount_loss_reference_hz=ref_hz, event_duration_s=n_samples / fs, decay_rate_per_s=sigma,
                   extra_channels_noise_std={c: EXTRA_NOISE[c] for c in extra},
                   events=[{"name": e.name, "side": s, "peak_force_N": float(p), "duration_s": float(d),
                            "start_s": t0, "impulse_Ns": float(2.0 * p * d / math.pi), "direction": "down"}
                           for e, s, p, d in zip(events, sides, peaks, durs, strict=True)])
    return Recording(**root, events=events), truth


def _draw_pushes(pushes: Pushes, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Peak forces (N) and durations (s) of the pushes: drawn from the ranges (always, so the noise that
    follows does not depend on it), then replaced by the given values, if any."""
    n = pushes.n_events
    peaks = rng.uniform(*pushes.peak_range_N, n)
    durs = rng.uniform(*pushes.duration_range_s, n)
    if pushes.impulse_peaks_N is not None:
        peaks = np.broadcast_to(np.asarray(pushes.impulse_peaks_N, dtype=float), (n,)).copy()
    if pushes.impulse_durations_s is not None:
        durs = np.broadcast_to(np.asarray(pushes.impulse_durations_s, dtype=float), (n,)).copy()
    if np.any(durs <= 0) or np.any(peaks < 0):
        raise InputError("--impulse", "impulse durations must be positive and strengths not negative")
    return peaks, durs


def _integrate_pushes(system: RigSystem, plan: StepPlan, fs: float, n_samples: int, t0: float,
                      durs: np.ndarray, amp: np.ndarray) -> np.ndarray:
    """Every event from rest, pushed by F(t) = sin(π (t − t0)/T_i) · amp_i (generalised forces (events, 4))
    for 0 ≤ t − t0 ≤ T_i; records [ÿ_wl, ÿ_wr, ÿ_v, θ̈ (, p_gas − p_m for A, B, Δp_J for A, B)] (n_samples,
    events, …).  Two segments: the pushes, then from the first sample after the last push ends without
    them (exactly 0)."""
    k = plan.substeps
    dt = 1.0 / (fs * k)

    def pulses(t: float) -> np.ndarray:
        ph = (t - t0) / durs
        w = np.where((ph >= 0.0) & (ph <= 1.0), np.sin(np.pi * np.clip(ph, 0.0, 1.0)), 0.0)
        return w[:, None] * amp

    def observe(t, x, dx):
        gas = system.gas_pressure(x, None)
        acc = system.accelerations(dx, None)
        return acc if gas is None else np.concatenate([acc, gas, system.circuit_pressure(x, None)], axis=1)

    n_push = min(n_samples - 1, int(math.ceil((t0 + durs.max()) * fs)))
    x = np.zeros((len(durs), system.n_states))
    x, rec1 = plan.run(system.make_rhs(pulses=pulses), x, dt, n_push * k, record_every=k, observe=observe)
    _, rec2 = plan.run(system.make_rhs(), x, dt, (n_samples - 1 - n_push) * k, t0=n_push / fs,
                       record_every=k, observe=observe)
    rec = np.concatenate([rec1[:-1], rec2])
    _check_finite(rec, "free-decay")
    return rec


# --- stepped sine -----------------------------------------------------------------------------------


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
                   t_ramp: np.ndarray, n_run: np.ndarray, n_keep: int,
                   inputs: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None
                   ) -> tuple[np.ndarray, list, list]:
    """Integrate every step from rest for its own `n_run` samples, all ending at sample N = max n_run.

    Steps start at samples N − n_run (a few distinct starts); between starts only the started steps are in
    the batch (one not started is at rest: zero state, zero drive), each segment with its own plan for its
    steps' highest drive frequency.  Returns the observer's records of the last `n_keep` samples (n_keep,
    steps, …) (zero for a step before its start), the plans and the segments' summaries.  `inputs(u, idx)`
    maps the steps' ramped sines u = [y, ẏ, ÿ] (m, len(idx), 3) to the system's inputs (None: u itself;
    the four-post rig's drive patterns, `hiscli.rig.post`)."""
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
        table = _sine_table(amplitude, omega[idx], t_ramp[idx], start[idx] / fs)
        if inputs is not None:
            table = _mapped(table, inputs, idx)
        drive = GridDrive(table, s / fs, dt / 2.0)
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


def _mapped(table, inputs, idx):
    return lambda t: inputs(table(t), idx)


def simulate_stepped_sine(cfg: RigConfig, mass_config: int, arrangement: str | None = None,
                          mean_pressure: float | None = None, *, run: RigRun | None = None,
                          steps: SineSteps | None = None, **kw) -> tuple[Recording, dict]:
    """Stepped-sine recording: the left wheel driven at X = `steps.amplitude` over the steps' frequencies,
    the steps integrated as one staggered batch in ≤ `steps.stagger_groups` start times (1: every step as
    long as the longest); `run` and keywords as in `simulate_free_decay`.  Returns (recording, truth)."""
    run, steps = settings_from(run or RigRun(), steps or SineSteps(), kw)
    opts = run.options or RigOptions()
    extra = check_extra_channels(run.extra_channels)
    fs, amplitude = run.fs, steps.amplitude
    freqs = _step_frequencies(steps, fs)
    setup = resolve_setup(cfg, mass_config, arrangement, mean_pressure, run.effects, run.dampers_installed,
                          opts, run.pressure_source, run.laws)
    omega = 2.0 * np.pi * freqs
    tm = setup.law.mount if setup.hydraulic else None  # (k, c, η)
    per_step_loss = tm is not None and tm[2] > 0 and opts.mount_loss_reference_hz is None
    omega_ref = None if per_step_loss else 2.0 * math.pi * (opts.mount_loss_reference_hz or 3.0)
    system = build_system(setup, opts, prescribe_left_wheel=True, mount_loss_omega=omega_ref)
    cb = tm[2] * tm[0] / omega if per_step_loss else None
    std = _noise_std(run.noise_std)
    rng = np.random.default_rng(run.seed)

    sigma = _settle_rate(setup, opts, True, omega_ref if omega_ref is not None else float(omega.min()))
    if per_step_loss:  # the least-damped step: the highest frequency has the smallest c_b
        sigma = min(sigma, _settle_rate(setup, opts, True, float(omega.max())))
    settle = min(MAX_SETTLE_S, math.log(1.0 / steps.settle_tol) / sigma) if sigma > 0 else MAX_SETTLE_S
    t_ramp = steps.ramp_cycles / freqs
    t_rec = np.maximum(steps.min_record_s, steps.min_cycles / freqs)
    n_rec = np.ceil(t_rec * fs).astype(int)
    n_need = np.ceil((t_ramp + t_rec) * fs + settle * fs).astype(int)
    n_run = stagger(n_need, int(steps.stagger_groups))
    rec, plans, segments = _run_staggered(system, fs, omega, cb, amplitude, t_ramp, n_run, int(n_rec.max()))
    plan, dt = plans[-1]  # the last segment holds every step
    _check_finite(rec, "stepped-sine")
    data = _channels(rec[:, :, :4], run.sprung_sensor_offset_m)  # (n_kept, steps, 4)
    gas_all, circ = (rec[:, :, 5:7], rec[:, :, 7:9]) if rec.shape[2] > 5 else (None, None)
    keeps = [slice(data.shape[0] - n, None) for n in n_rec]  # each step's record: its run's last samples
    accs = _recorded(data, rec[:, :, 4], circ, std, rng, extra, setup.mean_pressure, run.seed, keeps)
    out = [Step(acceleration=acc, frequency_hz=float(fr), amplitude_m=float(amplitude), name=f"{i:03d}")
           for i, (acc, fr) in enumerate(zip(accs, freqs, strict=True))]
    root = _root(cfg, setup, "stepped-sine", fs, run.sprung_sensor_offset_m,
                 f"virtual-rig stepped sine: left wheel ±{amplitude * 1e3:g} mm, {freqs.size} steps "
                 f"{freqs.min():g}–{freqs.max():g} Hz, mass config {mass_config}, {setup.arrangement}",
                 extra)
    truth = _truth("stepped-sine", run.seed, cfg, setup, system, std, dt, plan, gas_all,
                   extra_channels_noise_std={c: EXTRA_NOISE[c] for c in extra},
                   amplitude_m=float(amplitude), frequencies_Hz=freqs.tolist(), ramp_cycles=steps.ramp_cycles,
                   settle_s=settle, settle_tol=steps.settle_tol, decay_rate_per_s=sigma,
                   record_s=(n_rec / fs).tolist(), run_length_s=int(n_run.max()) / fs,
                   step_run_s=(n_run / fs).tolist(), segments=segments,
                   mount_loss_reference_hz=None if per_step_loss else omega_ref / (2 * math.pi))
    return Recording(**root, steps=out), truth


def _step_frequencies(steps: SineSteps, fs: float) -> np.ndarray:
    """The steps' frequencies (Hz): `frequencies_hz`, or f_start…f_stop in f_step; checked, with the
    amplitude and the number of start times."""
    f = steps.frequencies_hz
    if f is None:
        f0, f1, df = steps.f_start, steps.f_stop, steps.f_step
        if not (0 < f0 <= f1 and df > 0):
            raise InputError("--frequencies", f"need 0 < f_start ≤ f_stop and f_step > 0, got "
                             f"{f0:g}, {f1:g}, {df:g}")
        f = np.arange(f0, f1 + df / 2.0, df)
    freqs = np.atleast_1d(np.asarray(f, dtype=float))
    if np.any(freqs <= 0) or np.any(freqs >= fs / 2):
        raise InputError("--frequencies", f"frequencies must lie in (0, fs/2 = {fs / 2:g}) Hz")
    if not steps.amplitude > 0:
        raise InputError("--amplitude", f"amplitude must be positive, got {steps.amplitude:g}")
    if steps.stagger_groups < 1:
        raise InputError("stagger_groups", f"need at least one start time, got {steps.stagger_groups}")
    return freqs




