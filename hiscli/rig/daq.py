r"""DAQ-like output of the virtual rig (`his simulate --daq csv|tdms|uff|mdf`): one continuous file per test,
as a rig's acquisition writes it, with a matching import map beside it.

Free decay: the events of `simulate_free_decay` (the same seed, so the same pushes, physics and noise),
laid end to end with idle time between them: U(2, 4) s of accelerometer noise before each push and 2 s
after the last.  The rig is at rest at the end of every event (the decay runs to 1e-4 of its start), so
the continuous record is exact.

Stepped sine: every step with its transitions, as the actuator runs it: from rest, a quintic ramp up over
`ramp_cycles` cycles, a dwell of settle + record time at full amplitude, a quintic ramp down and `gap_s`
at rest:  y_wl = X R(t) sin ωt,  R = r((t)/T_r) · (1 − r((t − t_e)/T_r)),  t_e = T_r + t_settle + t_rec,
r(τ) = τ³(10 − 15τ + 6τ²) (clipped to [0, 1]), with the exact ẏ and ÿ by the product rule.  The steps
are integrated as one batch from rest (the same equations, settle time, record length, substeps and
accelerometer noise as `simulate_stepped_sine` with the same seed: the steady record [t_e − t_rec, t_e]
of step i carries the noise that the direct recording's step i carries).  Noise outside those windows,
the idle noise and the LVDT noise come from SeedSequence(seed, spawn_key=(2,)).

DAQ units (`DAQ_CHANNELS`): a value v is written for the SI value x as v = x / (scale·c_unit) + offset +
drift·t, the inverse of the import map's scaling (hiscli.io.importmap), so `his import` with the map
written beside the file gives x back, offset and drift aside (removed per event/step by the importer).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from hiscli.config.schema import RigConfig
from hiscli.config.setup import SPRUNG_SENSOR_OFFSET_M
from hiscli.errors import InputError
from hiscli.io.types import CHANNELS
from hiscli.rig.equations import RigOptions, build_system, resolve_setup
from hiscli.rig.experiments import (
    EXTRA_NOISE,
    MAX_SETTLE_S,
    _channels,
    _noise_std,
    _ramp,
    _settle_rate,
    ramped_sine,
    simulate_free_decay,
)
from hiscli.rig.integrate import GridDrive
from hiscli.rig.stepping import plan_steps

FORMAT_SUFFIX = {"csv": ".csv", "tdms": ".tdms", "uff": ".uff", "mdf": ".mf4"}
G0 = 9.80665
LVDT_NOISE_M = 1e-6
# the header fields pyuff's dataset-58 writer needs beyond the data (spec data type 0: unknown, 17: time)
UFF58_HEADER = {"abscissa_spec_data_type": 17, "abscissa_len_unit_exp": 0, "abscissa_force_unit_exp": 0,
                "abscissa_temp_unit_exp": 0, "ordinate_spec_data_type": 0, "ordinate_len_unit_exp": 0,
                "ordinate_force_unit_exp": 0, "ordinate_temp_unit_exp": 0, "orddenom_spec_data_type": 0,
                "orddenom_len_unit_exp": 0, "orddenom_force_unit_exp": 0, "orddenom_temp_unit_exp": 0,
                "orddenom_axis_units_lab": "", "z_axis_spec_data_type": 0, "z_axis_len_unit_exp": 0,
                "z_axis_force_unit_exp": 0, "z_axis_temp_unit_exp": 0, "z_axis_axis_units_lab": "",
                "z_axis_value": 0.0, "id2": "", "id3": "", "id4": "", "id5": "", "load_case_id": 0,
                "ver_num": 0, "rsp_ent_name": "RIG", "ref_ent_name": "NONE"}


@dataclass(frozen=True)
class DaqChannel:
    """How the DAQ records one rig channel: its name, unit, scale (−1: mounted upside down), factor of
    the unit to SI (for V: sensitivity in V per SI unit, inverted), offset (DAQ units) and drift (per s)."""

    name: str
    unit: str
    to_si: float  # x_SI = scale · v · to_si
    scale: float
    offset: float
    drift_per_s: float
    sensitivity: str | None = None
    node: int = 0  # UFF node


DAQ_CHANNELS = {
    "sprung_left": DaqChannel("AI0 body L", "g", G0, 1.0, 0.004, 2e-5, node=1),
    "sprung_right": DaqChannel("AI1 body R", "g", G0, -1.0, -0.003, -1e-5, node=2),  # upside down
    "wheel_left": DaqChannel("AI2 wheel L", "m/s^2", 1.0, 1.0, 0.05, 1e-4, node=3),
    "wheel_right": DaqChannel("AI3 wheel R", "V", 1.0 / 0.0102, 1.0, 0.012, -2e-6,
                              sensitivity="10.2 mV/(m/s^2)", node=4),
    "drive": DaqChannel("LVDT", "mm", 1e-3, 1.0, 0.3, 1e-4, node=5),
    "pressure_A": DaqChannel("P circuit A", "bar", 1e5, 1.0, 0.0, 0.0, node=6),  # gauge, its mean kept
    "pressure_B": DaqChannel("P circuit B", "bar", 1e5, 1.0, 0.0, 0.0, node=7),
}
PRESSURES = ("pressure_A", "pressure_B")


def daq_name(rig: str, fmt: str) -> str:
    """The channel's name as the format stores it (MDF signal names carry no spaces)."""
    name = DAQ_CHANNELS[rig].name
    return name.replace(" ", "_") if fmt == "mdf" else name


