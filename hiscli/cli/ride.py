"""`his ride`: ride comfort, tyre-load fluctuation and suspension travel on an ISO 8608 road."""

from __future__ import annotations

from pathlib import Path

import click

from hiscli.cli.common import echo, figures_option, out_option, output_folder, set_option
from hiscli.errors import InputError
from hiscli.model.results import RideResult
from hiscli.model.road import CLASSES, COHERENCE, Road
from hiscli.output.folders import atomic_output, check_target
from hiscli.output.provenance import provenance
from hiscli.output.tables import format_frame, write_table
from hiscli.units import parse_quantity

MAX_SPEED = 150.0  # m/s: beyond any road vehicle


@click.command("ride")
@click.argument("config", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--road", "road_class", default=None, metavar="A..H",
              help="ISO 8608 road class (G_d(n₀) the class's geometric mean, e.g. C: 256e-6 m³).")
@click.option("--gd", default=None, metavar="QUANTITY",
              help='G_d(n₀) at n₀ = 0.1 cycles/m instead of a class, e.g. "100e-6 m^3".')
@click.option("--waviness", type=float, default=2.0, show_default=True, help="ISO 8608 waviness w.")
@click.option("--speed", required=True, metavar="QUANTITY", help='Forward speed, e.g. "20 m/s" or "72 km/h".')
@click.option("--coherence", type=click.Choice(COHERENCE), default="independent", show_default=True,
              help="Left and right tracks: independent, isotropic surface (Dodds & Robson 1973), identical.")
@click.option("--points", type=click.IntRange(101, 200_001), default=2001, show_default=True,
              help="Frequency points over the road's band (log-spaced).")
@set_option
@figures_option
@out_option("ride")
def command(config, road_class, gd, waviness, speed, coherence, points, overrides, figures, out, force):
    """RMS body accelerations (ISO 2631-1 weighted and not), dynamic tyre load over static load and
    suspension travel of a vehicle on an ISO 8608 road, with its HIS and without (the conventional car).

    CONFIG is a vehicle topology config (configs/vehicles/*.yaml).  The rear wheels see the front wheels'
    profile after the wheelbase delay.  Writes ride.csv/.md (RMS side by side), psd_his.csv and
    psd_conventional.csv (response PSDs, one-sided per Hz), psd.png/.pdf (unless --no-figures) and
    summary.json.

    \b
    Examples:
      his ride configs/vehicles/fullcar-roll-his.yaml --road C --speed "20 m/s"
      his ride configs/vehicles/fullcar-roll-his.yaml --gd "100e-6 m^3" --waviness 2.5 \\
          --speed "90 km/h" --coherence isotropic --out runs/ride-fullcar
    """
    from hiscli.config.topology import is_vehicle_config, load_vehicle_config, vehicle_config_to_si_dict
    from hiscli.model.ride import compare, undamped_frequencies
    from hiscli.model.vehicle import vehicle_from_config

    road = _road(road_class, gd, waviness, coherence)
    v = _speed(speed)
    if config.is_file() and not is_vehicle_config(config):
        raise InputError(str(config), "is not a vehicle config (no top-level `stations:`); the half-car rig "
                                      "in that form is configs/vehicles/uts-halfcar-topology.yaml")
    cfg = load_vehicle_config(config, overrides)
    vehicle = vehicle_from_config(cfg)
    if not vehicle.with_his:
        raise InputError(str(config), "has no HIS circuits: nothing to compare with the conventional car")
    undamped = undamped_frequencies(vehicle.conventional())
    if undamped:
        raise InputError(str(config), "without its HIS the car has undamped modes at "
                         f"{', '.join(f'{f:.3g}' for f in undamped)} Hz (spring and tyre damping 0): "
                         "its ride response is unbounded; give the stations' spring.damping")
    out = output_folder(out, "ride", f"{Path(config).stem}-{road.road_class}-{v:g}mps")
    check_target(out, force)
    result = compare(vehicle, road, v, points)
    table = result.table()
    with atomic_output(out, force) as tmp:
        caption = f"RMS on {road.label or 'a road'} (G_d(n₀) = {road.gd_n0:.4g} m³, w = {road.waviness:g}) " \
                  f"at {v:g} m/s, {coherence} tracks: with the HIS and without"
        write_table(table, tmp / "ride", formats=("csv", "md"), caption=caption)
        result.his.psd_table().to_csv(tmp / "psd_his.csv", index=False)
        result.conventional.psd_table().to_csv(tmp / "psd_conventional.csv", index=False)
        if figures:
            _save_figure(result, tmp / "psd", f"{Path(config).stem}: {road.label or 'road'}, {v:g} m/s")
        RideResult(road=road.as_dict(), speed_m_s=v, band_Hz=list(road.temporal_band(v)),
                   weightings={"bounce": "W_k", "roll": "W_e", "pitch": "W_e"},
                   stations=list(vehicle.stations), static_tyre_load_N=vehicle.static_tyre_load.tolist(),
                   rms=table.to_dict(orient="records"),
                   provenance=provenance(config, [], vehicle_config_to_si_dict(cfg))
                   ).write(tmp / "summary.json")
    echo(f"his ride: {Path(config).name} on {road.label or 'a road'} at {v:g} m/s, {coherence} tracks "
         f"-> {out}")
    echo(format_frame(table))


