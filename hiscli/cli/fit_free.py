"""`his fit-free`: free-decay modal identification, Theory 1 and calibration (the paper's Table 3)."""

from __future__ import annotations

from pathlib import Path

import click

from hiscli.cli.common import (
    config_argument,
    echo,
    echo_import_warnings,
    figures_option,
    load,
    out_option,
    output_folder,
    parse_free,
    progress_bar,
    recordings_label,
    set_option,
)
from hiscli.output.folders import check_target
from hiscli.output.tables import fmt_pm


@click.command("fit-free")
@config_argument
@click.argument("recordings", nargs=-1, required=True, type=click.Path(dir_okay=False, path_type=Path))
@click.option("--free", "free", default=None, metavar="PATH[,PATH...]",
              help="Calibrate these config parameters to ω_n and ζ "
                   "(e.g. cylinder.bore,accumulator.gas_volume).")
@set_option
@figures_option
@out_option("fit-free")
def command(config, recordings, free, overrides, figures, out, force):
    """Free-decay analysis and Theory 1: ω_n and ζ of bounce and roll, then the valve loss coefficients.

    RECORDINGS are free-decay HDF5 files (one per mass config; each impulse is fitted by a multi-channel
    sum of damped exponentials) or a modal CSV such as data/paper-table3.csv.  Theory 1 fits k_v,cyl and
    k_v,acc ≥ 0 so the model's complex modes give the measured damping ratios, per mass config and
    jointly.  --free also calibrates other parameters to ω_n and ζ of all mass configs.

    With a vehicle topology config (docs/vehicles.md), RECORDINGS are version-3 free decays of that
    vehicle (one push per station): bounce, roll and pitch ω_n and ζ from the body channels, and each
    valve component's k_v fitted to the damping ratios (Theory 1 over the vehicle's modes).

    \b
    Examples:
      his fit-free configs/uts-halfcar.yaml data/paper-table3.csv
      his fit-free configs/uts-halfcar.yaml rig_data/nominal/free-decay_mc*_ao_10bar.h5
      his fit-free configs/uts-halfcar.yaml data/paper-table3.csv --free cylinder.bore,accumulator.gas_volume
      his fit-free configs/vehicles/fullcar-roll-his.yaml free-decay_fullcar.h5
    """
    from hiscli.api import fit_free
    from hiscli.config.topology import is_vehicle_config, load_vehicle_config

    vehicle = is_vehicle_config(config)
    if vehicle:
        load_vehicle_config(config, overrides)
    else:
        parse_free(load(config, overrides), free)  # a bad --free before the output folder is looked at
    out = output_folder(out, "fit-free", recordings_label(recordings))
    check_target(out, force)
    with progress_bar("fit-free", len(recordings)) as bar:
        def progress(msg: str) -> None:
            bar.set_postfix_str(msg, refresh=False)
            bar.update(1)

        result = fit_free(config, recordings, free=free, overrides=overrides, progress=progress)
    if vehicle:
        result.write(out, force=force, figures=figures)
        return _echo_vehicle(result, out)
    w = result.work
    t3, t1, calib = w.table3, w.theory1, w.calibration
    decayed = {str(p): res for p, res in w.decays}
    for p in recordings:
        echo_import_warnings(p, decayed[str(p)].import_warnings if str(p) in decayed else [])
    arrangement, pressure = result.setup.arrangement, result.setup.mean_pressure_Pa
    result.write(out, force=force, figures=figures)
    echo(f"his fit-free: {len(recordings)} input(s), {arrangement}, {pressure / 1e5:g} bar -> {out}")
    cols = ["mass_config"] + [f"{m}_{q}" for m in ("bounce", "roll")
                              for q in ("omega_n_measured", "omega_n_fitted", "zeta_measured_pct",
                                        "zeta_fitted_pct")] + ["k_v_cyl_e9", "k_v_acc_e9"]
    echo(t3[cols].to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    jp = t1.joint.report
    echo(f"Theory 1, joint: k_v,cyl = {fmt_pm(jp.params['k_v_cyl'], jp.stderr[0])}, "
         f"k_v,acc = {fmt_pm(jp.params['k_v_acc'], jp.stderr[1])} kg s^-1 m^-4")
    lo, hi = jp.ci95()["k_v_cyl"]
    echo(f"  95 % interval of k_v,cyl: {lo:.4g}–{hi:.4g} ({jp.interval_method})")
    v = result.theory1.verdict
    if v != "ok":
        echo(f"  Theory 1: UNUSABLE: {v.removeprefix('unusable: ')}")
    for w in jp.warnings:
        echo(f"warning: {w}")
    if calib is not None:
        echo("calibration:")
        echo(str(calib.report))


def _echo_vehicle(result, out) -> None:
    """The vehicle's modes per recording and Theory 1's valve groups."""
    t1 = result.theory1
    echo(f"his fit-free: {len(result.recordings)} recording(s) of {result.vehicle!r} -> {out}")
    echo(result.work.modes.to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    for g, kv in t1.k_v.items():
        lo, hi = t1.ci95[g]
        echo(f"Theory 1: k_v of {g} = {fmt_pm(kv, t1.stderr[g])} kg s^-1 m^-4 (95 %: {lo:.4g}–{hi:.4g}; "
             f"config {t1.config_k_v[g]:.4g})")
    used = [f"{Path(u.rsplit(':', 1)[0]).name}:{u.rsplit(':', 1)[1]}" for u in t1.modes_used]
    echo(f"  fitted to the damping ratios of {', '.join(used)}")
    if t1.verdict != "ok":
        echo(f"  Theory 1: {t1.verdict}")
    for w in result.all_warnings():
        echo(f"warning: {w}")