# ------------------------------------------------------------------------------------------ free decay
def daq_free_decay(cfg: RigConfig, mass_config: int, *, seed: int = 0, fs: float = 500.0,
                   pressures: tuple[str, ...] = (), **kw):
    """(time s, {rig channel: SI values}, per-event truth, direct truth) of a continuous free-decay test;
    `pressures` (of PRESSURES): the circuits' gauge pressures too, the mean pressure plus the transducer
    noise in the idle time (the rig at rest), the rig's own in the events."""
    rec, truth = simulate_free_decay(cfg, mass_config, seed=seed, fs=fs, extra_channels=pressures, **kw)
    irng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2,)))
    prng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(3,)))  # the accelerations unchanged
    std = np.array([truth["noise_std"][c] for c in CHANNELS])
    p_std = np.array([truth["extra_channels_noise_std"][c] for c in pressures])

    def idle(n: int) -> np.ndarray:
        acc = irng.standard_normal((n, 4)) * std
        p = rec.mean_pressure_Pa + prng.standard_normal((n, len(pressures))) * p_std
        return np.column_stack([acc, p])

    pieces, events, t = [], [], 0
    for ev in rec.events:
        n_idle = int(round(irng.uniform(2.0, 4.0) * fs))
        pieces += [idle(n_idle), ev.acceleration]
        t += n_idle
        events.append({"name": ev.name, "start_s": t / fs, "end_s": (t + len(ev.acceleration)) / fs,
                       "impulse_s": t / fs + float(ev.impulse_time_s), "impulse_side": ev.impulse_side})
        t += len(ev.acceleration)
    pieces.append(idle(int(2 * fs)))
    data = np.concatenate(pieces)
    chans = dict(zip([*CHANNELS, *pressures], data.T, strict=True))
    return np.arange(len(data)) / fs, chans, events, truth, rec


# ---------------------------------------------------------------------------------------- stepped sine
def up_dwell_down(amplitude: float, omega: np.ndarray, t_ramp: np.ndarray, t_end: np.ndarray):
    """table(t (m,)) -> u (m, steps, 3): [y, ẏ, ÿ] of y = X R(t) sin ωt (module docstring), for
    `GridDrive`."""
    X = float(amplitude)

    def table(t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)[:, None]
        r1, d1, dd1 = _ramp(t / t_ramp)
        r2, d2, dd2 = _ramp((t - t_end) / t_ramp)
        R = r1 * (1.0 - r2)
        Rd = (d1 * (1.0 - r2) - r1 * d2) / t_ramp
        Rdd = (dd1 * (1.0 - r2) - 2.0 * d1 * d2 - r1 * dd2) / t_ramp**2
        return ramped_sine(X, omega, t, R, Rd, Rdd)

    return table


