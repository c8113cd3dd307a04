r"""Theory 2 for any vehicle: the loss coefficients of the config's valve groups from post-rig sweeps.

Eq. 8 generalised: over every output o (body bounce, roll, pitch, each wheel; `FRFData.names`) of every
frequency i of every sweep d,

    ε = (1/n) Σ_d Σ_i Σ_o [ |T^t_o(f_i)| − |T^e_o(f_i)| ]²,      n = Σ_d n_d,

T^t = `vehicle_from_config(cfg with the groups' k_v and the sweep's circuit pressures).frf(ω)` projected
on the step's drive pattern g (H(jω) g: displacements per unit reference displacement), T^e measured
(`analysis.vehicle_sine`).  A valve group is one `type: valve` component of the config that a branch or
an accumulator uses: all valves of that name share its k_v.  The k_v are found by bounded least squares
(`fitting.params.least_squares_fit`) on the Eq. 9 differences.

Interval (the honest one of `fitting.forced.kv_interval`, for p groups): with J = ∂|T|/∂ln k_v (central
differences) and the data's covariance S_i of the outputs' |T| at each frequency (they share the reference's
and the body channels' errors: `analysis.vehicle_sine`), the sandwich covariance of the unweighted estimator

    Cov(ln k̂) = (Σ J_iᵀJ_i)⁻¹ (Σ J_iᵀ S_i J_i) (Σ J_iᵀJ_i)⁻¹ × max(1, χ²_ν/ν),

χ²_ν = Σ r_iᵀ S_i⁻¹ r_i of the generalised least-squares fit (one Gauss-Newton step from k̂) over
ν = m − p; each group's 95 % interval is k̂ exp(±1.96 SE).  (With diag σ² instead of S_i the intervals
covered 179 of 200 seeded synthetic sweeps, 89.5 %: the reference's error, common to every output of a
step, moves them together.)  ε_noise = (1/n) Σ σ² is the ε that measurement noise alone explains.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from hiscli.analysis.frf import FRFData
from hiscli.distributions import norm_ppf
from hiscli.errors import InputError
from hiscli.fitting.params import Param, fit_verdict, least_squares_fit
from hiscli.model.vehicle import vehicle_from_config

H_LN = 1e-3  # central-difference step in ln k_v


def valve_groups(cfg) -> list[str]:
    """The valve components (`type: valve`) a branch or an accumulator of `cfg` uses, in config order."""
    used = {e for c in cfg.circuits.values() for b in c.branches for e in b.elements}
    used |= {c.accumulator.valve for c in cfg.circuits.values() if c.accumulator and c.accumulator.valve}
    return [n for n, c in cfg.components.items() if getattr(c, "type", None) == "valve" and n in used]


def config_kv(cfg, groups: Sequence[str]) -> dict[str, float]:
    return {g: float(cfg.components[g].loss_coefficient) for g in groups}


def with_valves(cfg, values: Mapping[str, float], pressures: Mapping[str, float] | None = None):
    """A copy of the VehicleConfig with each named valve's loss coefficient and (optionally) each circuit's
    mean pressure set; the original is not changed."""
    comps = dict(cfg.components)
    for name, kv in values.items():
        comps[name] = comps[name].model_copy(update={"loss_coefficient": float(kv)})
    update: dict = {"components": comps}
    if pressures:
        update["circuits"] = {n: c.model_copy(update={"mean_pressure": float(pressures[n])})
                              for n, c in cfg.circuits.items()}
    return cfg.model_copy(update=update)


class VehicleFRFModel:
    """The model's transmissibilities at one sweep's frequencies and drive patterns, for valve k_v values."""

    def __init__(self, cfg, data: FRFData):
        if data.drive_patterns is None or data.vehicle_setup is None:
            raise InputError(data.source, "is not a vehicle sweep (format version 3)")
        self.data = data
        self.pressures = data.vehicle_setup.circuit_pressures(list(cfg.circuits))
        for name, p in self.pressures.items():
            acc = cfg.circuits[name].accumulator
            if acc is not None and p <= acc.precharge:
                raise InputError(data.source, f"circuit {name} at {p / 1e5:g} bar (the recording's mean "
                                              f"pressure) is at or below its accumulator precharge "
                                              f"({acc.precharge / 1e5:g} bar): the diaphragm is bottomed")
        self.cfg = with_valves(cfg, {}, self.pressures)
        dof = vehicle_from_config(self.cfg).dof
        missing = [nm for nm in data.names if nm not in dof]
        if missing:
            raise InputError(data.source, f"output {missing[0]} is not a coordinate of the vehicle model "
                                          f"({', '.join(dof)})")
        stations = list(cfg.stations)
        self.gains = np.array([[p.get(s, 0.0) for s in stations] for p in data.drive_patterns])
        self.stations = stations

    def transmissibility(self, values: Mapping[str, float]) -> np.ndarray:
        """(n, k) complex T of `data.names` at the data's frequencies."""
        return self.at(values, self.data.omega, self.gains)

    def at(self, values: Mapping[str, float], omega: np.ndarray, gains: np.ndarray) -> np.ndarray:
        """(n, k) complex T of `data.names` on any axis `omega` with gains (n, nstation) per frequency."""
        veh = vehicle_from_config(with_valves(self.cfg, values))
        Hg = np.einsum("nds,ns->nd", veh.frf(omega), gains)
        cols = [veh.dof.index(nm) for nm in self.data.names]
        return Hg[:, cols]

    def outputs(self, values: Mapping[str, float]) -> np.ndarray:
        return np.abs(self.transmissibility(values))


