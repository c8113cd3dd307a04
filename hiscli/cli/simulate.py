"""`his simulate`: recordings from the virtual rig (nonlinear time-domain simulation)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import click

from hiscli.cli.common import config_argument, echo, load, parse_pressure, set_option
from hiscli.effects.registry import effects as registered_effects
from hiscli.effects.registry import nearest
from hiscli.errors import InputError
from hiscli.io.recording import write_recording
from hiscli.report.provenance import jsonable, sha256_file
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


def effects_help() -> str:
    """The registered effects and their parameters, for --help."""
    return "; ".join(f"{n}: {', '.join(e.schema.model_fields)}" for n, e in registered_effects().items())


def truth_path(h5: Path) -> Path:
    return h5.with_name(h5.name[: -len(h5.suffix)] + ".truth.json" if h5.suffix else h5.name + ".truth.json")


@click.command("simulate")
@config_argument
@click.option("--kind", type=click.Choice(["free-decay", "stepped-sine"]), required=True,
              help="Experiment to run on the virtual rig.")
@click.option("--mass-config", "mass_config", type=int, required=True, help="Mass configuration number.")
@click.option("--arrangement", type=click.Choice(["anti-oppositional", "anti-synchronous", "none"]),
              default=None, help="HIS arrangement (default: the config's).")
@click.option("--pressure", default=None, metavar="P", help='Mean pressure, gauge ("20 bar").')
@click.option("--effect", "effects", multiple=True, metavar="NAME:PARAM=VALUE[,...]",
              help=f"Hide an effect in the data (repeatable). Effects (parameters): {effects_help()}.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the noise and the pushes.")
@click.option("--sample-rate", type=float, default=500.0, show_default=True, help="Sampling rate (Hz).")
@click.option("--noise", default="0.02", show_default=True,
              help="Accelerometer noise, std per channel (m/s^2).")
@click.option("--amplitude", default="2.6 mm", show_default=True,
              help="Stepped sine: left-wheel displacement amplitude.")
@set_option
@click.option("--out", "out", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="Recording to write (.h5); its truth goes beside it as .truth.json.")
@click.option("--force", is_flag=True, help="Replace the recording if it exists.")
def command(config, kind, mass_config, arrangement, pressure, effects, seed, sample_rate, noise, amplitude,
            overrides, out, force):
    """Simulate a free-decay or stepped-sine experiment on the virtual rig.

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
    """
    from hiscli.rig.experiments import simulate_free_decay, simulate_stepped_sine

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
    if kind == "free-decay":
        rec, truth = simulate_free_decay(cfg, mass_config, **common)
    else:
        rec, truth = simulate_stepped_sine(cfg, mass_config, amplitude=amp, **common)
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
    n = len(rec.events) if kind == "free-decay" else len(rec.steps)
    echo(f"his simulate: {kind}, mass config {rec.mass_config}, {rec.arrangement}, "
         f"{rec.mean_pressure_Pa / 1e5:g} bar, {n} {'events' if kind == 'free-decay' else 'steps'}"
         f"{', effects: ' + ', '.join(fx) if fx else ''} -> {out}")