def daq_stepped_sine(cfg: RigConfig, mass_config: int, arrangement: str | None = None,
                     mean_pressure: float | None = None, *, seed: int = 0, fs: float = 500.0,
                     amplitude: float = 2.6e-3, frequencies_hz=None, f_start: float = 0.5,
                     f_stop: float = 20.0, f_step: float = 0.25,
                     noise_std: float | Mapping[str, float] = 0.02, effects: dict | None = None,
                     sprung_sensor_offset_m: float = SPRUNG_SENSOR_OFFSET_M, ramp_cycles: float = 3.0,
                     settle_tol: float = 1e-4,
                     min_record_s: float = 3.0, min_cycles: float = 10.0, gap_s: float = 1.0,
                     options: RigOptions | None = None, pressures: tuple[str, ...] = ()):
    """(time, {rig channel: SI values} with `drive`, per-step truth, truth) of a continuous stepped sine;
    `pressures` (of PRESSURES): the circuits' gauge pressures too (mean + the junction's perturbation +
    transducer noise, through ramps and gaps)."""
    opts = options or RigOptions()
    if frequencies_hz is None:
        frequencies_hz = np.arange(f_start, f_stop + f_step / 2.0, f_step)
    freqs = np.atleast_1d(np.asarray(frequencies_hz, dtype=float))
    if freqs.size == 0 or np.any(freqs <= 0) or np.any(freqs >= fs / 2):
        raise InputError("--frequencies", f"frequencies must lie in (0, fs/2 = {fs / 2:g}) Hz")
    setup = resolve_setup(cfg, mass_config, arrangement, mean_pressure, effects, True, opts)
    omega = 2.0 * np.pi * freqs
    tm = setup.effects.top_mount_compliance if setup.hydraulic else None
    per_step_loss = tm is not None and tm.loss_factor > 0 and opts.mount_loss_reference_hz is None
    omega_ref = None if per_step_loss else 2.0 * math.pi * (opts.mount_loss_reference_hz or 3.0)
    system = build_system(setup, opts, prescribe_left_wheel=True, mount_loss_omega=omega_ref)
    cb = tm.loss_factor * tm.stiffness / omega if per_step_loss else None
    std = _noise_std(noise_std)
    sig = np.array([std[c] for c in CHANNELS])
    rng = np.random.default_rng(seed)
    irng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2,)))
    sigma = _settle_rate(setup, opts, True, omega_ref if omega_ref is not None else float(omega.min()))
    if per_step_loss:
        sigma = min(sigma, _settle_rate(setup, opts, True, float(omega.max())))
    settle = min(MAX_SETTLE_S, math.log(1.0 / settle_tol) / sigma) if sigma > 0 else MAX_SETTLE_S
    t_ramp = ramp_cycles / freqs
    t_rec = np.maximum(min_record_s, min_cycles / freqs)
    n_rec = np.ceil(t_rec * fs).astype(int)
    n_end = np.ceil((t_ramp + settle + t_rec) * fs).astype(int)
    n_len = n_end + np.ceil(t_ramp * fs).astype(int) + int(round(gap_s * fs))
    plan = plan_steps(system, fs, float(omega.max()), cb)  # as simulate_stepped_sine steps
    k = plan.substeps
    dt = 1.0 / (fs * k)
    drive = GridDrive(up_dwell_down(amplitude, omega, t_ramp, n_end / fs), 0.0, dt / 2.0)
    f = system.make_rhs(drive=drive, mount_damping_extra=cb)

    def observe(t, x, dx):
        u = drive(t)
        circ = system.circuit_pressure(x, u) if pressures else None
        acc = system.accelerations(dx, u)
        return acc if circ is None else np.concatenate([acc, circ], axis=1)

    n_max = int(n_len.max())
    _, rec = plan.run(f, np.zeros((freqs.size, system.n_states)), dt, (n_max - 1) * k, record_every=k,
                      observe=observe)
    if not np.all(np.isfinite(rec)):
        raise InputError("simulate", "the stepped-sine integration diverged (non-finite state)")
    acc = _channels(rec[:, :, :4], sprung_sensor_offset_m)  # (n_max, steps, 4)
    data, drives, steps = _daq_steps(acc, freqs, (n_len, n_end, n_rec), t_ramp, sig, (rng, irng), amplitude,
                                     fs)
    chans = dict(zip(CHANNELS, data.T, strict=True))
    chans["drive"] = drives
    if pressures:
        chans.update(_daq_pressures(rec, n_len, pressures, seed, setup.mean_pressure))
    truth = {"kind": "stepped-sine", "seed": int(seed), "synthetic": True, "rig": cfg.name,
             "setup": setup.as_dict(), "effects": setup.effects.model_dump(mode="json", exclude_none=True),
             "noise_std": std, "lvdt_noise_m": LVDT_NOISE_M,
             "extra_channels_noise_std": {c: EXTRA_NOISE[c] for c in pressures},
             "amplitude_m": float(amplitude),
             "frequencies_Hz": freqs.tolist(), "ramp_cycles": ramp_cycles, "settle_s": settle,
             "settle_tol": settle_tol, "gap_s": gap_s, "decay_rate_per_s": sigma,
             "integrator": plan.record(dt),
             "valve_loss_coefficient": setup.valve_loss.tolist()}
    return np.arange(len(data)) / fs, chans, steps, truth