@dataclass
class VehicleForcedFit:
    """Eq. 8 fit of the valve groups' k_v over one or several vehicle sweeps."""

    groups: list[str]
    k_v: dict[str, float]
    ci: dict[str, tuple[float, float]]
    se_ln: dict[str, float]
    k_v_config: dict[str, float]
    epsilon: float
    epsilon_config: float
    epsilon_noise: float
    reduced_chi2: float
    dof: int
    interval_method: str
    verdict: str
    per_data: list[dict]
    warnings: list[str] = field(default_factory=list)
    label: str = ""
    curves: dict = field(default_factory=dict)  # "theory2", "config": complex T (n, k) per data set
    correlation: list[list[float]] | None = None


def eq8(models: Sequence[VehicleFRFModel], values: Mapping[str, float]) -> tuple[float, list[float]]:
    """Pooled ε and each data set's ε at `values`."""
    per = [float(np.sum((m.outputs(values) - m.data.magnitude) ** 2) / m.data.frequency_hz.size)
           for m in models]
    n = [m.data.frequency_hz.size for m in models]
    return float(np.dot(per, n) / sum(n)), per


def fit_vehicle_forced(cfg, datasets: Sequence[FRFData], groups: Sequence[str] | None = None,
                       k_v_start: Mapping[str, float] | None = None, bounds_factor: float = 30.0,
                       label: str = "") -> VehicleForcedFit:
    """Least squares over every output of every sweep for the valve groups' k_v (module docstring).
    `k_v_start`: the k_v compared with and started from (default the config's), bounds ×/÷ `bounds_factor`."""
    groups = list(groups) if groups is not None else valve_groups(cfg)
    if not groups:
        raise InputError("config", "the vehicle's circuits hold no valve component (type: valve) to fit")
    kv0 = dict(k_v_start) if k_v_start else config_kv(cfg, groups)
    models = [VehicleFRFModel(cfg, d) for d in datasets]
    eps0, per0 = eq8(models, kv0)
    if not np.isfinite(eps0):
        raise InputError(", ".join(d.source for d in datasets), "Eq. 8 is not finite at the start values")

    def residual(values: dict[str, float]) -> np.ndarray:
        return np.concatenate([(m.outputs(values) - m.data.magnitude).ravel() for m in models])

    params = [Param(g, kv0[g], kv0[g] / bounds_factor, kv0[g] * bounds_factor, scale=kv0[g]) for g in groups]
    rep = least_squares_fit(residual, params, sigma_known=False, tol=1e-10)
    kv = rep.params
    eps, per = eq8(models, kv)
    iv = sandwich_interval(models, kv, groups)
    at_bound = rep.at_bound()
    verdicts = [fit_verdict(kv[g], g in at_bound, iv["reduced_chi2"], iv["dof"], True, f"k_v of {g}")
                for g in groups]
    noise = [float(np.sum(m.data.sigma**2) / m.data.frequency_hz.size) for m in models]
    n = [m.data.frequency_hz.size for m in models]
    per_data = [{"source": m.data.source, "setup": m.data.label(), "epsilon": e, "epsilon_config": e0,
                 "epsilon_noise": en} for m, e, e0, en in zip(models, per, per0, noise, strict=True)]
    return VehicleForcedFit(
        groups=groups, k_v=kv, ci=iv["ci"], se_ln=iv["se_ln"], k_v_config=kv0, epsilon=eps,
        epsilon_config=eps0, epsilon_noise=float(np.dot(noise, n) / sum(n)),
        reduced_chi2=iv["reduced_chi2"], dof=iv["dof"], interval_method=iv["method"],
        verdict=next((v for v in verdicts if v != "ok"), "ok"), per_data=per_data, label=label,
        warnings=list(rep.warnings), correlation=iv["correlation"],
        curves={"theory2": [m.transmissibility(kv) for m in models],
                "config": [m.transmissibility(kv0) for m in models]})


