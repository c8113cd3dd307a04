"""`his predict`: modes and transmissibilities of the frequency-domain model."""

from __future__ import annotations

from pathlib import Path

import click

from hiscli.api.prediction import config_labels
from hiscli.cli.common import (
    echo,
    load,
    out_option,
    output_folder,
    set_option,
    setup_from_options,
    setup_label,
    setup_options,
)
from hiscli.output.folders import check_target
from hiscli.output.tables import format_frame


@click.command("predict")
@click.argument("configs", nargs=-1, required=True, type=click.Path(dir_okay=False, path_type=Path),
                metavar="CONFIG...")
@setup_options
@set_option
@click.option("--fmax", type=float, default=20.0, show_default=True, help="Highest frequency (Hz).")
@click.option("--points", type=click.IntRange(10, 200_000), default=801, show_default=True,
              help="Frequency points from 0 to --fmax.")
@click.option("--measured-modes", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="A modal CSV (e.g. data/paper-table3.csv) to compare the predicted modes with.")
@click.option("--uncertainty", "fit_summary", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="A fit-forced or fit-free summary.json: modes with 95 % intervals from its parameters.")
@click.option("--draws", type=click.IntRange(10, 100_000), default=200, show_default=True,
              help="Draws of the fitted parameters for --uncertainty.")
@out_option("predict")
def command(configs, mass_config, arrangement, pressures, overrides, fmax, points, measured_modes,
            fit_summary, draws, out, force):
    """Predict the modes (ω_n, ζ) and transmissibilities of one rig setup, or compare several configs.

    Writes modes.csv/.md, transmissibility_<p>bar.csv for every pressure (and transmissibility.csv,
    the first pressure's), summary.json and transmissibility.png/.pdf (right wheel, bounce, roll against
    frequency, one curve per pressure).  With several CONFIGs (the same setup options for each) the
    curves of all of them overlay on one figure, modes.csv/.md hold one column group per config, side
    by side, and each config's curves go to transmissibility_<config>_<p>bar.csv.

    A vehicle topology config (top-level `stations:`, docs/vehicles.md) gives instead the vehicle's modes
    and quasi-static modal stiffness with and without the HIS (modes*.csv, modal_stiffness.csv,
    body_frf.csv/.png, summary.json); several vehicle configs go side by side.

    \b
    Examples:
      his predict configs/uts-halfcar.yaml --mass-config 1 --pressure "10 bar" \\
          --measured-modes data/paper-table3.csv
      his predict configs/uts-halfcar.yaml --mass-config 4 --arrangement anti-synchronous \\
          --pressure "15 bar" --pressure "20 bar" --pressure "25 bar" --out runs/as
      his predict configs/uts-halfcar.yaml my-rig.yaml --mass-config 4 --pressure "20 bar"
      his predict configs/vehicles/fullcar-roll-his.yaml configs/vehicles/fullcar-roll-pitch-his.yaml
    """
    if not 0 < fmax <= 1000:
        raise click.BadParameter("must be in (0, 1000] Hz", param_hint="--fmax")
    from hiscli.api import predict
    from hiscli.config.topology import is_vehicle_config

    options = dict(mass_config=mass_config, arrangement=arrangement, pressures=pressures, overrides=overrides,
                   fmax=fmax, points=points, measured_modes=measured_modes, fit_summary=fit_summary,
                   draws=draws)
    if any(is_vehicle_config(c) for c in configs):  # vehicle topology configs (`stations:`): api.vehicle
        result = predict(list(configs), **options)  # quick: its bad input before the folder is looked at
        out = output_folder(out, "predict", "-vs-".join(config_labels(configs)))
        check_target(out, force)
        result.write(out, force=force)
        return _echo_vehicles(result, out)

    cfgs = [load(c, overrides) for c in configs]
    setups = [setup_from_options(cfg, mass_config, arrangement, pressures) for cfg in cfgs]
    if len(configs) == 1:
        out = output_folder(out, "predict", setup_label(*setups[0]))
    else:
        out = output_folder(out, "predict", "-vs-".join(config_labels(configs)))
    check_target(out, force)
    result = predict(list(configs), **options)
    result.write(out, force=force)
    w = result.work
    preds, labels, modes_df, comparison, mc0 = w.predictions, w.labels, w.modes, w.comparison, setups[0][0]
    several = len(configs) > 1
    if several:
        mcs = sorted({pr.mass_config for pr in preds})
        arrs = sorted({pr.arrangement for pr in preds})
        echo(f"his predict: {len(configs)} configs ({', '.join(labels)}), mass config "
             f"{', '.join(map(str, mcs))}, {', '.join(arrs)} -> {out}")
        echo(format_frame(modes_df))
    else:
        echo(f"his predict: mass config {mc0}, {preds[0].arrangement} -> {out}")
        echo(format_frame(modes_df[["mean_pressure_bar", "mode", "omega_n_rad_s", "frequency_Hz", "zeta"]]))
    for u in w.uncertain:
        echo(u.summary_line())
    if comparison is not None:
        echo(f"against {measured_modes}:")
        echo(format_frame(comparison))


def _echo_vehicles(result, out) -> None:
    w = result.work
    echo(f"his predict: {len(w.labels)} vehicle config{'s' if len(w.labels) > 1 else ''} "
         f"({', '.join(w.labels)}) -> {out}")
    echo("modes: frequency in Hz (damping ratio), with the HIS and conventional (conv.):")
    echo(w.compact.to_string(index=False))
    echo("quasi-static modal stiffness:")
    echo(format_frame(w.stiffness))