def _daq_steps(acc: np.ndarray, freqs: np.ndarray, lengths: tuple, t_ramp: np.ndarray, sig: np.ndarray,
               rngs: tuple, amplitude: float, fs: float) -> tuple[np.ndarray, np.ndarray, list[dict]]:
    """The steps laid end to end: the accelerometers (n, 4) with noise (`rngs`: the direct recording's
    stream on each steady record, the import's own elsewhere and on the LVDT), the drive (n,) and each
    step's times.  `lengths`: each step's samples in all, to the end of its plateau, and in its record."""
    n_len, n_end, n_rec = lengths
    rng, irng = rngs
    omega = 2.0 * np.pi * freqs
    tt = np.arange(int(n_len.max())) / fs
    pieces, drives, steps, t0 = [], [], [], 0
    for i, fr in enumerate(freqs):
        a = acc[: n_len[i], i, :].copy()
        lo, hi = n_end[i] - n_rec[i], n_end[i]
        a[lo:hi] += rng.standard_normal((n_rec[i], 4)) * sig  # the direct recording's noise of step i
        a[:lo] += irng.standard_normal((lo, 4)) * sig
        a[hi:] += irng.standard_normal((n_len[i] - hi, 4)) * sig
        one = slice(i, i + 1)  # step i's drive alone: y, the first column of its table
        y = up_dwell_down(amplitude, omega[one], t_ramp[one], n_end[one] / fs)(tt[: n_len[i]])[:, 0, 0]
        drives.append(y + LVDT_NOISE_M * irng.standard_normal(n_len[i]))
        pieces.append(a)
        steps.append({"name": f"{i:03d}", "frequency_Hz": float(fr), "start_s": t0 / fs,
                      "plateau_s": [(t0 + t_ramp[i] * fs) / fs, (t0 + n_end[i]) / fs],
                      "steady_record_s": [(t0 + lo) / fs, (t0 + hi) / fs], "end_s": (t0 + n_len[i]) / fs})
        t0 += int(n_len[i])
    return np.concatenate(pieces), np.concatenate(drives), steps


def _daq_pressures(rec: np.ndarray, n_len: np.ndarray, pressures: tuple[str, ...], seed: int,
                   mean_pressure: float) -> dict[str, np.ndarray]:
    """The circuits' gauge pressures laid end to end: mean + the junction's perturbation + transducer noise
    (from the seed's third stream)."""
    if rec.shape[2] < 6:
        raise InputError("--extra-channels", "a rig without hydraulics has no circuit pressures")
    prng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(3,)))
    out = {}
    for j, name in enumerate(PRESSURES):
        if name in pressures:
            p = np.concatenate([rec[: n_len[i], i, 4 + j] for i in range(len(n_len))])
            out[name] = mean_pressure + p + EXTRA_NOISE[name] * prng.standard_normal(p.size)
    return out