def sandwich_interval(models: Sequence[VehicleFRFModel], kv: Mapping[str, float], groups: Sequence[str],
                      level: float = 0.95) -> dict:
    """The sandwich interval of the unweighted Eq. 8 estimator in ln k_v, widened by the reduced χ² of the
    generalised least-squares step (module docstring), with each frequency's covariance of its outputs'
    |T| (`FRFData.covariance`; without it diag σ²).  Needs every σ finite and > 0."""
    p = len(groups)
    A, B, F, h = np.zeros((p, p)), np.zeros((p, p)), np.zeros((p, p)), np.zeros(p)
    blocks = []
    for m in models:
        d = m.data
        if d.sigma is None or not np.all(np.isfinite(d.sigma) & (d.sigma > 0)):
            raise InputError(d.source, "the interval needs each |T|'s standard deviation (σ > 0)")
        S = d.covariance if d.covariance is not None else \
            np.einsum("nk,kl->nkl", d.sigma**2, np.eye(len(d.names)))
        up = [m.outputs({**kv, g: kv[g] * np.exp(H_LN)}) for g in groups]
        dn = [m.outputs({**kv, g: kv[g] * np.exp(-H_LN)}) for g in groups]
        J = np.stack([(u - v) / (2 * H_LN) for u, v in zip(up, dn, strict=True)], axis=-1)  # (n, k, p)
        r = m.outputs(kv) - d.magnitude  # (n, k)
        Si = np.linalg.inv(S)
        A += np.einsum("nkp,nkq->pq", J, J)
        B += np.einsum("nkp,nkl,nlq->pq", J, S, J)
        F += np.einsum("nkp,nkl,nlq->pq", J, Si, J)
        h += np.einsum("nkp,nkl,nl->p", J, Si, r)
        blocks.append((J, r, Si))
    step = -np.linalg.solve(F, h)  # the generalised least-squares fit, one Gauss-Newton step from k̂
    chi2 = 0.0
    for J, r, Si in blocks:
        rw = r + J @ step
        chi2 += float(np.einsum("nk,nkl,nl->", rw, Si, rw))
    size = sum(r.size for _, r, _ in blocks)
    dof = max(size - p, 1)
    red = chi2 / dof
    widen = max(1.0, red)
    Ai = np.linalg.inv(A)
    cov = Ai @ B @ Ai * widen
    se = np.sqrt(np.clip(np.diag(cov), 0, None))
    q = norm_ppf(0.5 + level / 2)
    dd = np.where(se > 0, se, np.nan)
    method = f"sigma from data with each step's output covariance, sandwich (reduced chi2 = {red:.3g})"
    if widen > 1:
        method += f", widened ×{np.sqrt(widen):.3g}"
    ci = {g: (float(kv[g] * np.exp(-q * e)), float(kv[g] * np.exp(q * e)))
          for g, e in zip(groups, se, strict=True)}
    return {"ci": ci, "se_ln": dict(zip(groups, map(float, se), strict=True)), "reduced_chi2": red,
            "dof": dof, "method": method, "correlation": (cov / np.outer(dd, dd)).tolist()}
