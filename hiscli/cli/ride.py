"""`his ride`: ride comfort, tyre-load fluctuation and suspension travel on an ISO 8608 road."""

from __future__ import annotations

from pathlib import Path

import click

from hiscli.cli.common import echo, figures_option, out_option, output_folder, set_option
from hiscli.model.road import COHERENCE
from hiscli.output.folders import check_target
from hiscli.output.tables import format_frame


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
    from hiscli.api import ride
    from hiscli.api.riding import _road, _speed

    road = _road(road_class, gd, waviness, coherence)  # bad options before the output folder is named
    v = _speed(speed)
    out = output_folder(out, "ride", f"{Path(config).stem}-{road.road_class}-{v:g}mps")
    check_target(out, force)
    result = ride(config, speed=speed, road_class=road_class, gd=gd, waviness=waviness, coherence=coherence,
                  points=points, overrides=overrides)
    result.write(out, force=force, figures=figures)
    echo(f"his ride: {Path(config).name} on {road.label or 'a road'} at {v:g} m/s, {coherence} tracks "
         f"-> {out}")
    echo(format_frame(result.work.table))