# ------------------------------------------------------------------------------------------ DAQ units
def to_daq(chans: dict[str, np.ndarray], t: np.ndarray) -> dict[str, np.ndarray]:
    """SI channels -> DAQ values v = x/(scale·to_si) + offset + drift·t."""
    out = {}
    for rig, x in chans.items():
        d = DAQ_CHANNELS[rig]
        out[rig] = x / (d.scale * d.to_si) + d.offset + d.drift_per_s * t
    return out


def import_map(fmt: str, kind: str, setup: dict, rigs: list[str], fs: float, amplitude: float | None) -> dict:
    """The import map (YAML mapping) matching what `write_daq` writes."""
    chans = {}
    for rig in rigs:
        d = DAQ_CHANNELS[rig]
        entry = {"from": daq_name(rig, fmt) + (f" [{d.unit}]" if fmt == "csv" else ""), "unit": d.unit}
        if d.scale != 1.0:
            entry["scale"] = d.scale
        if d.sensitivity:
            entry["sensitivity"] = d.sensitivity
        chans[rig] = entry
    src = {"format": fmt}
    if fmt == "csv":
        src["time_column"] = "Time [s]"
    if fmt == "tdms":
        src["group"] = "Rig"
    out_setup = {"kind": kind, "arrangement": setup["arrangement"],
                 "dampers_installed": bool(setup.get("dampers_installed", True)),
                 "mass_config": int(setup["mass_config"]),
                 "mean_pressure": f"{setup['mean_pressure_Pa'] / 1e5:.10g} bar",
                 "sprung_sensor_offset": f"{setup['sprung_sensor_offset_m']:.10g} m",
                 "synthetic": True}
    if amplitude is not None:
        out_setup["amplitude"] = f"{amplitude * 1e3:.10g} mm"
    return {"source": src, "channels": chans, "setup": out_setup}


def write_daq(fmt: str, path: Path, t: np.ndarray, values: dict[str, np.ndarray], fs: float) -> None:
    """Write the DAQ channels (rig name -> DAQ values) in `fmt` with that library's own writer."""
    if fmt == "csv":  # numpy's writer: the bytes pandas' to_csv(float_format="%.10g") writes, 2.5x faster
        names = ["Time [s]"] + [f"{DAQ_CHANNELS[rig].name} [{DAQ_CHANNELS[rig].unit}]" for rig in values]
        np.savetxt(path, np.column_stack([t, *values.values()]), fmt="%.10g", delimiter=",",
                   header=",".join(names), comments="")
    elif fmt == "tdms":
        from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

        with TdmsWriter(str(path)) as w:
            objs = [RootObject({"name": "virtual rig"}), GroupObject("Rig")]
            for rig, v in values.items():
                d = DAQ_CHANNELS[rig]
                objs.append(ChannelObject("Rig", d.name, np.asarray(v, float), properties={
                    "unit_string": d.unit, "wf_increment": 1.0 / fs, "wf_start_offset": 0.0}))
            w.write_segment(objs)
    elif fmt == "uff":
        import pyuff

        sets = []
        for rig, v in values.items():
            d = DAQ_CHANNELS[rig]
            sets.append(pyuff.prepare_58(func_type=1, id1=d.name, rsp_node=d.node, rsp_dir=3, ref_node=0,
                                         ref_dir=0, data=np.asarray(v, float), x=t, abscissa_spacing=1,
                                         abscissa_min=0.0, abscissa_inc=1.0 / fs,
                                         ordinate_axis_units_lab=d.unit, abscissa_axis_units_lab="s",
                                         ord_data_type=4, binary=0, **UFF58_HEADER))
        pyuff.UFF(str(path)).write_sets(sets, mode="overwrite")
    elif fmt == "mdf":
        from asammdf import MDF, Signal

        mdf = MDF(version="4.10")
        mdf.append([Signal(np.asarray(v, float), t, name=daq_name(rig, "mdf"), unit=DAQ_CHANNELS[rig].unit)
                    for rig, v in values.items()], comment="virtual rig")
        mdf.save(str(path), overwrite=True)
        mdf.close()
    else:
        raise InputError("--daq", f"unknown format {fmt!r}")