def _road(road_class: str | None, gd: str | None, waviness: float, coherence: str) -> Road:
    if (road_class is None) == (gd is None):
        raise InputError("--road/--gd", "give one of --road (a class A-H) or --gd (G_d(n₀))")
    if not 1.0 <= waviness <= 4.0:
        raise InputError("--waviness", f"{waviness:g} is outside 1..4 (ISO 8608's default is 2)")
    if road_class is not None:
        key = road_class.strip().upper()
        if key not in CLASSES:
            raise InputError("--road", f"unknown ISO 8608 class {road_class!r} (A to H)")
        return Road.iso_class(key, waviness=waviness, coherence=coherence)
    try:
        value = parse_quantity(gd, "volume")
    except ValueError as exc:
        raise InputError("--gd", str(exc)) from None
    if not 0 < value < 1.0:
        raise InputError("--gd", f"G_d(n₀) = {value:g} m³ must be positive (class A is 16e-6 m³)")
    return Road(value, waviness=waviness, coherence=coherence, label=f"G_d(n₀) = {value:.4g} m³")


def _speed(speed: str) -> float:
    try:
        v = parse_quantity(speed, "velocity")
    except ValueError as exc:
        raise InputError("--speed", str(exc)) from None
    if not 0 < v <= MAX_SPEED:
        raise InputError("--speed", f"{v:g} m/s must be positive and at most {MAX_SPEED:g} m/s")
    return v


def _save_figure(result, stem: Path, title: str) -> None:
    """Weighted accelerations, tyre loads and travels: HIS solid, conventional dashed, on the same axes."""
    import matplotlib

    from hiscli.output.style import STYLE, save, subplots

    with matplotlib.rc_context(STYLE):
        _draw(result, stem, title, save, subplots)


def _draw(result, stem: Path, title: str, save, subplots) -> None:

    groups = [("Body acceleration, ISO 2631-1 weighted", "PSD ((m/s², rad/s²)²/Hz)", "_acc"),
              ("Dynamic tyre load / static load", "PSD (1/Hz)", "tyre_load_"),
              ("Suspension travel", "PSD (m²/Hz)", "travel_")]
    fig, axes = subplots(3, 1, figsize=(6.5, 8.0), sharex=True, constrained_layout=True)
    for ax, (name, ylabel, key) in zip(axes, groups, strict=True):
        names = [o.name for o in result.his.outputs if key in o.name]
        for c, out in enumerate(names):
            j = [o.name for o in result.his.outputs].index(out)
            for res, ls in ((result.his, "-"), (result.conventional, "--")):
                ax.loglog(res.f_hz, res.psd_weighted[:, j], ls=ls, color=f"C{c % 10}",
                          label=f"{out} ({res.label})")
        top = max(line.get_ydata().max() for line in ax.get_lines())
        ax.set_ylim(top * 1e-6, top * 3)  # six decades: the wheelbase-filter notches go deeper
        ax.set_title(name, loc="left", fontsize=9)
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=6, ncol=2)
    axes[-1].set_xlabel("Frequency (Hz)")
    fig.suptitle(title, fontsize=10)
    save(fig, stem)
