"""`his simulate`: recordings from the virtual rig (nonlinear time-domain simulation)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import click

from hiscli.cli.common import config_argument, echo, load, parse_pressure, set_option
from hiscli.config.setup import ARRANGEMENT_NAMES
from hiscli.effects.registry import effects as registered_effects
from hiscli.effects.registry import nearest
from hiscli.errors import InputError
from hiscli.io.recording import write_recording
from hiscli.output.provenance import jsonable, sha256_file
from hiscli.units import parse_quantity


def parse_effects(items) -> dict:
    """`name:param=value[,param=value]` (repeatable) -> {name: {param: value}}; values keep their units.
    Names are those of the effect registry (built-ins and plug-ins); the values are validated later."""
    out: dict = {}
    known = registered_effects()
    for item in items:
        name, sep, rest = item.partition(":")
        name = name.strip()
        if not name:
            raise InputError("--effect", f"{item!r}: expected name:param=value")
        if name not in known:
            raise InputError("--effect", f"unknown effect {name!r}{nearest(name)}")
        params = out.setdefault(name, {})
        for part in filter(None, (p.strip() for p in rest.split(","))) if sep else ():
            key, eq, value = part.partition("=")
            if not eq or not key.strip():
                raise InputError("--effect", f"{item!r}: expected name:param=value")
            params[key.strip()] = value.strip()
    return out


def _broadband_options(band: str, duration: str) -> tuple[tuple[float, float], float]:
    """--band "LOW,HIGH" (Hz, numbers or unit strings) and --duration (s)."""
    parts = [b.strip() for b in band.split(",")]
    try:
        if len(parts) != 2:
            raise ValueError(f"{band!r}: expected LOW,HIGH")
        lo, hi = (parse_quantity(b, "frequency") for b in parts)
    except ValueError as exc:
        raise InputError("--band", str(exc)) from None
    try:
        dur = parse_quantity(duration, "time")
    except ValueError as exc:
        raise InputError("--duration", str(exc)) from None
    if not dur > 0:
        raise InputError("--duration", "must be positive")
    return (lo, hi), dur


def effects_help() -> str:
    """The registered effects and their parameters, for --help."""
    return "; ".join(f"{n}: {', '.join(e.schema.model_fields)}" for n, e in registered_effects().items())


@click.command("simulate")
@config_argument
@click.option("--kind", type=click.Choice(["free-decay", "stepped-sine", "broadband"]), required=True,
              help="Experiment to run on the virtual rig.")
@click.option("--mass-config", "mass_config", type=int, required=True, help="Mass configuration number.")
@click.option("--arrangement", type=click.Choice(ARRANGEMENT_NAMES),
              default=None, help="HIS arrangement (default: the config's).")
@click.option("--pressure", default=None, metavar="P", help='Mean pressure, gauge ("20 bar").')
@click.option("--effect", "effects", multiple=True, metavar="NAME:PARAM=VALUE[,...]",
              help=f"Hide an effect in the data (repeatable). Effects (parameters): {effects_help()}.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the noise and the pushes.")
@click.option("--sample-rate", type=float, default=500.0, show_default=True, help="Sampling rate (Hz).")
@click.option("--noise", default="0.02", show_default=True,
              help="Accelerometer noise, std per channel (m/s^2).")
@click.option("--amplitude", default="2.6 mm", show_default=True,
              help="Left-wheel displacement: stepped-sine amplitude, broadband RMS (random) or peak (chirp).")
@click.option("--excitation", type=click.Choice(["random", "chirp"]), default="random", show_default=True,
              help="Broadband: band-limited random or a swept sine (chirp).")
@click.option("--sweep", type=click.Choice(["log", "linear"]), default="log", show_default=True,
              help="Broadband chirp: logarithmic or linear sweep.")
@click.option("--band", default="0.5,20", show_default=True, metavar="LOW,HIGH",
              help="Broadband: the excited band (Hz).")
@click.option("--duration", default="60 s", show_default=True, help="Broadband: length of each run.")
@click.option("--runs", "n_runs", type=int, default=4, show_default=True,
              help="Broadband: number of runs (each with its own random drive and noise).")
@click.option("--extra-channels", "extra_channels", default="", metavar="NAME[,NAME...]",
              help="Also record drive (the actuator LVDT, m), pressure_A, pressure_B (circuit pressures, "
                   "Pa gauge); writes format version 2.  A broadband recording always has drive.  With "
                   "--daq: the pressures as DAQ channels in bar.")
@click.option("--daq", type=click.Choice(["csv", "tdms", "uff", "mdf"]), default=None,
              help="Write the test as one continuous DAQ file (idle time, pushes or steps with transitions, "
                   "DAQ units, offsets, drift) in this format, with <out>.map.yaml and .truth.json beside "
                   "it; --out names the file (.csv, .tdms, .uff, .mf4).  Import it with `his import`.")
@set_option
@click.option("--out", "out", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="Recording to write (.h5); its truth goes beside it as .truth.json.")
@click.option("--force", is_flag=True, help="Replace the recording if it exists.")
def command(config, kind, mass_config, arrangement, pressure, effects, seed, sample_rate, noise, amplitude,
            excitation, sweep, band, duration, n_runs, extra_channels, daq, overrides, out, force):
    """Simulate a free-decay, stepped-sine or broadband experiment on the virtual rig.

    The rig integrates the nonlinear equations of motion in time (gas law, valve law, friction, top
    mounts); it shares only the config with the frequency-domain model.  The recording follows the
    recording format; how it was made (effects, seed, ...) goes only into the .truth.json sidecar,
    which no analysis reads.

    \b
    Examples:
      his simulate configs/uts-halfcar.yaml --kind free-decay --mass-config 1 --pressure "10 bar" \\
          --seed 1 --out runs/mc1-decay.h5
      his simulate configs/uts-halfcar.yaml --kind stepped-sine --mass-config 4 \\
          --arrangement anti-synchronous --pressure "20 bar" \\
          --effect "valve_nonlinearity:knee_flow=1e-4,slope_ratio=0.4" --out runs/as20-valve.h5
      his simulate configs/uts-halfcar.yaml --kind broadband --excitation chirp --mass-config 4 \\
          --pressure "20 bar" --sample-rate 200 --duration "60 s" --out runs/ao20-chirp.h5
      his simulate configs/uts-halfcar.yaml --kind stepped-sine --mass-config 4 --pressure "20 bar" \\
          --extra-channels drive,pressure_A,pressure_B --out runs/ao20-v2.h5
    """
    from hiscli.rig.daq import truth_path
    from hiscli.rig.experiments import simulate_broadband, simulate_free_decay, simulate_stepped_sine

    if daq is not None:
        return simulate_daq(daq, config, kind, mass_config, arrangement, pressure, effects, seed, sample_rate,
                            noise, amplitude, overrides, out, force, extra_channels)
    cfg = load(config, overrides)
    if mass_config not in cfg.mass_configs:
        raise InputError("--mass-config", f"{mass_config} is not a mass config of this rig "
                         f"(has {sorted(cfg.mass_configs)})")
    p = parse_pressure(pressure) if pressure is not None else None
    try:
        noise_std = parse_quantity(noise, "dimensionless") if isinstance(noise, str) else float(noise)
        amp = parse_quantity(amplitude, "length")
    except ValueError as exc:
        raise InputError("--noise/--amplitude", str(exc)) from None
    if noise_std < 0:
        raise InputError("--noise", "must not be negative")
    if amp <= 0:
        raise InputError("--amplitude", "must be positive")
    if not 0 < sample_rate <= 100_000:
        raise InputError("--sample-rate", f"{sample_rate:g} Hz is out of range")
    if out.suffix not in (".h5", ".hdf5"):
        raise InputError(str(out), "the recording must be an .h5 file")
    truth_file = truth_path(out)
    if (out.exists() or truth_file.exists()) and not force:
        raise InputError(str(out), "exists (use --force to replace it)")
    fx = parse_effects(effects)
    common = dict(arrangement=arrangement, mean_pressure=p, seed=seed, fs=sample_rate, noise_std=noise_std,
                  effects=fx or None)
    common["extra_channels"] = tuple(c.strip() for c in extra_channels.split(",") if c.strip())
    if kind == "free-decay":
        rec, truth = simulate_free_decay(cfg, mass_config, **common)
    elif kind == "stepped-sine":
        rec, truth = simulate_stepped_sine(cfg, mass_config, amplitude=amp, **common)
    else:
        lo_hi, dur = _broadband_options(band, duration)
        rec, truth = simulate_broadband(cfg, mass_config, excitation=excitation, band_hz=lo_hi, amplitude=amp,
                                        duration_s=dur, n_runs=n_runs, sweep=sweep, **common)
    truth = {**truth, "config": {"file": str(config), "sha256": sha256_file(config),
                                 "overrides": list(overrides)}, "effects_requested": fx}
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp_truth = truth_file.with_name(f".{truth_file.name}.tmp-{os.getpid()}")
    tmp_truth.write_text(json.dumps(jsonable(truth), indent=2) + "\n", encoding="utf-8")
    try:
        write_recording(rec, out)
    except BaseException:
        tmp_truth.unlink(missing_ok=True)
        raise
    os.replace(tmp_truth, truth_file)
    n = len(rec.members)
    what = {"free-decay": "events", "stepped-sine": "steps", "broadband": f"{excitation} runs"}[kind]
    echo(f"his simulate: {kind}, mass config {rec.mass_config}, {rec.arrangement}, "
         f"{rec.mean_pressure_Pa / 1e5:g} bar, {n} {what}"
         f"{', effects: ' + ', '.join(fx) if fx else ''} -> {out}")


def simulate_daq(fmt, config, kind, mass_config, arrangement, pressure, effects, seed, sample_rate, noise,
                 amplitude, overrides, out, force, extra_channels="") -> None:
    """`his simulate --daq FMT`: the DAQ file, its import map and its truth (`rig.daq.write_daq_test`);
    of the extra channels, the circuit pressures (a stepped sine's drive is always written)."""
    from hiscli.rig.daq import FORMAT_SUFFIX, PRESSURES, map_path, truth_path, write_daq_test
    from hiscli.rig.experiments import check_extra_channels

    if kind not in ("free-decay", "stepped-sine"):
        raise InputError("--daq", f"writes free-decay and stepped-sine tests, not {kind}")
    out = Path(out)
    if out.suffix.lower() != FORMAT_SUFFIX[fmt]:
        raise InputError(str(out), f"a {fmt} file must end in {FORMAT_SUFFIX[fmt]}")
    cfg = load(config, overrides)
    if mass_config not in cfg.mass_configs:
        raise InputError("--mass-config", f"{mass_config} is not a mass config of this rig")
    p = parse_pressure(pressure) if pressure is not None else None
    try:
        noise_std = parse_quantity(noise, "dimensionless")
        amp = parse_quantity(amplitude, "length")
    except ValueError as exc:
        raise InputError("--noise/--amplitude", str(exc)) from None
    if any(t.exists() for t in (out, map_path(out), truth_path(out))) and not force:
        raise InputError(str(out), "exists (use --force to replace it)")
    extra = check_extra_channels([c.strip() for c in extra_channels.split(",") if c.strip()])
    if kind == "free-decay" and "drive" in extra:
        raise InputError("--extra-channels", "a free decay has no drive (the pushes are by hand)")
    fx = parse_effects(effects)
    fs = float(sample_rate)
    truth = write_daq_test(
        fmt, out, cfg, kind, mass_config, arrangement=arrangement, mean_pressure=p, effects=fx, seed=seed,
        fs=fs, noise_std=noise_std, amplitude=amp, truth_extra={
            "config": {"file": str(config), "sha256": sha256_file(config), "overrides": list(overrides)},
            "effects_requested": fx}, pressures=tuple(c for c in extra if c in PRESSURES))
    members = truth["daq"]["events" if kind == "free-decay" else "steps"]
    echo(f"his simulate --daq {fmt}: {kind}, mass config {mass_config}, {len(members)} "
         f"{'pushes' if kind == 'free-decay' else 'steps'}, {truth['daq']['duration_s']:.1f} s at {fs:g} Hz "
         f"-> {out} (import map {map_path(out).name})")
