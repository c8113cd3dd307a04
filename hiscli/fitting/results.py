"""The results of `his fit-free` (Theory 1; on a vehicle too) and `his fit-forced` (Theory 2, Eq. 8), as
summary.json has them.

Loss coefficients k_v in kg s⁻¹ m⁻⁴, ε (Eq. 8) dimensionless, pressures gauge in Pa, ω_n in rad/s.
"""

from __future__ import annotations

from typing import Literal

import pandas as pd
from pydantic import Field

from hiscli.results import Record, Result


def _opt(x) -> float | None:
    return None if x is None else float(x)


class FitReportSummary(Record):
    """A least-squares fit (`hiscli.fitting.params.FitReport`): values, standard errors, correlation."""

    params: dict[str, float | None] = {}
    stderr: dict[str, float | None] = {}
    correlation: list[list[float | None]] | None = None
    warnings: list[str] = []

    @classmethod
    def from_report(cls, rep) -> FitReportSummary:
        return cls.model_validate(rep.as_dict())


# --------------------------------------------------------------------------------------------- fit-free
class FreeSetup(Record):
    arrangement: str | None = None
    mean_pressure_Pa: float | None = None


class MeasuredMode(Record):
    """A mode fitted to free decays (mean over events) or read from a modal CSV."""

    omega_n_rad_s: float | None = None
    zeta: float | None = None
    omega_n_std: float | None = None
    zeta_std: float | None = None
    n_events: int | None = None  # free decays only
    omega_n_sem: float | None = None  # standard error of the mean over events
    zeta_sem: float | None = None


class FreeRecording(Record):
    file: str | None = None
    mass_config: int | str | None = None
    modes: dict[str, MeasuredMode] = {}
    events: list[dict] | None = None  # per impulse (free decays)
    import_warnings: list[str] = []  # the recording's: the warnings of the `his import` that made it


class MassConfigKv(Record):
    k_v_cyl: float | None = None
    k_v_acc: float | None = None
    warnings: list[str] = []


class Theory1Summary(Record):
    """Theory 1: k_v,cyl and k_v,acc that reproduce the measured damping ratios (joint over mass configs)."""

    k_v_cyl: float | None = None
    k_v_acc: float | None = None
    stderr: dict[str, float | None] = {}
    ci95: dict[str, list[float | None]] = {}
    interval_method: str | None = None
    reduced_chi2: float | None = None
    per_mass_config: dict[str, MassConfigKv] = {}
    config_k_v: dict[str, float | None] | None = None
    verdict: str | None = None
    warnings: list[str] = []

    @property
    def k_v_cyl_se(self) -> float | None:
        return self.stderr.get("k_v_cyl")

    @property
    def k_v_acc_se(self) -> float | None:
        return self.stderr.get("k_v_acc")

    @property
    def config_kv(self) -> tuple[float | None, float | None] | None:
        """(k_v,cyl, k_v,acc) the config holds."""
        c = self.config_k_v
        return (c.get("k_v_cyl"), c.get("k_v_acc")) if c else None

    @classmethod
    def from_result(cls, t1) -> Theory1Summary:
        """From a `hiscli.fitting.modal.Theory1Result`."""
        from hiscli.fitting.modal import verdict

        rep = t1.joint.report
        per = {str(mc): MassConfigKv(**f.report.params, warnings=f.report.warnings)
               for mc, f in t1.per_config.items()}
        return cls(k_v_cyl=rep.params["k_v_cyl"], k_v_acc=rep.params["k_v_acc"],
                   stderr=dict(zip(rep.names, map(float, rep.stderr), strict=True)),
                   ci95={k: list(v) for k, v in rep.ci95().items()}, interval_method=rep.interval_method,
                   reduced_chi2=rep.reduced_chi2(), per_mass_config=per, config_k_v=t1.config_kv,
                   verdict=verdict(rep), warnings=t1.warnings + rep.warnings)


