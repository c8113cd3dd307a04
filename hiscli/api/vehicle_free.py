"""`fit_free` on vehicle topology configs: body modes from multi-station free decays (format version 3) and
Theory 1 for the config's valve groups (called by `hiscli.api.fit_free`; `hiscli.fitting.vehicle_free`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hiscli.api._common import noop
from hiscli.config.topology import load_vehicle_config, refuse_effects, vehicle_config_to_si_dict
from hiscli.errors import InputError
from hiscli.fitting.results import VehicleFitFreeResult, VehicleFreeRecording, VehicleTheory1Summary
from hiscli.fitting.vehicle_free import VehicleModalData, measured_modes, vehicle_theory1, with_setup
from hiscli.output.provenance import provenance
from hiscli.output.tables import write_table


def fit_free_vehicle(config, recordings, *, overrides=(), progress=noop) -> VehicleFitFreeResult:
    """Bounce, roll and pitch (ω_n, ζ, standard errors) of each version-3 free-decay recording of the
    config's vehicle, then every valve group's k_v fitted to the damping ratios.  `.work` holds the decay
    results, the measured modes and the Theory 1 fit; `.write(folder)` writes the modes table, Theory 1's
    table and the decay figures."""
    from types import SimpleNamespace

    cfg = load_vehicle_config(config, overrides)
    refuse_effects(cfg, str(config), "his fit-free")
    paths = [Path(p) for p in recordings]
    twice = next((p for i, p in enumerate(paths) if p.resolve() in {q.resolve() for q in paths[:i]}), None)
    if twice is not None:
        raise InputError(str(twice), "is given twice (its decays would count twice in Theory 1)")
    decays, data, summaries = [], [], []
    for p in paths:
        progress(p.name)
        rec = read_vehicle_decay(p, cfg)
        pressures = circuit_pressures(rec, cfg, p)
        res = analyse(rec, with_setup(cfg, None, pressures), str(p))
        modes = measured_modes(res)
        if not modes:
            raise InputError(str(p), "no event identified a body mode (bounce, roll or pitch)")
        decays.append((p, res))
        data.append(VehicleModalData(str(p), pressures, modes))
        summaries.append(VehicleFreeRecording(
            file=str(p), vehicle=rec.vehicle, circuit_pressures_Pa=pressures, modes=modes,
            impulse_stations=[e.impulse_station for e in rec.events],
            events=events_table(res).to_dict("records"), skipped=res.skipped, warnings=joint_warnings(res)))
    t1 = vehicle_theory1(cfg, data, str(config))
    result = VehicleFitFreeResult(kind="vehicle", vehicle=cfg.name, recordings=summaries,
                                  theory1=VehicleTheory1Summary.from_fit(t1),
                                  provenance=provenance(Path(config), paths, vehicle_config_to_si_dict(cfg)))
    table = t1.table()
    result._work = SimpleNamespace(decays=decays, modal_data=data, theory1=t1, modes=table)

    def files(tmp: Path, out: Path, figures: bool) -> None:
        write_table(table, tmp / "modes", formats=("csv", "md"),
                    caption="Body modes: measured (ω_n rad/s, ζ, standard errors), the model's with the "
                            "config's k_v and with Theory 1's")
        write_table(t1.report.table(), tmp / "theory1", formats=("csv", "md"),
                    caption="Theory 1: each valve group's k_v (kg s⁻¹ m⁻⁴)")
        for p, res in decays:
            events_table(res).to_csv(tmp / f"events_{p.stem}.csv", index=False)
        if figures:
            _figures(decays, tmp)

    result._files = files
    return result


def events_table(res):
    """Each event's own fit, one row per mode (the push's station as `impulse_station`)."""
    return res.table().rename(columns={"impulse_side": "impulse_station"})


def joint_warnings(res) -> list[str]:
    """What the user must know of the joint fit: that it failed and the events' means stand in."""
    if res.joint is None or res.joint.problem is None:
        return []
    return [f"{res.joint.problem}; the modes are the events' weighted means, whose errors leave out the "
            "bias of a mode too weak in some pushes"]


def read_vehicle_decay(path: Path, cfg):
    """A version-3 free-decay recording of the config's vehicle (InputError, one line, otherwise)."""
    from hiscli.api.options import read_any_recording
    from hiscli.io.vehicle_format import VehicleRecording

    if path.suffix.lower() == ".csv":
        raise InputError(str(path), "a vehicle config's fit-free reads version-3 free-decay HDF5 recordings, "
                                    "not a modal CSV")
    rec = read_any_recording(path, "free-decay")
    if not isinstance(rec, VehicleRecording):
        raise InputError(str(path), "is a half-car rig recording (format version 1 or 2); a vehicle config "
                                    f"({cfg.name!r}) needs version-3 recordings of its stations")
    if rec.vehicle != cfg.name:
        raise InputError(str(path), f"records vehicle {rec.vehicle!r}, not the config's {cfg.name!r}")
    if set(rec.stations) != set(cfg.stations):
        raise InputError(str(path), f"has stations {', '.join(rec.stations)}; the config's are "
                                    f"{', '.join(cfg.stations)}")
    return rec


def circuit_pressures(rec, cfg, path: Path) -> list[float]:
    """Each circuit's mean pressure (Pa, gauge) in the recording: `circuit_pressures_Pa`, else
    `mean_pressure_Pa` for all."""
    given = getattr(rec, "circuit_pressures_Pa", None)
    if given is not None:
        if len(given) != len(cfg.circuits):
            raise InputError(f"{path}: circuit_pressures_Pa", f"holds {len(given)} pressures; the config has "
                                                               f"{len(cfg.circuits)} circuits")
        return [float(p) for p in given]
    return [float(rec.mean_pressure_Pa)] * len(cfg.circuits)


def analyse(rec, cfg, where: str):
    """The recording's decays fitted (`analyse_vehicle_decay`), poles named by the model's modes."""
    from hiscli.analysis.decay.vehicle import ReferenceMode, VehicleLayout, analyse_vehicle_decay
    from hiscli.model.vehicle import vehicle_from_config

    v = vehicle_from_config(cfg)
    nb = v.n_body
    ref = tuple(ReferenceMode(m.name, m.s, np.asarray(m.shape)[:nb]) for m in v.modes().modes)
    layout = VehicleLayout(v.stations, v.x, v.y, np.diag(v.M)[:nb], ref)
    return analyse_vehicle_decay(rec.events, rec.sample_rate_Hz, list(rec.channels), layout, where,
                                 import_warnings=rec.attrs.get("import_warnings") or ())


def _figures(decays: list, tmp: Path) -> None:
    from hiscli.output.style import save
    from hiscli.plots.figures import plot_decays

    for p, res in decays:
        coordinates = res.events[0].channels if res.events else ("bounce", "roll")
        joint = res.joint.modes if res.joint is not None and res.joint.problem is None else {}
        said = ", ".join(f"{k} {m['omega_n']:.3g} rad/s, ζ {100 * m['zeta']:.3g} %" for k, m in joint.items())
        title = f"{p}; all events jointly: {said}" if joint else str(p)
        save(plot_decays(res, title=title, channels=coordinates), tmp / f"decays_{p.stem}")
