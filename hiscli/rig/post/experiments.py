r"""Experiments on the virtual four-post rig: free decays (a push at each station in turn) and stepped sines
(the posts moving as a drive pattern), each returning its recording (`hiscli.io.VehicleRecording`, format
version 3) and its truth.

Free decay: event i pushes the body down at station i's strut top (stations in the config's order, then
again from the first; `VEHICLE_PUSHES_PER_STATION` rounds by default), a half-sine force
F(t) = −P sin(π (t − t_0)/T) at the body point (generalised force −P P_i), T ~ U(0.05, 0.25) s and
P ~ U(0.46, 1.39) N/kg × m_body from the seed (`vehicle_pushes`: the half-car rig's 300–900 N on its
649 kg sprung mass, 4.7–14 % of its weight, per kg of body, so a heavier body is pushed as far; 560–1680 N
on fullcar-roll-his's 1210 kg); the posts stand still.  Four pushes at each station, as a lab repeats a
push to average its scatter: the heavily damped body modes of a full car (one cycle per decay) need them
for ω_n to 0.5 % at the rig's default noise (fullcar-roll-his at 12 bar, 0.02 m/s²: three per station
at 300–900 N, ω_n up to 1.0 % off, seeds 21–26; three at these forces, up to 0.55 %, seeds 21–30; four,
up to 0.46 %, seeds 21–40).  All events run as one batch (`hiscli.rig.experiments._integrate_pushes`),
each event `duration_s` long (None: pre-trigger + longest push + ln(1/decay_tol)/σ_min, within 6–30 s).

Stepped sine: ξ_i = g_i r(t), r = X ramp(t) sin ωt (the half-car rig's quintic ramp, settle and staggered
batch, `hiscli.rig.experiments._run_staggered`, reused as is: the drive enters through u = [r, ṙ, r̈]).

Channels: `body_<station>` = P_i c̈ (the body's vertical acceleration at the strut top), `wheel_<station>`,
`drive_<station>` = g_i r for every driven post (m), optionally `pressure_<circuit>` (gauge junction
pressure, Pa).  Noise: accelerometers white Gaussian of std `noise_std` from default_rng(seed) (after the
pushes), drive and pressure channels (1e-6 m, 100 Pa) from the seed's second stream, as the half-car rig.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

import hiscli
from hiscli.config.topology import VehicleConfig
from hiscli.errors import InputError
from hiscli.io.vehicle_format import VehicleEvent, VehicleRecording, VehicleRun, VehicleStep
from hiscli.rig.broadband import BROADBAND_FS, DriveGrid, _broadband_band
from hiscli.rig.channels import EXTRA_NOISE, _check_finite, _extra_rng
from hiscli.rig.experiments import (
    FREE_DECAY_MOUNT_LOSS_REFERENCE_HZ,
    MAX_SETTLE_S,
    _draw_pushes,
    _integrate_pushes,
    _run_staggered,
    _step_frequencies,
    stagger,
)
from hiscli.rig.physical import RigOptions
from hiscli.rig.post.equations import PostSystem, build_post_system, drive_inputs, with_drive
from hiscli.rig.post.setup import PostSetup, linear_setup, resolve_post_setup
from hiscli.rig.settings import (
    VEHICLE_PUSH_N_PER_KG,
    VEHICLE_PUSHES_PER_STATION,
    BroadbandDrive,
    Pushes,
    RigRun,
    SineSteps,
    settings_from,
)
from hiscli.rig.stepping import plan_steps


def _prepare(
    cfg: VehicleConfig, pressures, run: RigRun, ref_hz: float | None = None
) -> tuple[PostSetup, PostSystem, RigOptions, float | None]:
    """The setup, its system and options, and ω_ref of a mount loss factor η (rad/s: `ref_hz`, else the
    options', else 3 Hz; None when a stepped sine takes η k/ω per step, `ref_hz` = 0)."""
    opts = run.options or RigOptions()
    setup = resolve_post_setup(
        cfg, pressures, run.effects, opts, run.pressure_source, run.dampers_installed, run.laws
    )
    hz = opts.mount_loss_reference_hz or ref_hz
    omega_ref = None if hz == 0 else 2.0 * math.pi * (hz or FREE_DECAY_MOUNT_LOSS_REFERENCE_HZ)
    return setup, build_post_system(setup, opts, omega_ref), opts, omega_ref


def _pattern_gains(setup: PostSetup, pattern: dict[str, float]) -> np.ndarray:
    """The posts' gains (nstation,) of a pattern {station: gain}, checked."""
    unknown = sorted(set(pattern) - set(setup.stations))
    if unknown:
        raise InputError(
            "--drive", f"unknown station(s) {', '.join(unknown)} (stations: {', '.join(setup.stations)})"
        )
    g = np.array([float(pattern.get(s, 0.0)) for s in setup.stations])
    if not np.any(g != 0):
        raise InputError("--drive", "the drive pattern moves no post")
    return g


def settle_rate(setup: PostSetup, opts: RigOptions, mount_loss_omega: float | None = None) -> float:
    """σ_min (1/s): the slowest decay rate of the linearised rig without friction, valves at r k_v (a mount
    loss factor at `mount_loss_omega`)."""
    ev = np.linalg.eigvals(build_post_system(linear_setup(setup), opts, mount_loss_omega).jacobian())
    return float(np.min(-ev.real))


def _noise(run: RigRun, channels: list[str]) -> np.ndarray:
    ns = run.noise_std
    if isinstance(ns, dict):
        unknown = sorted(set(ns) - set(channels))
        if unknown:
            raise InputError("--noise", f"unknown channel(s) {unknown}")
        sig = np.array([float(ns.get(c, 0.02)) for c in channels])
    else:
        sig = np.full(len(channels), float(ns))
    if np.any(sig < 0) or not np.all(np.isfinite(sig)):
        raise InputError("--noise", "noise std must be finite and not negative")
    return sig


def _columns(
    setup: PostSetup,
    system: PostSystem,
    rec: np.ndarray,
    ref: np.ndarray | None,
    pattern: np.ndarray | None,
    pressures: bool,
    run: RigRun,
    rng: np.random.Generator | None = None,
) -> tuple[np.ndarray, list[str], list[str]]:
    """(n, runs, channels) data with noise, names and units from the records [c̈ (nd), (r), Δp_gas, p_J];
    the accelerometers' noise from `rng` (default: default_rng(seed))."""
    nd, st = len(setup.dof), setup.stations
    acc = rec[:, :, :nd]
    body = acc @ system.kin.P[:, :nd].T
    wheel = acc[:, :, setup.n_body :]
    names = [f"body_{s}" for s in st] + [f"wheel_{s}" for s in st]
    rng = np.random.default_rng(run.seed) if rng is None else rng
    cols = [body, wheel]
    sig = _noise(run, names)
    noisy = np.concatenate(cols, axis=2) + rng.standard_normal(body.shape[:2] + (len(names),)) * sig
    extras, xnames, xunits = [], [], []
    xrng = _extra_rng(run.seed)
    if pattern is not None:
        driven = np.flatnonzero(pattern != 0)
        d = ref[:, :, None] * pattern[driven]
        extras.append(d + EXTRA_NOISE["drive"] * xrng.standard_normal(d.shape))
        xnames += [f"drive_{st[i]}" for i in driven]
        xunits += ["m"] * driven.size
    if pressures and setup.circuits:
        nc = len(setup.circuits)
        pj = rec[:, :, -nc:] + np.array([c.mean_pressure for c in setup.circuits])
        extras.append(pj + EXTRA_NOISE["pressure_A"] * xrng.standard_normal(pj.shape))
        xnames += [f"pressure_{c.name}" for c in setup.circuits]
        xunits += ["Pa"] * nc
    data = np.concatenate([noisy, *extras], axis=2)
    return data, names + xnames, ["m/s^2"] * len(names) + xunits


def _recording(kind: str, setup: PostSetup, fs: float, names, units, description: str) -> VehicleRecording:
    """The recording's root (members added by the caller): one mean pressure if every circuit has it."""
    from datetime import UTC, datetime

    p = [float(c.mean_pressure) for c in setup.circuits]
    same = bool(p) and all(v == p[0] for v in p)
    return VehicleRecording(
        kind=kind,
        vehicle=setup.name,
        stations=list(setup.stations),
        dampers_installed=setup.dampers_installed,
        sample_rate_Hz=float(fs),
        channels=names,
        channel_units=units,
        mean_pressure_Pa=p[0] if same else (None if p else 0.0),
        circuit_pressures_Pa=None if same or not p else p,
        attrs={
            "synthetic": True,
            "rig": "virtual four-post rig",
            "description": description,
            "software": f"hiscli {hiscli.__version__}",
            "created": datetime.now(UTC).isoformat(timespec="seconds"),
        },
    )


def _truth(
    kind: str, run: RigRun, setup: PostSetup, system: PostSystem, plan, dt: float, gas, **extra
) -> dict:
    out = {
        "kind": kind,
        "seed": int(run.seed),
        "vehicle": setup.name,
        "synthetic": True,
        "software": f"hiscli {hiscli.__version__}",
        "effects": setup.as_dict()["effects"],
        "setup": setup.as_dict(),
        "options": system.options.as_dict(),
        "noise_std": run.noise_std if isinstance(run.noise_std, dict) else float(run.noise_std),
        "integrator": plan.record(dt),
        "mount_damping_Ns_per_m": system.mount_damping,
        **{k: v for k, v in system.info.items() if k == "mount_node_mass_added"},
        **extra,
    }
    if gas is not None and setup.circuits:
        lo = np.min(gas, axis=(0, 1)) + [c.mean_pressure for c in setup.circuits]
        out["gas_pressure_min_Pa"] = {c.name: float(v) for c, v in zip(setup.circuits, lo, strict=True)}
        out["diaphragm_bottomed"] = bool(
            any(v <= c.precharge for c, v in zip(setup.circuits, lo, strict=True))
        )
    return out


def vehicle_pushes(cfg: VehicleConfig) -> Pushes:
    """The default pushes of a vehicle (module docstring): `VEHICLE_PUSHES_PER_STATION` at each station,
    peak forces `VEHICLE_PUSH_N_PER_KG` × the body's mass."""
    m = float(cfg.body.mass)
    lo, hi = VEHICLE_PUSH_N_PER_KG
    return Pushes(n_events=VEHICLE_PUSHES_PER_STATION * len(cfg.stations), peak_range_N=(lo * m, hi * m))


def post_free_decay(cfg: VehicleConfig, pressures: dict[str, float] | None = None, *,
                    run: RigRun | None = None, pushes: Pushes | None = None, pressure_channels: bool = False,
                    **kw) -> tuple[VehicleRecording, dict]:
    """Free decays: a push at each station in turn (`pushes`, default `vehicle_pushes`)."""
    n_st = len(cfg.stations)
    run, pushes = settings_from(run or RigRun(), pushes or vehicle_pushes(cfg), kw)
    if pushes.n_events < 1:
        raise InputError("--events", f"need at least one event, got {pushes.n_events}")
    setup, system, opts, omega_ref = _prepare(cfg, pressures, run)
    fs = run.fs
    rng = np.random.default_rng(run.seed)
    peaks, durs = _draw_pushes(pushes, rng)
    where = [setup.stations[i % n_st] for i in range(pushes.n_events)]
    sigma = settle_rate(setup, opts, omega_ref)
    duration = pushes.event_duration(durs, sigma)
    plan = plan_steps(system, fs, math.pi / durs.min())
    dt = 1.0 / (fs * plan.substeps)
    n_samples = int(round(duration * fs))
    t0 = pushes.pre_trigger_s
    amp = -peaks[:, None] * system.kin.P[[setup.stations.index(s) for s in where], : len(setup.dof)]
    rec = _integrate_pushes(system, plan, fs, n_samples, t0, durs, amp)
    data, names, units = _columns(setup, system, rec, None, None, pressure_channels, run, rng)
    out = _recording("free-decay", setup, fs, names, units,
                     f"virtual four-post rig free decay: {pushes.n_events} pushes ({', '.join(where)})")
    out.events = [VehicleEvent(data[:, i], s, float(t0 + durs[i] / 2), name=f"{i:03d}")
                  for i, s in enumerate(where)]
    events = [{"name": m.name, "station": s, "peak_force_N": float(p), "duration_s": float(d), "start_s": t0,
               "impulse_Ns": float(2.0 * p * d / math.pi), "direction": "down"}
              for m, s, p, d in zip(out.events, where, peaks, durs, strict=True)]
    truth = _truth("free-decay", run, setup, system, plan, dt, _gas_records(setup, rec, False),
                   event_duration_s=n_samples / fs, decay_rate_per_s=sigma, events=events)
    return out, truth


def post_stepped_sine(
    cfg: VehicleConfig, pattern: dict[str, float], pressures: dict[str, float] | None = None, **kw
) -> tuple[VehicleRecording, dict]:
    """Stepped sine: the posts at g_i × X sin ωt (`pattern` station → gain), steps in one batch."""
    ((rec, truth),) = post_stepped_sines(cfg, [pattern], pressures, **kw)
    return rec, truth


def post_stepped_sines(cfg: VehicleConfig, patterns: list[dict[str, float]],
                       pressures: dict[str, float] | None = None, *, run: RigRun | None = None,
                       steps: SineSteps | None = None, pressure_channels: bool = False,
                       **kw) -> list[tuple[VehicleRecording, dict]]:
    """One sweep per drive pattern, all their steps integrated as one staggered batch; sweep p's noise
    from seed + p.  Returns [(recording, truth)] in the patterns' order."""
    run, steps = settings_from(run or RigRun(), steps or SineSteps(), kw)
    setup, system, opts, omega_ref = _prepare(cfg, pressures, run, ref_hz=0.0)  # a mount's η: per step
    g = np.array([_pattern_gains(setup, pt) for pt in patterns])
    system = with_drive(system, g)
    fs, X = run.fs, steps.amplitude
    freqs1 = _step_frequencies(steps, fs)
    nf, P = freqs1.size, len(patterns)
    freqs = np.tile(freqs1, P)
    omega = 2.0 * np.pi * freqs
    eta_k = setup.law.mount[2] * setup.law.mount[0] if setup.mounted and omega_ref is None else 0.0
    cb = eta_k / omega if eta_k > 0 else None  # c_b = η k/ω of each step (the half-car rig's)
    # the least-damped step: the highest frequency has the smallest c_b
    sigma = settle_rate(setup, opts, float(omega.max()) if omega_ref is None else omega_ref)
    settle = min(MAX_SETTLE_S, math.log(1.0 / steps.settle_tol) / sigma) if sigma > 0 else MAX_SETTLE_S
    t_ramp = steps.ramp_cycles / freqs
    n_rec = np.ceil(np.maximum(steps.min_record_s, steps.min_cycles / freqs) * fs).astype(int)
    n_run = stagger(np.ceil((t_ramp + n_rec / fs + settle) * fs).astype(int), int(steps.stagger_groups))
    rec, plans, segments = _run_staggered(system, fs, omega, cb, X, t_ramp, n_run, int(n_rec.max()),
                                          inputs=drive_inputs(np.repeat(np.arange(P), nf), P))
    _check_finite(rec, "stepped-sine")
    plan, dt = plans[-1]
    common = dict(amplitude_m=float(X), frequencies_Hz=freqs1.tolist(), settle_s=settle,
                  decay_rate_per_s=sigma, run_length_s=int(n_run.max()) / fs, segments=segments,
                  sweeps_in_batch=P)
    out = []
    for p in range(P):
        sl = slice(p * nf, (p + 1) * nf)
        rp = replace(run, seed=run.seed + p)
        r, drive = _sweep(setup, system, rec[:, sl], g[p], freqs1, n_rec[sl], X, fs, pressure_channels, rp)
        truth = _truth("stepped-sine", rp, setup, system, plan, dt, _gas_records(setup, rec[:, sl], True),
                       drive_pattern=drive, record_s=(n_rec[sl] / fs).tolist(),
                       step_run_s=(n_run[sl] / fs).tolist(), **common)
        out.append((r, truth))
    return out


def _gas_records(setup: PostSetup, rec: np.ndarray, driven: bool) -> np.ndarray | None:
    """The gas pressure perturbations (n, runs, ncircuit) among the records [c̈, (r), Δp_gas, p_J]."""
    nd, nc = len(setup.dof) + int(driven), len(setup.circuits)
    return rec[:, :, nd:nd + nc] if nc else None


def _sweep(setup: PostSetup, system: PostSystem, rec: np.ndarray, g: np.ndarray, freqs: np.ndarray,
           n_rec: np.ndarray, X: float, fs: float, pressure_channels: bool, run: RigRun):
    """One pattern's recording (its steps the last n_rec samples of their runs) and its drive pattern."""
    nd = len(setup.dof)
    data, names, units = _columns(setup, system, np.delete(rec, nd, axis=2), rec[:, :, nd], g,
                                  pressure_channels, run)
    drive = {s: float(v) for s, v in zip(setup.stations, g, strict=True) if v != 0}
    r = _recording("stepped-sine", setup, fs, names, units,
                   f"virtual four-post rig stepped sine: posts {drive} × ±{X * 1e3:g} mm, {freqs.size} steps "
                   f"{freqs.min():g}–{freqs.max():g} Hz")
    n_kept = data.shape[0]
    r.steps = [VehicleStep(data[n_kept - n:, i], float(f), float(X), dict(drive), name=f"{i:03d}")
               for i, (n, f) in enumerate(zip(n_rec, freqs, strict=True))]
    return r, drive


def post_broadband(cfg: VehicleConfig, pattern: dict[str, float], pressures: dict[str, float] | None = None,
                   *, run: RigRun | None = None, drive: BroadbandDrive | None = None,
                   pressure_channels: bool = False, **kw) -> tuple[VehicleRecording, dict]:
    """Broadband runs: the posts at g_i × r(t), r the half-car rig's tapered random (RMS `amplitude`) or
    chirp (peak) reference displacement over `band_hz` (`hiscli.rig.broadband.drive_table`), every run one
    batch from rest, sampled at `BROADBAND_FS` unless `fs` is given."""
    run, drive = settings_from(run or RigRun(fs=BROADBAND_FS), drive or BroadbandDrive(), kw)
    setup, system, _, _ = _prepare(cfg, pressures, run)
    g = _pattern_gains(setup, pattern)
    system = with_drive(system, g[None])
    fs = run.fs
    lo, hi, t_in, t_out = _broadband_band(drive, fs)
    grid = DriveGrid.plan_for(system, drive, run.seed, fs, (lo, hi, t_in, t_out))
    U = drive_inputs(np.zeros(drive.n_runs, dtype=int), 1)(grid.table, np.arange(drive.n_runs))
    rec = grid.integrate(system, U, drive.n_runs)
    n_samples = int(round(drive.duration_s * fs))
    nd = len(setup.dof)
    data, names, units = _columns(setup, system, np.delete(rec, nd, axis=2), rec[:, :, nd], g,
                                  pressure_channels, run)
    pat = {s: float(v) for s, v in zip(setup.stations, g, strict=True) if v != 0}
    what = f"{'RMS' if drive.excitation == 'random' else 'peak'} {drive.amplitude * 1e3:g} mm"
    out = _recording("broadband", setup, fs, names, units,
                     f"virtual four-post rig broadband: posts {pat}, {drive.excitation} {lo:g}–{hi:g} Hz, "
                     f"{what}, {drive.n_runs} runs of {n_samples / fs:g} s")
    out.runs = [VehicleRun(data[:, i], drive.excitation, (lo, hi), float(drive.amplitude), dict(pat),
                           name=f"{i:03d}") for i in range(drive.n_runs)]
    chirp = drive.excitation == "chirp"
    truth = _truth("broadband", run, setup, system, grid.plan, grid.dt, _gas_records(setup, rec, True),
                   drive_pattern=pat, excitation=drive.excitation, band_Hz=[lo, hi],
                   amplitude_m=float(drive.amplitude), n_runs=drive.n_runs, run_s=n_samples / fs,
                   sweep=drive.sweep if chirp else None, sweep_Hz=list(grid.sweep_hz) if chirp else None,
                   taper_s=[t_in, t_out])
    return out, truth