class FitFreeResult(Result):
    command: Literal["fit-free"] = "fit-free"
    setup: FreeSetup = Field(default_factory=FreeSetup)
    recordings: list[FreeRecording] = []
    theory1: Theory1Summary = Field(default_factory=Theory1Summary)
    calibration: FitReportSummary | None = None

    @property
    def files(self) -> list[str]:
        return list(dict.fromkeys(r.file for r in self.recordings if r.file))

    def all_warnings(self) -> list[str]:
        """Theory 1's warnings, then each mass config's not already said."""
        out = list(self.theory1.warnings)
        for mc, v in self.theory1.per_mass_config.items():
            out += [f"mass config {mc}: {w}" for w in v.warnings if w not in out]
        return out

    def table(self) -> pd.DataFrame:
        """One row per (mass config, mode): measured ω_n and ζ with their spreads, and that mass config's
        Theory 1 k_v,cyl and k_v,acc."""
        rows = []
        for r in self.recordings:
            kv = self.theory1.per_mass_config.get(str(r.mass_config), MassConfigKv())
            for name, m in r.modes.items():
                rows.append({"mass_config": r.mass_config, "mode": name, "omega_n_rad_s": m.omega_n_rad_s,
                             "omega_n_sem": m.omega_n_sem, "zeta": m.zeta, "zeta_sem": m.zeta_sem,
                             "n_events": m.n_events, "k_v_cyl": kv.k_v_cyl, "k_v_acc": kv.k_v_acc})
        return pd.DataFrame(rows, columns=["mass_config", "mode", "omega_n_rad_s", "omega_n_sem", "zeta",
                                           "zeta_sem", "n_events", "k_v_cyl", "k_v_acc"])


# ------------------------------------------------------------------------------------------- fit-forced
class KvEpsilon(Record):
    k_v: float | None = None
    epsilon: float | None = None


class Theory2Summary(Record):
    """An Eq. 8 fit of k_v (`hiscli.fitting.forced.Theory2Fit`), with its interval and noise ε."""

    k_v: float | None = None
    epsilon: float | None = None
    k_v_ci95: list[float | None] | None = None
    verdict: str | None = None
    interval_method: str | None = None
    reduced_chi2: float | None = None
    k_v_profile_ci95: list[float | None] | None = None
    profile_note: str | None = None
    epsilon_noise: float | None = None
    noise_source: str | None = None
    theory1: KvEpsilon | None = None  # Theory 1's k_v and ε on the same data
    per_recording: list[dict] | None = None
    warnings: list[str] = []
    label: str | None = None

    @classmethod
    def from_fit(cls, fit, headline: bool = False) -> Theory2Summary:
        """From a `Theory2Fit`; `headline`: the contract's `theory2` (no Theory 1, per-recording parts)."""
        from hiscli.fitting.forced import PROFILE_NOTE

        out = dict(k_v=fit.k_v, epsilon=fit.epsilon, k_v_ci95=list(fit.ci), verdict=fit.verdict,
                   interval_method=fit.interval_method,
                   k_v_profile_ci95=list(fit.ci_profile) if fit.ci_profile else None,
                   profile_note=PROFILE_NOTE, epsilon_noise=_opt(fit.noise_epsilon),
                   noise_source=fit.noise_source)
        if headline:
            return cls(**out)
        return cls(**out, reduced_chi2=fit.reduced_chi2,
                   theory1=KvEpsilon(k_v=fit.k_v_theory1, epsilon=fit.epsilon_theory1),
                   per_recording=fit.per_data, warnings=fit.warnings, label=fit.label)

    @property
    def ci(self) -> tuple[float, float] | None:
        ci = [c for c in (self.k_v_ci95 or []) if c is not None]
        return (ci[0], ci[1]) if len(ci) == 2 else None


class ForcedRecording(Theory2Summary):
    """One recording's own fit, with where it came from and the files written for it."""

    file: str | None = None
    setup: str | None = None
    arrangement: str | None = None
    mean_pressure_Pa: float | None = None
    mass_config: int | str | None = None
    transmissibility_csv: str | None = None
    measured_csv: str | None = None
    steps_excluded: list[dict] = []
    broadband: dict | None = None
    import_warnings: list[str] = []  # the recording's: the warnings of the `his import` that made it


