"""`predict`: modes and transmissibilities of the frequency-domain model, for one config or several side by
side."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from hiscli.api._common import rig_config
from hiscli.api.options import setup_from_options
from hiscli.config import config_to_si_dict
from hiscli.errors import InputError
from hiscli.model import halfcar_from_config
from hiscli.model.results import ComparedConfig, ModeSummary, PredictResult, PredictSetup, PressureModes
from hiscli.output.provenance import provenance
from hiscli.output.tables import write_table
from hiscli.units import hz_to_rad


def predict(configs, *, mass_config: int | None = None, arrangement: str | None = None, pressures=(),
            overrides=(), fmax: float = 20.0, points: int = 801, measured_modes=None, fit_summary=None,
            draws: int = 200) -> PredictResult:
    """Modes (ω_n, ζ) and transmissibilities of one rig setup (`his predict`), of each config side by side
    where several are given (config files or RigConfigs; vehicle configs: `hiscli.api.vehicle`).  `pressures`
    are unit strings ("20 bar"), `measured_modes` a modal CSV to compare with, `fit_summary` a fit's
    summary.json whose parameters give the modes 95 % intervals (`draws` draws).  `.work` holds the
    predictions, the modes and the comparison; `.write(folder)` writes what the CLI writes."""
    from types import SimpleNamespace

    from hiscli.io.csvdata import read_modal_csv

    configs = list(configs) if isinstance(configs, list | tuple) else [configs]
    if not 0 < fmax <= 1000:
        raise InputError("--fmax", "must be in (0, 1000] Hz")
    given = {"--mass-config": mass_config is not None, "--arrangement": arrangement is not None,
             "--pressure": bool(pressures), "--measured-modes": measured_modes is not None,
             "--uncertainty": fit_summary is not None}
    if _vehicles(configs, given):  # vehicle topology configs (top-level `stations:`): hiscli.api.vehicle
        from hiscli.api.vehicle import predict_vehicles

        return predict_vehicles(configs, overrides, fmax, points)
    loaded = [rig_config(c, overrides) for c in configs]
    cfgs = [cfg for cfg, _ in loaded]
    labels = config_labels([path if path is not None else f"config{i + 1}"
                            for i, (_, path) in enumerate(loaded)])
    setups = [setup_from_options(cfg, mass_config, arrangement, pressures) for cfg in cfgs]
    measured = read_modal_csv(measured_modes) if measured_modes else None
    fitted = None
    if fit_summary is not None:
        from hiscli.study.uncertainty import fit_parameters

        fitted = fit_parameters(fit_summary)
    f_hz = np.linspace(0.0, fmax, points)[1:]  # ω > 0: the static limit is a separate row
    preds = [predict_setup(cfg, str(c), *setup, hz_to_rad(f_hz), fitted=fitted, draws=draws)
             for cfg, c, setup in zip(cfgs, configs, setups, strict=True)]
    uncertain = [u for pr in preds for u in pr.uncertain]
    first, mc0 = preds[0], setups[0][0]
    comparison = _compare(first.modes[first.modes.mean_pressure_bar == first.pressures[0] / 1e5],
                          measured, mc0) if measured else None
    several = len(configs) > 1
    inputs = [*(p for _, p in loaded[1:] if p is not None), *(f for f in (measured_modes, fit_summary) if f)]
    result = PredictResult(
        setup=PredictSetup(mass_config=mc0, arrangement=first.arrangement, mean_pressures_Pa=first.pressures),
        modes=first.setups[0].modes,
        measured_modes=comparison.to_dict(orient="records") if comparison is not None else None,
        setups=first.setups,
        uncertainty=[u.as_dict() for u in uncertain] or None,
        provenance=provenance(loaded[0][1], inputs, config_to_si_dict(cfgs[0])),
    )
    if several:
        result.configs = [
            ComparedConfig(file=str(c), label=label, mass_config=pr.mass_config,
                           arrangement=pr.arrangement, mean_pressures_Pa=pr.pressures, setups=pr.setups,
                           config_si=config_to_si_dict(cfg))
            for c, label, pr, cfg in zip(configs, labels, preds, cfgs, strict=True)]
    work = SimpleNamespace(predictions=preds, labels=labels, uncertain=uncertain, comparison=comparison,
                           modes=side_by_side(preds, labels) if several else first.modes,
                           measured_modes=measured_modes)
    result._work = work

    def files(tmp: Path, out: Path, figures: bool) -> None:
        caption = (f"Modes side by side: {', '.join(labels)}" if several
                   else f"Modes: mass config {mc0}, {first.arrangement}")
        write_table(work.modes, tmp / "modes", formats=("csv", "md"), caption=caption)
        for pred, label in zip(preds, labels, strict=True):
            pred.write_curves(tmp, label if several else None)
        first.curves[0].table().to_csv(tmp / "transmissibility.csv", index=False)  # the contract's file
        if comparison is not None:
            write_table(comparison, tmp / "modes_vs_measured", formats=("csv", "md"),
                        caption=f"Model against {measured_modes}, mass config {mc0}")
        if uncertain:
            pd.concat([u.table().assign(mean_pressure_bar=u.label["mean_pressure_Pa"] / 1e5)
                       for u in uncertain]).to_csv(tmp / "uncertainty.csv", index=False)
        if figures:
            _figure(preds, labels, uncertain, fmax, tmp, mc0)

    result._files = files
    return result


def _vehicles(configs: list, given: dict) -> bool:
    """Whether the configs are vehicle topology configs (all or none: InputError if mixed, or if a half-car
    rig's option is `given` for them)."""
    from hiscli.api.vehicle import check_vehicle_options
    from hiscli.config.topology import is_vehicle_config

    vehicle = [isinstance(c, str | Path) and is_vehicle_config(c) for c in configs]
    if not any(vehicle):
        return False
    if not all(vehicle):
        raise InputError(str(configs[vehicle.index(False)]), "is a half-car rig config; vehicle and rig "
                         "configs cannot be predicted together")
    check_vehicle_options(given)
    return True


def _figure(preds, labels, uncertain, fmax: float, tmp: Path, mc0: int) -> None:
    """transmissibility.png/.pdf: every config's curves (and the uncertainty bands)."""
    from hiscli.output.style import save
    from hiscli.plots.figures import plot_transmissibility

    several = len(preds) > 1
    curves = [c for pr in preds for c in pr.curves]
    names = [f"{label}: {n}" if several else n for pr, label in zip(preds, labels, strict=True)
             for n in pr.curve_labels]
    title = f"{' vs '.join(labels)}" if several else f"Mass config {mc0}, {preds[0].arrangement}"
    fig = plot_transmissibility(curves, names, title=title, fmax_hz=fmax, styles=_styles(preds))
    if uncertain:
        from hiscli.plots.study import add_bands

        add_bands(fig, uncertain)
    save(fig, tmp / "transmissibility")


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