def dump_map(m: dict) -> str:
    return "# import map written by `his simulate --daq` (synthetic data)\n" + yaml.safe_dump(
        m, sort_keys=False, allow_unicode=True)


# ------------------------------------------------------------------------------- the test, written whole
def map_path(out: Path) -> Path:
    return out.with_name(out.stem + ".map.yaml")


def truth_path(out: Path) -> Path:
    """The `.truth.json` beside a recording or DAQ file (how it was made; no analysis reads it)."""
    stem = out.name[: -len(out.suffix)] if out.suffix else out.name
    return out.with_name(stem + ".truth.json")


def write_daq_test(fmt: str, out: Path, cfg: RigConfig, kind: str, mass_config: int, *, arrangement=None,
                   mean_pressure: float | None = None, effects: dict | None = None, seed: int = 0,
                   fs: float = 500.0, noise_std: float = 0.02, amplitude: float = 2.6e-3,
                   truth_extra: Mapping | None = None, pressures: tuple[str, ...] = ()) -> dict:
    """One test as a DAQ file `out` in format `fmt`, its import map and its truth (`truth_extra` added),
    all three or none (`his simulate --daq FMT`); `pressures`: circuit pressure channels
    (`pressure_A`, `pressure_B`), in bar as a transducer's DAQ channel; returns the truth."""
    import json
    import os

    from hiscli.output.provenance import jsonable

    fx = effects or {}
    if kind == "free-decay":
        t, chans, members, truth, rec = daq_free_decay(
            cfg, mass_config, seed=seed, fs=fs, arrangement=arrangement, mean_pressure=mean_pressure,
            noise_std=noise_std, effects=fx or None, pressures=pressures)
        setup = {"arrangement": rec.arrangement, "mass_config": rec.mass_config,
                 "mean_pressure_Pa": rec.mean_pressure_Pa,
                 "sprung_sensor_offset_m": rec.sprung_sensor_offset_m,
                 "dampers_installed": rec.dampers_installed}
        m = import_map(fmt, kind, setup, [*CHANNELS, *pressures], fs, None)
    elif kind == "stepped-sine":
        t, chans, members, truth = daq_stepped_sine(cfg, mass_config, arrangement, mean_pressure, seed=seed,
                                                    fs=fs, amplitude=amplitude, noise_std=noise_std,
                                                    effects=fx or None, pressures=pressures)
        resolved = truth["setup"]
        setup = {"arrangement": resolved["arrangement"], "mass_config": mass_config,
                 "mean_pressure_Pa": resolved["mean_pressure"],
                 "sprung_sensor_offset_m": SPRUNG_SENSOR_OFFSET_M,
                 "dampers_installed": resolved.get("dampers_installed", True)}
        m = import_map(fmt, kind, setup, [*CHANNELS, "drive", *pressures], fs, amplitude)
    else:
        raise InputError("--daq", f"writes free-decay and stepped-sine tests, not {kind}")
    values = to_daq(chans, t)
    truth = {**truth, "daq": {"format": fmt, "file": out.name, "sample_rate_Hz": fs,
                              "duration_s": len(t) / fs,
                              "channels": {rig: {"name": daq_name(rig, fmt), "unit": d.unit, "scale": d.scale,
                                                 "to_si": d.to_si, "offset": d.offset,
                                                 "drift_per_s": d.drift_per_s, "sensitivity": d.sensitivity}
                                           for rig, d in DAQ_CHANNELS.items() if rig in values},
                              "events" if kind == "free-decay" else "steps": members},
             **(truth_extra or {})}
    targets = (out, map_path(out), truth_path(out))
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = [x.with_name(f".{x.name}.tmp-{os.getpid()}{x.suffix}") for x in targets]
    try:
        write_daq(fmt, tmp[0], t, values, fs)
        tmp[1].write_text(dump_map(m), encoding="utf-8")
        tmp[2].write_text(json.dumps(jsonable(truth), indent=2) + "\n", encoding="utf-8")
        for a, b in zip(tmp, targets, strict=True):
            os.replace(a, b)
    finally:
        for a in tmp:
            a.unlink(missing_ok=True)
    return truth
