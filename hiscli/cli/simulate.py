"""`his simulate`: recordings from the virtual rig (nonlinear time-domain simulation)."""

from __future__ import annotations

from pathlib import Path

import click

from hiscli.cli.common import config_argument, echo, load, set_option
from hiscli.config.setup import ARRANGEMENT_NAMES
from hiscli.effects.registry import effects as registered_effects


def effects_help() -> str:
    """The registered effects and their parameters, for --help."""
    return "; ".join(f"{n}: {', '.join(e.schema.model_fields)}" for n, e in registered_effects().items())


@click.command("simulate")
@config_argument
@click.option("--kind", type=click.Choice(["free-decay", "stepped-sine", "broadband"]), required=True,
              help="Experiment to run on the virtual rig.")
@click.option("--mass-config", "mass_config", type=int, default=None,
              help="Mass configuration number (half-car rig configs: required).")
@click.option("--drive", default=None, metavar="bounce|roll|pitch|warp|STATION",
              help="Vehicle configs, stepped sine: the posts' drive pattern (or one station's post).")
@click.option("--arrangement", type=click.Choice(ARRANGEMENT_NAMES),
              default=None, help="HIS arrangement (default: the config's).")
@click.option("--pressure", default=None, metavar="P",
              help='Mean pressure, gauge ("20 bar"); vehicle configs: of every circuit.')
@click.option("--effect", "effects", multiple=True, metavar="NAME:PARAM=VALUE[,...]",
              help=f"Hide an effect in the data (repeatable). Effects (parameters): {effects_help()}.")
@click.option("--events", "n_events", type=int, default=None, metavar="N",
              help="Vehicle free decay: pushes in all, at the stations in turn [default: 4 per station].")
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
@click.option("--frequencies", default=None, metavar="START,STOP,STEP",
              help="Stepped sine: the steps' frequencies (Hz), START to STOP in STEP [default: the rig of "
                   "record's programme, 0.5,20,0.25].")
@click.option("--band", default="0.5,20", show_default=True, metavar="LOW,HIGH",
              help="Broadband: the excited band (Hz).")
@click.option("--duration", default="60 s", show_default=True, help="Broadband: length of each run.")
@click.option("--runs", "n_runs", type=int, default=4, show_default=True,
              help="Broadband: number of runs (each with its own random drive and noise).")
@click.option("--extra-channels", "extra_channels", default="", metavar="NAME[,NAME...]",
              help="Also record drive (the actuator LVDT, m), pressure_A, pressure_B (circuit pressures, "
                   "Pa gauge); writes format version 2.  A broadband recording always has drive.  With "
                   "--daq: the pressures as DAQ channels in bar.  Vehicle configs: pressure (each "
                   "circuit's, pressure_<circuit>); drive_<station> is always recorded.")
@click.option("--daq", type=click.Choice(["csv", "tdms", "uff", "mdf"]), default=None,
              help="Write the test as one continuous DAQ file (idle time, pushes or steps with transitions, "
                   "DAQ units, offsets, drift) in this format, with <out>.map.yaml and .truth.json beside "
                   "it; --out names the file (.csv, .tdms, .uff, .mf4).  Import it with `his import`.")