class FitForcedResult(Result):
    command: Literal["fit-forced"] = "fit-forced"
    theory2: Theory2Summary = Field(default_factory=Theory2Summary)  # the joint fit, or the one recording's
    theory1: KvEpsilon = Field(default_factory=KvEpsilon)  # the config's (or --kv) k_v on the same data
    model: str | None = None
    objective: str | None = None
    recordings: list[ForcedRecording] = []
    joint: Theory2Summary | None = None
    free_fit: FitReportSummary | None = None

    def all_warnings(self) -> list[str]:
        return sweeps_warnings(self.recordings, self.joint)

    def table(self) -> pd.DataFrame:
        """One row per recording (then the joint fit): Theory 2 k_v with its 95 % interval, ε, Theory 1 ε
        and the ε noise alone explains."""
        fits = [(r.file, r.setup, r) for r in self.recordings]
        if self.joint is not None:
            fits.append(("joint", "joint", self.joint))
        rows = []
        for file, setup, f in fits:
            lo, hi = f.ci or (None, None)
            rows.append({"recording": file, "setup": setup, "k_v": f.k_v, "k_v_lo95": lo, "k_v_hi95": hi,
                         "epsilon": f.epsilon, "epsilon_theory1": f.theory1.epsilon if f.theory1 else None,
                         "epsilon_noise": f.epsilon_noise})
        return pd.DataFrame(rows, columns=["recording", "setup", "k_v", "k_v_lo95", "k_v_hi95", "epsilon",
                                           "epsilon_theory1", "epsilon_noise"])


# ------------------------------------------------------------------------------------ fit-free, vehicles
class VehicleFreeRecording(Record):
    """One recording of a vehicle: its body modes (ω_n, ζ and their standard errors, `omega_n_std` and
    `zeta_std`; `hiscli.fitting.vehicle_free`), the pushed stations, the per-event table, the events left
    out and warnings."""

    file: str | None = None
    vehicle: str | None = None
    circuit_pressures_Pa: list[float] = []
    modes: dict[str, MeasuredMode] = {}
    impulse_stations: list[str] = []
    events: list[dict] | None = None
    skipped: list[str] = []
    warnings: list[str] = []


class VehicleTheory1Summary(Record):
    """Theory 1 of a vehicle: each valve group's k_v (kg s⁻¹ m⁻⁴), its standard error and 95 % interval,
    the config's value, the modes the fit used (`file:mode`), the verdict and the fit's warnings."""

    k_v: dict[str, float] = {}
    stderr: dict[str, float | None] = {}
    ci95: dict[str, list[float | None]] = {}
    config_k_v: dict[str, float | None] | None = None
    modes_used: list[str] = []
    interval_method: str | None = None
    reduced_chi2: float | None = None
    verdict: str | None = None
    warnings: list[str] = []

    @classmethod
    def from_fit(cls, t1) -> VehicleTheory1Summary:
        """From a `hiscli.fitting.vehicle_free.VehicleTheory1`."""
        rep = t1.report
        return cls(k_v=rep.params, stderr=dict(zip(rep.names, map(float, rep.stderr), strict=True)),
                   ci95={k: list(v) for k, v in rep.ci95().items()}, config_k_v=t1.config_kv,
                   modes_used=[f"{f}:{m}" for f, m in t1.used], interval_method=rep.interval_method,
                   reduced_chi2=rep.reduced_chi2(), verdict=t1.verdict(), warnings=list(rep.warnings))


class VehicleFitFreeResult(Result):
    """`his fit-free VEHICLE.yaml REC...`: the recordings' body modes and Theory 1's valve groups."""

    command: Literal["fit-free"] = "fit-free"
    kind: Literal["vehicle"]  # required: it tells this result from the half-car's (`report.summaries`)
    vehicle: str | None = None
    recordings: list[VehicleFreeRecording] = []
    theory1: VehicleTheory1Summary = Field(default_factory=VehicleTheory1Summary)

    @property
    def files(self) -> list[str]:
        return list(dict.fromkeys(r.file for r in self.recordings if r.file))

    def all_warnings(self) -> list[str]:
        """Each recording's (the joint fit's), then Theory 1's."""
        return [f"{r.file}: {w}" for r in self.recordings for w in r.warnings] + list(self.theory1.warnings)

    def table(self) -> pd.DataFrame:
        """One row per (recording, mode): ω_n and ζ with their standard errors."""
        rows = [{"file": r.file, "mode": name, "omega_n_rad_s": m.omega_n_rad_s, "omega_n_std": m.omega_n_std,
                 "zeta": m.zeta, "zeta_std": m.zeta_std, "n_events": m.n_events}
                for r in self.recordings for name, m in r.modes.items()]
        return pd.DataFrame(rows, columns=["file", "mode", "omega_n_rad_s", "omega_n_std", "zeta", "zeta_std",
                                           "n_events"])


def sweeps_warnings(recordings, joint) -> list[str]:
    """Each sweep's fit's warnings, then the joint fit's, each said once (a fit-forced result's, the
    half-car's and a vehicle's alike)."""
    said = [w for r in recordings for w in r.warnings] + (joint.warnings if joint else [])
    return list(dict.fromkeys(said))
