"""The result of `his fit-forced VEHICLE.yaml REC...` (a vehicle on a post rig), as summary.json has it.

`theory2`: each valve group's k_v (kg s⁻¹ m⁻⁴) with its 95 % interval, ε (Eq. 8 over every output),
the ε that noise explains, the reduced χ² and the verdict; `k_v` and `k_v_ci95` are also given directly when
the vehicle has one valve group, as the half-car's `theory2` has them.  `theory1`: the config's (or
`--kv`) k_v and its ε on the same data.  One entry per recording with its own fit and files.
"""

from __future__ import annotations

from typing import Literal

import pandas as pd
from pydantic import Field

from hiscli.fitting.results import sweeps_warnings
from hiscli.results import Record, Result


class ValveGroupFit(Record):
    """One valve group (a `type: valve` component and every valve of its name)."""

    k_v: float | None = None
    k_v_ci95: list[float | None] | None = None
    se_ln_k_v: float | None = None  # standard error of ln k_v
    k_v_config: float | None = None  # the value compared with: the config's, or --kv


class VehicleTheory2(Record):
    k_v: float | None = None  # the one group's, when there is one
    k_v_ci95: list[float | None] | None = None
    groups: dict[str, ValveGroupFit] = {}
    epsilon: float | None = None
    epsilon_noise: float | None = None
    reduced_chi2: float | None = None
    dof: int | None = None
    interval_method: str | None = None
    verdict: str | None = None
    correlation: list[list[float | None]] | None = None
    per_recording: list[dict] | None = None
    warnings: list[str] = []
    label: str | None = None

    @classmethod
    def from_fit(cls, fit) -> VehicleTheory2:
        """From a `hiscli.fitting.vehicle_forced.VehicleForcedFit`."""
        groups = {g: ValveGroupFit(k_v=fit.k_v[g], k_v_ci95=list(fit.ci[g]), se_ln_k_v=fit.se_ln[g],
                                   k_v_config=fit.k_v_config[g]) for g in fit.groups}
        one = groups[fit.groups[0]] if len(groups) == 1 else None
        return cls(k_v=one.k_v if one else None, k_v_ci95=one.k_v_ci95 if one else None, groups=groups,
                   epsilon=fit.epsilon, epsilon_noise=fit.epsilon_noise, reduced_chi2=fit.reduced_chi2,
                   dof=fit.dof, interval_method=fit.interval_method, verdict=fit.verdict,
                   correlation=fit.correlation, per_recording=fit.per_data, warnings=fit.warnings,
                   label=fit.label)


class VehicleKvEpsilon(Record):
    k_v: dict[str, float] = {}
    epsilon: float | None = None


class VehicleForcedRecording(VehicleTheory2):
    """One sweep's own fit, its setup and the file written for it."""

    file: str | None = None
    setup: str | None = None
    drive_pattern: str | None = None
    circuit_pressures_Pa: dict[str, float] = {}
    outputs: list[str] = []
    transmissibility_csv: str | None = None
    steps_excluded: list[dict] = []
    import_warnings: list[str] = []


class FitForcedVehicleResult(Result):
    command: Literal["fit-forced"] = "fit-forced"
    vehicle: str | None = None
    theory2: VehicleTheory2 = Field(default_factory=VehicleTheory2)  # the joint fit, or the one sweep's
    theory1: VehicleKvEpsilon = Field(default_factory=VehicleKvEpsilon)
    model: str | None = None
    objective: str | None = None
    recordings: list[VehicleForcedRecording] = []
    joint: VehicleTheory2 | None = None

    def all_warnings(self) -> list[str]:
        return sweeps_warnings(self.recordings, self.joint)

    def table(self) -> pd.DataFrame:
        """One row per (sweep, then the joint fit; valve group): k_v with its 95 % interval, ε at it and at
        the config's k_v, the noise's ε, the reduced χ² and the verdict."""
        fits = [(r.file, r.setup, r) for r in self.recordings]
        if self.joint is not None:
            fits.append(("joint", "joint", self.joint))
        rows = []
        for file, setup, f in fits:
            eps1 = {d.get("source"): d.get("epsilon_config") for d in f.per_recording or []}
            eps_config = eps1.get(file) if file != "joint" else self.theory1.epsilon
            for g, v in f.groups.items():
                lo, hi = v.k_v_ci95 or (None, None)
                rows.append({"recording": file, "setup": setup, "group": g, "k_v": v.k_v, "k_v_lo95": lo,
                             "k_v_hi95": hi, "k_v_config": v.k_v_config, "epsilon": f.epsilon,
                             "epsilon_config": eps_config, "epsilon_noise": f.epsilon_noise,
                             "reduced_chi2": f.reduced_chi2, "verdict": f.verdict})
        return pd.DataFrame(rows, columns=["recording", "setup", "group", "k_v", "k_v_lo95", "k_v_hi95",
                                           "k_v_config", "epsilon", "epsilon_config", "epsilon_noise",
                                           "reduced_chi2", "verdict"])
