"""`fit_forced` on a vehicle topology config: the valve groups' k_v from post-rig stepped sines (format
version 3), Eq. 8 over every output of every sweep (`hiscli.fitting.vehicle_forced`); called by
`hiscli.api.fit_forced` for a config with `stations:`."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd

from hiscli.api._common import noop
from hiscli.config.topology import load_vehicle_config, refuse_effects, vehicle_config_to_si_dict
from hiscli.errors import InputError
from hiscli.fitting.vehicle_results import (
    FitForcedVehicleResult,
    VehicleForcedRecording,
    VehicleKvEpsilon,
    VehicleTheory2,
)
from hiscli.output.provenance import provenance
from hiscli.output.tables import write_table
from hiscli.units import hz_to_rad

OBJECTIVE = "Eq. 8 over every output (magnitudes against the reference displacement), all sweeps"
TABLE_CAPTION = ("Valve loss coefficients (kg s^-1 m^-4) fitted by Eq. 8 over every output, per sweep and "
                 "jointly, with the 95 % sandwich interval; epsilon_config at the config's (or --kv) k_v; "
                 "epsilon_noise the part that measurement noise explains")


def fit_forced_vehicle(config, recordings, *, kv: float | None = None, fmax: float = 20.0, overrides=(),
                       progress=noop, **unsupported) -> FitForcedVehicleResult:
    """Fit every valve group's k_v to the sweeps, each alone and all together.  `kv`: a k_v (SI) for every
    group to start from and compare with (default each group's config value)."""
    from hiscli.analysis.frf import unique_labels
    from hiscli.analysis.vehicle_sine import load_vehicle_frf
    from hiscli.fitting.vehicle_forced import config_kv, fit_vehicle_forced, valve_groups
    from hiscli.io.vehicle_format import station_positions

    flags = {"describing": "--describing-functions", "use_phase": "--use-phase", "free": "--free"}
    given = [flags.get(k, f"--{k.replace('_', '-')}") for k, v in unsupported.items() if v]
    if given:
        raise InputError(", ".join(given), "not available for a vehicle config (fit-forced on a vehicle fits "
                                           "its valve groups' k_v; --kv and --fmax apply)")
    path = Path(config) if isinstance(config, str | Path) else None
    cfg = load_vehicle_config(path, tuple(overrides)) if path else config
    refuse_effects(cfg, str(path or cfg.name), "his fit-forced")
    groups = valve_groups(cfg)
    if not groups:
        raise InputError(str(path or cfg.name), "the vehicle's circuits hold no valve component to fit")
    kv0 = config_kv(cfg, groups) if kv is None else dict.fromkeys(groups, float(kv))
    positions = station_positions(cfg)
    pitch = None if cfg.body.pitch_inertia is not None else False
    recordings = [Path(p) for p in recordings]
    datasets = []
    for p in recordings:
        progress(f"reading {p.name}")
        datasets.append(_check(load_vehicle_frf(p, positions, pitch=pitch, fmax_hz=fmax), cfg))
    labels = unique_labels(datasets)
    fits = []
    for d, label in zip(datasets, labels, strict=True):
        progress(f"Eq. 8: {label}")
        fits.append(fit_vehicle_forced(cfg, [d], groups, kv0, label=label))
    joint = None
    if len(datasets) > 1:
        progress("joint fit")
        joint = fit_vehicle_forced(cfg, datasets, groups, kv0, label="joint")
    best = joint or fits[0]
    result = FitForcedVehicleResult(
        vehicle=cfg.name, theory2=VehicleTheory2.from_fit(best),
        theory1=VehicleKvEpsilon(k_v=best.k_v_config, epsilon=best.epsilon_config),
        model="linear (vehicle_from_config)", objective=OBJECTIVE,
        recordings=[_recording(f, d, i, cfg) for i, (f, d) in enumerate(zip(fits, datasets, strict=True))],
        joint=VehicleTheory2.from_fit(joint) if joint else None,
        provenance=provenance(path, recordings, vehicle_config_to_si_dict(cfg)))
    result._work = SimpleNamespace(datasets=datasets, fits=fits, joint=joint, cfg=cfg)

    def files(tmp: Path, out: Path, figures: bool) -> None:
        write_table(result.table(), tmp / "valve_fits", formats=("csv", "md"), caption=TABLE_CAPTION)
        for i, (fit, d) in enumerate(zip(fits, datasets, strict=True)):
            curves_table(fit, d).to_csv(tmp / f"transmissibility_{_stem(i, d)}.csv", index=False)
            if figures:
                _figure(cfg, fit, d, fmax, tmp / f"fit_{_stem(i, d)}")

    result._files = files
    return result


def _check(d, cfg):
    """A sweep of this vehicle: its stations the config's (the name may differ: a warning, not an error)."""
    setup = d.vehicle_setup
    if list(setup.stations) != list(cfg.stations):
        raise InputError(d.source, f"root attribute stations ({', '.join(setup.stations)}) are not the "
                                   f"vehicle config's ({', '.join(cfg.stations)})")
    setup.circuit_pressures(list(cfg.circuits))  # the number of circuits must match
    return d


def _stem(i: int, d) -> str:
    return f"{i:02d}_{Path(d.source).stem}"


def _recording(fit, d, i: int, cfg) -> VehicleForcedRecording:
    return VehicleForcedRecording(
        **VehicleTheory2.from_fit(fit).dump(), file=str(d.source), setup=fit.label,
        drive_pattern=d.arrangement,
        circuit_pressures_Pa=d.vehicle_setup.circuit_pressures(list(cfg.circuits)), outputs=list(d.names),
        transmissibility_csv=f"transmissibility_{_stem(i, d)}.csv", steps_excluded=d.excluded,
        import_warnings=d.import_warnings)


def curves_table(fit, d) -> pd.DataFrame:
    """Per frequency: each output's measured |T|, its σ, the fitted (theory2) and the config's |T|."""
    t2, t1 = fit.curves["theory2"][0], fit.curves["config"][0]
    cols: dict[str, np.ndarray] = {"frequency_Hz": d.frequency_hz}
    for j, nm in enumerate(d.names):
        cols[nm] = d.magnitude[:, j]
        cols[f"{nm}_phase_deg"] = np.degrees(np.angle(d.complex_values[:, j]))
        cols[f"{nm}_std"] = d.sigma[:, j]
        cols[f"{nm}_theory2"] = np.abs(t2[:, j])
        cols[f"{nm}_config"] = np.abs(t1[:, j])
    return pd.DataFrame(cols)


def _figure(cfg, fit, d, fmax: float, stem: Path) -> None:
    """Measured against the fitted and the config's model on a dense axis, for the sweep's drive pattern."""
    from hiscli.fitting.vehicle_forced import VehicleFRFModel
    from hiscli.output.style import save
    from hiscli.plots.vehicle import plot_vehicle_fit

    model = VehicleFRFModel(cfg, d)
    common = Counter(tuple(sorted(p.items())) for p in d.drive_patterns).most_common(1)[0][0]
    g = np.array([dict(common).get(s, 0.0) for s in model.stations])
    dense = np.linspace(max(0.05, 0.5 * float(d.frequency_hz.min())), fmax, 300)
    G = np.broadcast_to(g, (dense.size, g.size))
    fitted, conf = model.at(fit.k_v, hz_to_rad(dense), G), model.at(fit.k_v_config, hz_to_rad(dense), G)
    kv = ", ".join(f"{k / 1e9:.4g}e9" for k in fit.k_v.values())
    kv0 = ", ".join(f"{k / 1e9:.4g}e9" for k in fit.k_v_config.values())
    save(plot_vehicle_fit(d, dense, fitted, conf, [f"fitted (k_v {kv})", f"config (k_v {kv0})"],
                          f"{cfg.name}: {fit.label}"), stem)
