"""Each result's figure (`.plot()`): the function drawing it, by the class of the result."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hiscli.diagnosis.results import DiagnosisResult
from hiscli.fitting.results import FitForcedResult, FitFreeResult, VehicleFitFreeResult
from hiscli.fitting.vehicle_results import FitForcedVehicleResult
from hiscli.frf import FRF
from hiscli.io.results import ImportResult
from hiscli.model.results import PredictResult
from hiscli.plots import figures
from hiscli.report.results import ReportResult
from hiscli.study.results import StudyResult


def predict(r: PredictResult):
    return figures.plot_modes_vs_pressure(r.table(), title=f"Mass config {r.setup.mass_config}, "
                                                           f"{r.setup.arrangement}")


def fit_free(r: FitFreeResult):
    p = r.setup.mean_pressure_Pa
    return figures.plot_measured_modes(r.table(), title=f"Free vibration: {r.setup.arrangement}, "
                                                        f"{(p if p is not None else np.nan) / 1e5:g} bar")


def fit_free_vehicle(r: VehicleFitFreeResult):
    t = r.table().rename(columns={"omega_n_std": "omega_n_sem", "zeta_std": "zeta_sem"})
    t["recording"] = [Path(f).stem for f in t.file]
    return figures.plot_measured_modes(t, title=f"Free vibration: {r.vehicle}", by="recording")


def fit_forced(r: FitForcedResult):
    return figures.plot_kv_fits(r.table(), r.theory1.k_v, title=f"Theory 2 ({r.model or 'model'})")


def fit_forced_vehicle(r: FitForcedVehicleResult):
    """Each sweep's and the joint k_v of each valve group with its interval, against the config's."""
    t = r.table()
    if t.group.nunique() > 1:
        t["setup"] = t.setup + ": " + t.group
    one = next(iter(r.theory1.k_v.values())) if len(r.theory1.k_v) == 1 else None
    return figures.plot_kv_fits(t, one, title=f"Eq. 8 over every output: {r.vehicle or 'vehicle'}")


def diagnosis(r: DiagnosisResult):
    return figures.plot_candidates(r.table(), r.epsilon_before, r.epsilon_after, r.epsilon_noise,
                                   title=f"Diagnosis: {r.outcome}")


def import_(r: ImportResult):
    return figures.plot_spans(r.table(), title=f"{r.recording}: {len(r.members)} "
                                               f"{'events' if r.events is not None else 'steps'}")


def study(r: StudyResult):
    row = r.table().iloc[0]
    ok = (row.points or 0) - (row.failed or 0)
    return figures.plot_counts({"ok": ok, "failed": row.failed or 0, "computed": row.computed or 0,
                                "cached": row.cached or 0}, title=f"Study {r.study}")


def report(r: ReportResult):
    counts = r.table().command.value_counts(sort=False)
    return figures.plot_counts({str(k): int(v) for k, v in counts.items()},
                               title=f"Report of {r.results_dir}")


def transmissibility(t: FRF, axes=None, **kw):
    return figures.plot_transmissibility([t], axes=axes, **kw)


PLOTTERS = {PredictResult: predict, FitFreeResult: fit_free, VehicleFitFreeResult: fit_free_vehicle,
            FitForcedResult: fit_forced, FitForcedVehicleResult: fit_forced_vehicle,
            DiagnosisResult: diagnosis, ImportResult: import_, StudyResult: study, ReportResult: report,
            FRF: transmissibility}
