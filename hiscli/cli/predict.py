"""`his predict`: modes and transmissibilities of the frequency-domain model."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import click
import numpy as np
import pandas as pd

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
from hiscli.config import config_to_si_dict
from hiscli.errors import InputError
from hiscli.io.csvdata import read_modal_csv
from hiscli.model import halfcar_from_config
from hiscli.model.results import ComparedConfig, ModeSummary, PredictResult, PredictSetup, PressureModes
from hiscli.output.folders import atomic_output, check_target
from hiscli.output.provenance import provenance
from hiscli.output.style import save
from hiscli.output.tables import format_frame, write_table
from hiscli.plots.figures import plot_transmissibility
from hiscli.units import hz_to_rad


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
    from hiscli.config.topology import is_vehicle_config

    vehicle = [is_vehicle_config(c) for c in configs]
    if any(vehicle):  # vehicle topology configs (top-level `stations:`): hiscli.cli.predict_vehicle
        if not all(vehicle):
            raise InputError(str(configs[vehicle.index(False)]), "is a half-car rig config; vehicle and rig "
                             "configs cannot be predicted together")
        from hiscli.cli import predict_vehicle

        given = {"--mass-config": mass_config is not None, "--arrangement": arrangement is not None,
                 "--pressure": bool(pressures), "--measured-modes": measured_modes is not None,
                 "--uncertainty": fit_summary is not None}
        return predict_vehicle.run(configs, overrides, fmax, points, out, force, given)
    labels = config_labels(configs)
    cfgs = [load(c, overrides) for c in configs]
    setups = [setup_from_options(cfg, mass_config, arrangement, pressures) for cfg in cfgs]
    measured = read_modal_csv(measured_modes) if measured_modes else None
    fitted = None
    if fit_summary is not None:
        from hiscli.study.uncertainty import fit_parameters

        fitted = fit_parameters(fit_summary)
    if len(configs) == 1:
        out = output_folder(out, "predict", setup_label(*setups[0]))
    else:
        out = output_folder(out, "predict", "-vs-".join(labels))
    check_target(out, force)
    f_hz = np.linspace(0.0, fmax, points)[1:]  # ω > 0: the static limit is a separate row
    preds = [predict_setup(cfg, str(c), *setup, hz_to_rad(f_hz), fitted=fitted, draws=draws)
             for cfg, c, setup in zip(cfgs, configs, setups, strict=True)]
    uncertain = [u for pr in preds for u in pr.uncertain]
    first = preds[0]
    mc0 = setups[0][0]
    comparison = _compare(first.modes[first.modes.mean_pressure_bar == first.pressures[0] / 1e5],
                          measured, mc0) if measured else None
    several = len(configs) > 1
    modes_df = side_by_side(preds, labels) if several else first.modes
    inputs = [*configs[1:], *(f for f in (measured_modes, fit_summary) if f)]
    with atomic_output(out, force) as tmp:
        caption = (f"Modes side by side: {', '.join(labels)}" if several
                   else f"Modes: mass config {mc0}, {first.arrangement}")
        write_table(modes_df, tmp / "modes", formats=("csv", "md"), caption=caption)
        for pred, label in zip(preds, labels, strict=True):
            pred.write_curves(tmp, label if several else None)
        first.curves[0].table().to_csv(tmp / "transmissibility.csv", index=False)  # the contract's file
        if comparison is not None:
            write_table(comparison, tmp / "modes_vs_measured", formats=("csv", "md"),
                        caption=f"Model against {measured_modes}, mass config {mc0}")
        curves = [c for pr in preds for c in pr.curves]
        names = [f"{label}: {n}" if several else n for pr, label in zip(preds, labels, strict=True)
                 for n in pr.curve_labels]
        title = (f"{' vs '.join(labels)}" if several else f"Mass config {mc0}, {first.arrangement}")
        fig = plot_transmissibility(curves, names, title=title, fmax_hz=fmax, styles=_styles(preds))
        if uncertain:
            from hiscli.plots.study import add_bands

            add_bands(fig, uncertain)
            pd.concat([u.table().assign(mean_pressure_bar=u.label["mean_pressure_Pa"] / 1e5)
                       for u in uncertain]).to_csv(tmp / "uncertainty.csv", index=False)
        save(fig, tmp / "transmissibility")
        result = PredictResult(
            setup=PredictSetup(mass_config=mc0, arrangement=first.arrangement,
                               mean_pressures_Pa=first.pressures),
            modes=first.setups[0].modes,
            measured_modes=comparison.to_dict(orient="records") if comparison is not None else None,
            setups=first.setups,
            uncertainty=[u.as_dict() for u in uncertain] or None,
            provenance=provenance(configs[0], inputs, config_to_si_dict(cfgs[0])),
        )
        if several:
            result.configs = [
                ComparedConfig(file=str(c), label=label, mass_config=pr.mass_config,
                               arrangement=pr.arrangement, mean_pressures_Pa=pr.pressures, setups=pr.setups,
                               config_si=config_to_si_dict(cfg))
                for c, label, pr, cfg in zip(configs, labels, preds, cfgs, strict=True)]
        result.write(tmp / "summary.json")
    if several:
        mcs = sorted({pr.mass_config for pr in preds})
        arrs = sorted({pr.arrangement for pr in preds})
        echo(f"his predict: {len(configs)} configs ({', '.join(labels)}), mass config "
             f"{', '.join(map(str, mcs))}, {', '.join(arrs)} -> {out}")
        echo(format_frame(modes_df))
    else:
        echo(f"his predict: mass config {mc0}, {first.arrangement} -> {out}")
        echo(format_frame(modes_df[["mean_pressure_bar", "mode", "omega_n_rad_s", "frequency_Hz", "zeta"]]))
    for u in uncertain:
        echo(u.summary_line())
    if comparison is not None:
        echo(f"against {measured_modes}:")
        echo(format_frame(comparison))


@dataclass
class Prediction:
    """One config's modes and transmissibilities at each pressure of one setup."""

    mass_config: int
    arrangement: str
    pressures: list[float]
    modes: pd.DataFrame  # mean_pressure_bar, mode, omega_n_rad_s, frequency_Hz, zeta, share_*
    curves: list  # Transmissibility per pressure
    setups: list[PressureModes]  # per pressure, for summary.json
    uncertain: list  # per pressure, Monte Carlo over a fit's parameters (--uncertainty), else empty

    @property
    def curve_labels(self) -> list[str]:
        return [f"{p / 1e5:g} bar" if self.arrangement != "none" else "no hydraulics" for p in self.pressures]

    def write_curves(self, folder: Path, label: str | None = None) -> None:
        """transmissibility_[<label>_]<p>bar.csv for every pressure."""
        for p, tr, setup in zip(self.pressures, self.curves, self.setups, strict=True):
            name = f"transmissibility_{label + '_' if label else ''}{p / 1e5:g}bar.csv"
            tr.table().to_csv(folder / name, index=False)
            setup.transmissibility_csv = name


