"""`his diagnose VEHICLE.yaml REC...`: the half-car's workflow (`workflow`) on a vehicle's post-rig sweeps,
through the vehicle's model adapter (`vehicle.VehicleModels`); the selector and the outcome rules unchanged.
The model curves are kept on the sweeps' own frequencies (`curves`: per sweep, before and after)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import pandas as pd

from hiscli.diagnosis.data import DiagnosisData
from hiscli.diagnosis.diagnostics import remainder, residual_map
from hiscli.diagnosis.outcomes import REMAINDER_RED_CHI2
from hiscli.diagnosis.selection import Selector
from hiscli.diagnosis.vehicle import VehicleModels, vehicle_hold_out, vehicle_library
from hiscli.diagnosis.workflow import Diagnosis, unconfirmed
from hiscli.errors import InputError


def load_vehicle_inputs(cfg, paths: Sequence[Path], fmax_hz: float, progress: Callable[[str], None]
                        ) -> tuple[list, list[str]]:
    """The stepped-sine sweeps of `paths` as vehicle FRFData (their stations the config's), and the warnings
    for the recordings left out (free decays: not yet modal targets of a vehicle diagnosis)."""
    from hiscli.analysis.vehicle_sine import load_vehicle_frf
    from hiscli.io.recording import read_recording
    from hiscli.io.vehicle_format import VehicleRecording, station_positions

    positions = station_positions(cfg)
    pitch = None if cfg.body.pitch_inertia is not None else False
    frf, warnings = [], []
    for p in map(Path, paths):
        progress(f"reading {p.name}")
        if p.suffix.lower() not in (".h5", ".hdf5"):
            raise InputError(str(p), "expected a vehicle recording (.h5, format version 3)")
        rec = read_recording(p)
        if isinstance(rec, VehicleRecording) and rec.kind == "free-decay":
            warnings.append(f"left out {p.name}: free decays are not used by a vehicle diagnosis yet")
            continue
        d = load_vehicle_frf(p, positions, pitch=pitch, fmax_hz=fmax_hz)
        if list(d.vehicle_setup.stations) != list(cfg.stations):
            raise InputError(str(p), f"root attribute stations ({', '.join(d.vehicle_setup.stations)}) are "
                                     f"not the vehicle config's ({', '.join(cfg.stations)})")
        d.vehicle_setup.circuit_pressures(list(cfg.circuits))  # refuses a count of circuits not the config's
        if d.amplitude_m is None:
            raise InputError(str(p), "needs the drive amplitude of its steps")
        frf.append(d)
    if not frf:
        raise InputError(", ".join(map(str, paths)), "a diagnosis needs at least one stepped-sine sweep")
    return frf, warnings


def run_vehicle_diagnosis(cfg, paths: Sequence[Path], progress: Callable[[str], None] | None = None,
                          fmax_hz: float = 20.0, jobs: int | None = None) -> Diagnosis:
    """The selection on a vehicle's sweeps (candidates `vehicle.vehicle_library`), its outcome and
    evidence as a `workflow.Diagnosis` (no measurement-chain candidates, no modal targets)."""
    progress = progress or (lambda msg: None)
    frf, warnings = load_vehicle_inputs(cfg, paths, fmax_hz, progress)
    split, note = vehicle_hold_out(frf)
    data = DiagnosisData(frf=frf, split=split, processed=[None] * len(frf))
    sel = Selector(cfg, data, vehicle_library(cfg), progress=progress, jobs=jobs, models=VehicleModels(cfg))
    found = sel.run()
    recommendation = ""
    if "test" not in split:
        warnings.append("no sweep could be held out, so no effect can be named with confidence")
        if found.outcome != "none":
            found = unconfirmed(found, sel.library)
        recommendation = "sweeps at a second drive pattern or at other circuit pressures, so that whole " \
                         "sweeps can be held out"
    elif found.outcome == "ambiguous":
        recommendation = "sweeps at a second drive amplitude and at other circuit pressures"
    elif found.outcome in ("unexplained", "partial"):
        recommendation = "inspect the remainder's bands on the residual map"
    progress("model curves and tables")
    before, after = sel.curves(found.baseline_state, "all"), sel.curves(found.state, "all")
    res_after = residual_map(data, after)
    rem = remainder(res_after, REMAINDER_RED_CHI2) if found.outcome in ("partial", "unexplained") else []
    empty = pd.DataFrame()
    return Diagnosis(
        outcome=found.outcome, named=list(found.named), selection=found, library=sel.library, data=data,
        hold_out_note=note, residual_before=residual_map(data, before), residual_after=res_after,
        peaks=empty, distortion=empty, zeta_trend=empty,
        curves={"nominal": before, "augmented": after}, dense_f=frf[0].frequency_hz,
        config_after=sel.models.config(found.state, cfg, sel.library), recommendation=recommendation,
        warnings=warnings, effects={n: sel.library[n].to_effect(found.state.effects[n]) for n in found.named},
        remainder=rem)