@set_option
@click.option("--out", "out", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="Recording to write (.h5); its truth goes beside it as .truth.json.")
@click.option("--force", is_flag=True, help="Replace the recording if it exists.")
def command(config, kind, mass_config, drive, arrangement, pressure, effects, n_events, seed, sample_rate,
            noise, amplitude, excitation, sweep, frequencies, band, duration, n_runs, extra_channels, daq,
            overrides, out, force):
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

    A vehicle topology config (configs/vehicles/) runs on the virtual four-post rig: free decays push at
    each station in turn; stepped sines and broadband runs move the posts as --drive (format version 3).

    \b
      his simulate configs/vehicles/fullcar-roll-his.yaml --kind free-decay --pressure "20 bar" \\
          --sample-rate 200 --out runs/car-decay.h5
      his simulate configs/vehicles/fullcar-roll-his.yaml --kind stepped-sine --drive roll \\
          --effect "coulomb_friction:force=40 N" --sample-rate 200 --out runs/car-roll.h5
    """
    from hiscli.api import simulate
    from hiscli.api.simulation import WHAT, check_daq_target, check_recording_target
    from hiscli.config.topology import is_vehicle_config
    from hiscli.rig.daq import map_path

    if is_vehicle_config(config):
        if frequencies is not None:
            raise click.UsageError("Option '--frequencies' applies to the half-car rig's stepped sines.")
        return _vehicle(config, kind, mass_config, drive, arrangement, pressure, effects, seed, sample_rate,
                        noise, amplitude, extra_channels, daq, overrides, out, force,
                        dict(excitation=excitation, sweep=sweep, band=band, duration=duration, n_runs=n_runs,
                             n_events=n_events))
    if mass_config is None:
        raise click.UsageError("Missing option '--mass-config' (a half-car rig config needs one).")
    if n_events is not None:
        raise click.UsageError("Option '--events' applies to vehicle topology configs (the half-car rig "
                               "pushes 8 times).")
    load(config, overrides)  # a bad config or --set first, then the output, before any work
    if daq is not None:
        check_daq_target(daq, out, force)
    else:
        check_recording_target(out, force)
    sim = simulate(config, kind=kind, mass_config=mass_config, arrangement=arrangement, pressure=pressure,
                   effects=effects, seed=seed, sample_rate=sample_rate, noise=noise, amplitude=amplitude,
                   excitation=excitation, sweep=sweep, band=band, duration=duration, n_runs=n_runs,
                   extra_channels=extra_channels, daq=daq, overrides=overrides, frequencies=frequencies)
    sim.write(out, force)
    fx = sim.truth["effects_requested"]
    if daq is not None:
        members = sim.truth["daq"]["events" if kind == "free-decay" else "steps"]
        echo(f"his simulate --daq {daq}: {kind}, mass config {mass_config}, {len(members)} "
             f"{'pushes' if kind == 'free-decay' else 'steps'}, {sim.truth['daq']['duration_s']:.1f} s at "
             f"{float(sample_rate):g} Hz -> {out} (import map {map_path(out).name})")
        return
    rec = sim.recording
    what = WHAT[kind] if kind != "broadband" else f"{excitation} runs"
    echo(f"his simulate: {kind}, mass config {rec.mass_config}, {rec.arrangement}, "
         f"{rec.mean_pressure_Pa / 1e5:g} bar, {len(rec.members)} {what}"
         f"{', effects: ' + ', '.join(fx) if fx else ''} -> {out}")


def _vehicle(config, kind, mass_config, drive, arrangement, pressure, effects, seed, sample_rate, noise,
             amplitude, extra_channels, daq, overrides, out, force, broadband: dict) -> None:
    """A vehicle topology config on the virtual four-post rig."""
    from hiscli.api import simulate
    from hiscli.api.simulation import check_recording_target
    from hiscli.config.topology import load_vehicle_config

    load_vehicle_config(config, overrides)  # a bad config or --set first, then the output, before any work
    check_recording_target(out, force)
    sim = simulate(config, kind=kind, mass_config=mass_config, arrangement=arrangement, pressure=pressure,
                   effects=effects, seed=seed, sample_rate=sample_rate, noise=noise, amplitude=amplitude,
                   extra_channels=extra_channels, daq=daq, overrides=overrides, drive=drive, **broadband)
    sim.write(out, force)
    rec, fx = sim.recording, sim.truth["effects_requested"]
    what = {"free-decay": "pushes", "stepped-sine": f"steps, drive {drive}"}.get(kind, f"runs, drive {drive}")
    echo(f"his simulate: {kind}, {rec.vehicle}, {rec.label()}, {len(rec.members)} {what}"
         f"{', effects: ' + ', '.join(fx) if fx else ''} -> {out}")
