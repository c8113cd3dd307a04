r"""Theory 1 for any vehicle and the measured modes of `his fit-free VEHICLE.yaml REC...` (its typed result:
`hiscli.fitting.results.VehicleFitFreeResult`).

Measured modes.  Per recording and body mode, ω_n and ζ and their standard errors are those of the joint
fit of all its events (`hiscli.analysis.decay.vehicle.joint_fit`: one set of poles, the covariance of the
variable projection).  Where that fit cannot determine every body mode (`JointModes.problem`: at high
noise two close, heavily damped modes such as bounce and pitch), or determines one's ω_n less precisely
than the events' mean does (`_prefer_means`), the events' inverse-variance weighted
means stand in, their standard errors widened by the Birge ratio where the events scatter more than
their own errors say (a warning says so: an event's fit leaves out a mode too weak in it, which biases
its strong neighbour beyond those errors):

    x̄ = Σ w_i x_i / Σ w_i,  w_i = 1/se_i²,   se(x̄) = (Σ w_i)^(-1/2) · max(1, χ²/(n − 1))^(1/2),
    χ² = Σ w_i (x_i − x̄)²      (one event: its own se).

Theory 1, generalised.  Each `type: valve` component of the config is one valve group with one loss
coefficient k_v,g (every branch that names it shares it).  The k_v,g ≥ 0 are fitted so the vehicle
model's modes (`vehicle_from_config(...).modes()`, at each recording's circuit pressures) give the
measured damping ratios: bounded least squares (`hiscli.fitting.params.least_squares_fit`) on

    r_(rec, mode) = (ζ_model(rec, mode; k_v) − ζ_measured) / se(ζ_measured)

over every body mode (bounce, roll, pitch) identified in every recording with a finite standard error:
with one group and three modes it is a least squares over the modes, with three groups and three modes
an exact solve.  Intervals: from the Jacobian with σ = se(ζ), widened by the reduced χ² where it
exceeds 1 (as the half-car's Theory 1); warnings at the bounds and for ill-conditioning are the fit
report's.  The interval holds the measurement errors of ζ alone: a pole too weak for the decay fit to keep
biases its neighbour's ζ beyond them (on the post rig's decays of fullcar-roll-his, a roll-coupled pole
near 20 rad/s: roll ζ +0.15 %, k_v +0.3–0.5 %, about twice the interval's half-width).  ω_n is not
fitted (k_v barely moves it); the table compares it with the model's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from hiscli.errors import InputError
from hiscli.fitting.params import FitReport, Param, fit_verdict, least_squares_fit
from hiscli.fitting.results import MeasuredMode

BODY_MODES = ("bounce", "roll", "pitch")


# --- configs ---------------------------------------------------------------------------------------
def valve_groups(cfg) -> list[str]:
    """The config's valve components (each one group with one k_v), in the config's order."""
    return [name for name, c in cfg.components.items() if getattr(c, "type", None) == "valve"]


def with_setup(cfg, k_v: dict[str, float] | None = None, pressures: list[float] | None = None):
    """A copy of a VehicleConfig with valve groups' loss coefficients and circuits' mean pressures (Pa,
    gauge, one per circuit in the config's order) replaced."""
    update = {}
    if k_v:
        comps = dict(cfg.components)
        for name, v in k_v.items():
            comps[name] = comps[name].model_copy(update={"loss_coefficient": float(v)})
        update["components"] = comps
    if pressures is not None:
        update["circuits"] = {name: c.model_copy(update={"mean_pressure": float(p)})
                              for (name, c), p in zip(cfg.circuits.items(), pressures, strict=True)}
    return cfg.model_copy(update=update) if update else cfg


# --- measured modes --------------------------------------------------------------------------------
def weighted_estimate(x, se) -> tuple[float, float]:
    """(x̄, se(x̄)) of the module docstring; the plain mean and std/√n where an se is missing."""
    x, se = np.asarray(x, dtype=float), np.asarray(se, dtype=float)
    n = len(x)
    if not np.all(np.isfinite(se) & (se > 0)):
        return float(np.mean(x)), float(np.std(x, ddof=1) / np.sqrt(n)) if n > 1 else float("nan")
    w = 1.0 / se**2
    mean = float(np.sum(w * x) / np.sum(w))
    birge = float(np.sum(w * (x - mean) ** 2) / (n - 1)) if n > 1 else 1.0
    return mean, float(np.sqrt(max(1.0, birge) / np.sum(w)))


def measured_modes(res) -> dict[str, MeasuredMode]:
    """The body modes of one recording's decay result (`VehicleDecayResult`, module docstring)."""
    means = {}
    for mode in BODY_MODES:
        got = [f.modes[mode] for f in res.events if mode in f.modes]
        if got:
            wn, wn_se = weighted_estimate([m["omega_n"] for m in got], [m["omega_n_se"] for m in got])
            z, z_se = weighted_estimate([m["zeta"] for m in got], [m["zeta_se"] for m in got])
            means[mode] = MeasuredMode(omega_n_rad_s=wn, zeta=z, omega_n_std=wn_se, zeta_std=z_se,
                                       n_events=len(got), omega_n_sem=wn_se, zeta_sem=z_se)
    joint = getattr(res, "joint", None)
    if joint is None:
        return means
    _prefer_means(joint, means)
    out = dict(means)
    for mode in BODY_MODES:
        if joint.problem is None and mode in joint.modes:
            m = joint.modes[mode]
            out[mode] = MeasuredMode(omega_n_rad_s=m["omega_n"], zeta=m["zeta"], omega_n_std=m["omega_n_se"],
                                     zeta_std=m["zeta_se"], n_events=len(joint.events),
                                     omega_n_sem=m["omega_n_se"], zeta_sem=m["zeta_se"])
    return out


def _prefer_means(joint, means: dict[str, MeasuredMode]) -> None:
    """The joint fit made no result (`joint.problem`) where a body mode's ω_n is less precise in it than in
    the events' weighted mean.  The joint fit uses every event and should be the more precise; where it is
    not, its close poles trade against each other (bounce and pitch of fullcar-roll-his, one cycle each,
    from 12 pushes at 0.02 m/s² noise: joint errors 1–2 % and ω_n 1–3 % off where the means' are 0.1–0.3 %
    and within 0.5 %, seeds 5–10)."""
    if joint.problem is not None:
        return
    worse = [nm for nm, m in joint.modes.items()
             if nm in means and m["omega_n_se"] > means[nm].omega_n_std]
    if worse:
        joint.problem = (f"the joint fit of the {len(joint.events)} events determines {', '.join(worse)} "
                         "less precisely than the events' means (its close poles trade against each other)")


@dataclass
class VehicleModalData:
    """One recording's measured modes and the circuit pressures (Pa, per circuit) it was made at."""

    file: str
    pressures: list[float]
    modes: dict[str, MeasuredMode]


# --- Theory 1 --------------------------------------------------------------------------------------
@dataclass
class VehicleTheory1:
    """The fit of the valve groups' k_v to the measured ζ (module docstring)."""

    report: FitReport
    groups: list[str]
    config_kv: dict[str, float]
    used: list[tuple[str, str]]  # (file, mode) of each residual
    rows: list[dict] = field(default_factory=list)  # per (file, mode): measured, model, fitted

    def verdicts(self) -> dict[str, str]:
        rep, at = self.report, self.report.at_bound()
        return {g: fit_verdict(rep.params[g], g in at, rep.reduced_chi2(), rep.dof, True, f"k_v of {g}")
                for g in self.groups}

    def verdict(self) -> str:
        if not self.report.success:
            return f"unusable: the fit did not converge ({self.report.message})"
        return next((v for v in self.verdicts().values() if v != "ok"), "ok")

    def table(self) -> pd.DataFrame:
        return pd.DataFrame(self.rows)


def _model_modes(cfg, data: VehicleModalData, k_v: dict[str, float] | None):
    from hiscli.model.vehicle import vehicle_from_config

    return vehicle_from_config(with_setup(cfg, k_v, data.pressures)).modes()


def vehicle_theory1(cfg, data: list[VehicleModalData], source: str = "config") -> VehicleTheory1:
    """Fit every valve group's k_v ≥ 0 to the measured damping ratios of `data` (module docstring);
    `source` (the config file) names the config in messages."""
    groups = valve_groups(cfg)
    if not groups:
        raise InputError(f"{source}: components", "holds no valve (type: valve) for Theory 1 to fit")
    used = [(i, m) for i, d in enumerate(data) for m in BODY_MODES
            if m in d.modes and np.isfinite(d.modes[m].zeta_std or np.nan) and d.modes[m].zeta_std > 0]
    if not used:
        raise InputError(", ".join(d.file for d in data), "no body mode with a damping ratio and its "
                         "standard error to fit the valve groups to")
    config_kv = {g: float(cfg.components[g].loss_coefficient) for g in groups}

    def residual(values):
        modes = [_model_modes(cfg, d, values) for d in data]
        return np.array([(modes[i][m].zeta - data[i].modes[m].zeta) / data[i].modes[m].zeta_std
                         if m in modes[i] else np.nan for i, m in used])

    params = [Param(g, config_kv[g], 0.0, 1e13, scale=1e9) for g in groups]
    try:
        report = least_squares_fit(residual, params, sigma_known=True, widen=True, floor_step=True)
    except ValueError as e:  # scipy: "Residuals are not finite in the initial point."
        if "initial point" not in str(e):
            raise
        raise InputError(source, "the model with the config's loss coefficients lacks a body mode the "
                                 "recordings have (overdamped): start from a smaller damping") from None
    rows = []
    for i, d in enumerate(data):
        nominal, fitted = _model_modes(cfg, d, None), _model_modes(cfg, d, report.params)
        for m, meas in d.modes.items():
            rows.append({"file": d.file, "mode": m, "omega_n_measured": meas.omega_n_rad_s,
                         "omega_n_se": meas.omega_n_std, "omega_n_model": _get(nominal, m, "omega_n"),
                         "zeta_measured": meas.zeta, "zeta_se": meas.zeta_std,
                         "zeta_model": _get(nominal, m, "zeta"), "zeta_theory1": _get(fitted, m, "zeta"),
                         "n_events": meas.n_events, "in_fit": (i, m) in used})
    return VehicleTheory1(report, groups, config_kv, [(data[i].file, m) for i, m in used], rows)


def _get(modes, name: str, what: str) -> float:
    return float(getattr(modes[name], what)) if name in modes else float("nan")