def predict_setup(cfg, source: str, mc: int, arr: str, ps: list[float], omega: np.ndarray,
                  fitted=None, draws: int = 200) -> Prediction:
    curves, tables, setups, uncertain = [], [], [], []
    for p in ps:
        model = halfcar_from_config(cfg, mc, arr, p)
        modes = model.modes()
        missing = {"bounce", "roll"} - {m.name for m in modes.modes}
        if missing:
            what = " or ".join(sorted(missing))
            raise InputError(source, f"at {p / 1e5:g} bar the model has no {what} mode")
        curves.append(model.transmissibility(omega))
        table = modes.table()
        table.insert(0, "mean_pressure_bar", p / 1e5)
        tables.append(table)
        setups.append(PressureModes(mean_pressure_Pa=p,
                                    modes=[ModeSummary.from_mode(m) for m in modes.modes]))
        if fitted is not None:  # a seeded Monte Carlo study over the fit's parameters, in-process
            from hiscli.study.uncertainty import propagate

            uncertain.append(propagate(cfg, mc, arr, p, fitted, draws=draws, seed=0, omega=omega))
    return Prediction(mc, arr, list(ps), pd.concat(tables, ignore_index=True), curves, setups, uncertain)


def config_labels(configs) -> list[str]:
    """Each config's file stem, made unique by its position where two share a stem."""
    stems = [Path(c).stem for c in configs]
    return [s if stems.count(s) == 1 else f"{s}#{i + 1}" for i, s in enumerate(stems)]


def side_by_side(preds: list[Prediction], labels: list[str]) -> pd.DataFrame:
    """Modes per (pressure, mode) with one column group `<label>: omega_n_rad_s, frequency_Hz, zeta` per
    config (empty where a config lacks the mode)."""
    key = ["mean_pressure_bar", "mode"]
    out = None
    for pr, label in zip(preds, labels, strict=True):
        part = pr.modes[key + ["omega_n_rad_s", "frequency_Hz", "zeta"]].rename(
            columns={c: f"{label}: {c}" for c in ("omega_n_rad_s", "frequency_Hz", "zeta")})
        out = part if out is None else out.merge(part, on=key, how="outer", sort=False)
    if len({pr.mass_config for pr in preds}) > 1 or len({pr.arrangement for pr in preds}) > 1:
        out.insert(0, "setups", "; ".join(f"{lab}: mc{pr.mass_config} {pr.arrangement}"
                                          for pr, lab in zip(preds, labels, strict=True)))
    return out


def _styles(preds: list[Prediction]) -> list[dict]:
    """One colour per pressure, one line style per config."""
    dashes = ["-", "--", ":", "-."]
    return [{"color": f"C{j}", "ls": dashes[i % len(dashes)]}
            for i, pr in enumerate(preds) for j in range(len(pr.pressures))]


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
