"""`his predict`: modes and transmissibilities of the frequency-domain model."""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np
import pandas as pd

from hiscli.cli.common import (
    config_argument,
    echo,
    load,
    out_option,
    resolve_setup,
    set_option,
    setup_options,
)
from hiscli.config import config_to_si_dict
from hiscli.errors import InputError
from hiscli.io.csvdata import read_modal_csv
from hiscli.model import halfcar_from_config
from hiscli.report.figures import plot_transmissibility, save
from hiscli.report.output import atomic_output, check_target
from hiscli.report.provenance import provenance, write_json
from hiscli.report.tables import write_table
from hiscli.units import hz_to_rad


@click.command("predict")
@config_argument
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
@out_option("results/predict")
def command(config, mass_config, arrangement, pressures, overrides, fmax, points, measured_modes, fit_summary,
            draws, out, force):
    """Predict the modes (ω_n, ζ) and transmissibilities of one rig setup.

    Writes modes.csv/.md, transmissibility.csv (per pressure when several), summary.json and
    transmissibility.png/.pdf (right wheel, bounce, roll against frequency, one curve per pressure).

    \b
    Examples:
      his predict configs/uts-halfcar.yaml --mass-config 1 --pressure "10 bar" \\
          --measured-modes data/paper-table3.csv
      his predict configs/uts-halfcar.yaml --mass-config 4 --arrangement anti-synchronous \\
          --pressure "15 bar" --pressure "20 bar" --pressure "25 bar" --out results/as
    """
    if not 0 < fmax <= 1000:
        raise click.BadParameter("must be in (0, 1000] Hz", param_hint="--fmax")
    cfg = load(config, overrides)
    mc, arr, ps = resolve_setup(cfg, mass_config, arrangement, pressures)
    measured = read_modal_csv(measured_modes) if measured_modes else None
    fitted = None
    if fit_summary is not None:
        from hiscli.study.uncertainty import fit_parameters, propagate

        fitted = fit_parameters(fit_summary)
    check_target(out, force)
    f_hz = np.linspace(0.0, fmax, points)[1:]  # ω > 0: the static limit is a separate row
    omega = hz_to_rad(f_hz)
    setups, curves, labels, uncertain = [], [], [], []
    mode_rows = []
    for p in ps:
        model = halfcar_from_config(cfg, mc, arr, p)
        modes = model.modes()
        missing = {"bounce", "roll"} - {m.name for m in modes.modes}
        if missing:
            what = " or ".join(sorted(missing))
            raise InputError(str(config), f"at {p / 1e5:g} bar the model has no {what} mode")
        tr = model.transmissibility(omega)
        curves.append(tr)
        labels.append(f"{p / 1e5:g} bar" if arr != "none" else "no hydraulics")
        table = modes.table()
        table.insert(0, "mean_pressure_bar", p / 1e5)
        mode_rows.append(table)
        setups.append({"mean_pressure_Pa": p, "modes": [m.as_dict() for m in modes.modes]})
        if fitted is not None:  # a seeded Monte Carlo study over the fit's parameters, in-process
            uncertain.append(propagate(cfg, mc, arr, p, fitted, draws=draws, seed=0, omega=omega))
    modes_df = pd.concat(mode_rows, ignore_index=True)
    first = modes_df[modes_df.mean_pressure_bar == ps[0] / 1e5]
    comparison = _compare(first, measured, mc) if measured else None
    with atomic_output(out, force) as tmp:
        write_table(modes_df, tmp / "modes", formats=("csv", "md"),
                    caption=f"Modes: mass config {mc}, {arr}")
        for i, (p, tr) in enumerate(zip(ps, curves, strict=True)):
            df = tr.table()
            df.to_csv(tmp / ("transmissibility.csv" if i == 0 else f"transmissibility_{p / 1e5:g}bar.csv"),
                      index=False)
            setups[i]["transmissibility_csv"] = ("transmissibility.csv" if i == 0
                                                 else f"transmissibility_{p / 1e5:g}bar.csv")
        if comparison is not None:
            write_table(comparison, tmp / "modes_vs_measured", formats=("csv", "md"),
                        caption=f"Model against {measured_modes}, mass config {mc}")
        fig = plot_transmissibility(curves, labels, title=f"Mass config {mc}, {arr}", fmax_hz=fmax)
        if uncertain:
            from hiscli.study.figures import add_bands

            add_bands(fig, uncertain)
            pd.concat([u.table().assign(mean_pressure_bar=u.label["mean_pressure_Pa"] / 1e5)
                       for u in uncertain]).to_csv(tmp / "uncertainty.csv", index=False)
        save(fig, tmp / "transmissibility")
        summary = {
            "command": "predict",
            "setup": {"mass_config": mc, "arrangement": arr, "mean_pressures_Pa": ps},
            "modes": setups[0]["modes"],
            "measured_modes": comparison.to_dict(orient="records") if comparison is not None else None,
            "setups": setups,
            "uncertainty": [u.as_dict() for u in uncertain] or None,
            "provenance": provenance(config, [f for f in (measured_modes, fit_summary) if f],
                                     config_to_si_dict(cfg)),
        }
        write_json(tmp / "summary.json", summary)
    echo(f"his predict: mass config {mc}, {arr} -> {out}")
    echo(modes_df[["mean_pressure_bar", "mode", "omega_n_rad_s", "frequency_Hz", "zeta"]]
         .to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    for u in uncertain:
        echo(u.summary_line())
    if comparison is not None:
        echo(f"against {measured_modes}:")
        echo(comparison.to_string(index=False, float_format=lambda x: f"{x:.4g}"))


def _compare(modes: pd.DataFrame, measured, mc: int) -> pd.DataFrame:
    """Model against measured ω_n and ζ for the modes the measurement has, with relative errors."""
    rows = []
    meas = measured.data[measured.data.mass_config == mc]
    if meas.empty:
        raise InputError(measured.source, f"has no modes for mass config {mc}")
    for _, m in meas.iterrows():
        pred = modes[modes["mode"] == m["mode"]].iloc[0]
        rows.append({"mass_config": mc, "mode": m["mode"],
                     "omega_n_measured": m.omega_n_rad_s, "omega_n_model": pred.omega_n_rad_s,
                     "omega_n_error_pct": 100 * (pred.omega_n_rad_s / m.omega_n_rad_s - 1),
                     "zeta_measured": m.zeta, "zeta_model": pred.zeta,
                     "zeta_error_pct": 100 * (pred.zeta / m.zeta - 1)})
    return pd.DataFrame(rows)
