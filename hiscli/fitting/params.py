"""Fit parameters with bounds, applied to a rig config, and bounded least squares with an honest report.

A parameter is named by a config path (`hydraulics.cylinder.bore`, or the short forms `cylinder.bore`,
`accumulator.gas_volume`) or by an alias:

- `k_v_cyl` (or `k_v`): the loss coefficient of every cylinder damper valve in the circuits;
- `k_v_acc`: the accumulator damper valve (added to the config if it has none).

`least_squares_fit` wraps `scipy.optimize.least_squares` (trust-region reflective, bounds) and returns
a `FitReport` with standard errors from the Jacobian, correlations, and warnings when a parameter sits
at a bound or the problem is ill-conditioned (in the manner of lmfit's fit report).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import least_squares

from hiscli.config.schema import RigConfig
from hiscli.distributions import t_ppf
from hiscli.errors import InputError

if TYPE_CHECKING:
    import pandas as pd

ALIASES = {"k_v": "k_v_cyl"}
ACC_VALVE = "accumulator_valve"
# a damper valve's loss coefficient k_v = Δp/q: strut flows of 7e-6–7e-4 m³/s (0.01–1 m/s on a 20–80 mm
# bore) against 0.1–100 bar across the valve give 1e7–1e12 kg s⁻¹ m⁻⁴ (the rig of record: 2.665e9)
K_V_PLAUSIBLE = (1e7, 1e12)


# a reduced χ² above this is a practical misfit, not noise (residuals > 1.4 σ on average); diagnose's gap
PRACTICAL_RED_CHI2 = 2.0
MISFIT_ALPHA = 0.01  # and above the χ²_ν quantile at this tail, so few points need the statistics to say so


def misfit_threshold(dof: int) -> float:
    """The reduced χ² above which a fit misses more than noise: max(2, χ²_ν(0.99)/ν) (2 for ν ≥ 23)."""
    from hiscli.distributions import chi2_isf

    nu = max(int(dof), 1)
    return max(PRACTICAL_RED_CHI2, float(chi2_isf(MISFIT_ALPHA, nu)) / nu)


def fit_verdict(k_v: float, at_bound: bool, reduced_chi2: float, dof: int, sigma_given: bool,
                what: str = "k_v") -> str:
    """`kv_verdict`, then, for σ from the data (with σ from the residuals χ²_ν ≈ 1 by construction),
    "misfit: ..." where the reduced χ² exceeds `misfit_threshold`: k_v is then the best value of a model
    that misses something, not a measurement of the valve."""
    v = kv_verdict(k_v, at_bound, what)
    if v != "ok" or not sigma_given or not np.isfinite(reduced_chi2):
        return v
    limit = misfit_threshold(dof)
    if reduced_chi2 <= limit:
        return "ok"
    return (f"misfit: reduced chi2 = {reduced_chi2:.3g} on {int(dof)} degrees of freedom, above {limit:.3g} "
            f"(residuals {np.sqrt(reduced_chi2):.3g} times the measurement noise): the model misses an "
            f"effect, so {what} is its best fit, not the valve's value (try --describing-functions, or "
            "his diagnose)")


def kv_verdict(k_v: float, at_bound: bool = False, what: str = "k_v") -> str:
    """"ok", or "unusable: <why>" for a fitted valve loss coefficient that is no result."""
    lo, hi = K_V_PLAUSIBLE
    if not np.isfinite(k_v):
        return f"unusable: {what} is not finite"
    if at_bound:
        return f"unusable: {what} = {k_v:.3g} sits at the bound of its search (the data do not determine it)"
    if not lo <= k_v <= hi:
        return (f"unusable: {what} = {k_v:.3g} kg s^-1 m^-4 is outside the range of a damper valve "
                f"[{lo:g}, {hi:g}]")
    return "ok"


@dataclass
class Param:
    """A free parameter: value (SI), bounds and a typical scale for the optimiser."""

    name: str
    value: float
    lower: float = 0.0
    upper: float = math.inf
    scale: float | None = None

    def __post_init__(self):
        self.name = ALIASES.get(self.name, self.name)
        if self.scale is None:
            self.scale = abs(self.value) if self.value else 1.0
        if not self.lower <= self.value <= self.upper:
            raise InputError(f"parameter {self.name}", f"start value {self.value:g} outside its bounds "
                             f"[{self.lower:g}, {self.upper:g}]")


def resolve_path(name: str) -> list[str]:
    """`cylinder.bore` -> ['hydraulics', 'cylinder', 'bore']; full paths pass through."""
    keys = name.split(".")
    top = set(RigConfig.model_fields)
    if keys[0] in top:
        return keys
    from hiscli.config.schema import Hydraulics, Mechanics

    if keys[0] in Hydraulics.model_fields:
        return ["hydraulics", *keys]
    if keys[0] in Mechanics.model_fields:
        return ["mechanics", *keys]
    raise InputError("--free", f"{name!r} is not a config path (e.g. cylinder.bore, accumulator.gas_volume)")


def cylinder_valves(cfg: RigConfig) -> list[str]:
    names = []
    for br in cfg.hydraulics.circuits.values():
        for comp in (*br.left, *br.right):
            if cfg.hydraulics.components[comp].type == "valve" and comp not in names:
                names.append(comp)
    return names


def get_param(cfg: RigConfig, name: str) -> float:
    name = ALIASES.get(name, name)
    h = cfg.hydraulics
    if name == "k_v_cyl":
        valves = cylinder_valves(cfg)
        if not valves:
            raise InputError("k_v_cyl", "the circuits hold no damper valve")
        return float(h.components[valves[0]].loss_coefficient)
    if name == "k_v_acc":
        return float(h.components[h.accumulator.valve].loss_coefficient) if h.accumulator.valve else 0.0
    node = cfg.model_dump()
    for k in resolve_path(name):
        key = int(k) if isinstance(node, dict) and k.isdigit() and int(k) in node else k
        if not isinstance(node, dict) or key not in node:
            raise InputError("--free", f"{name!r} is not a key of the config")
        node = node[key]
    if not isinstance(node, int | float) or isinstance(node, bool):
        raise InputError("--free", f"{name!r} is not a number in the config")
    return float(node)


def with_params(cfg: RigConfig, values: dict[str, float]) -> RigConfig:
    """A copy of `cfg` with each named parameter set (validated again, so bounds of the schema hold)."""
    data = cfg.model_dump()
    set_params(data, cfg, values)
    return RigConfig.model_validate(data)


def set_params(data: dict, cfg: RigConfig, values: dict[str, float]) -> None:
    """`with_params` on `cfg`'s dumped mapping `data`, in place (a caller that sets more in it validates
    once)."""
    h = data["hydraulics"]
    for name, v in values.items():
        name = ALIASES.get(name, name)
        if name == "k_v_cyl":
            for comp in cylinder_valves(cfg):
                h["components"][comp]["loss_coefficient"] = float(v)
        elif name == "k_v_acc":
            comp = h["accumulator"].get("valve") or ACC_VALVE
            h["components"][comp] = {"type": "valve", "loss_coefficient": float(v)}
            h["accumulator"]["valve"] = comp
        else:
            keys = resolve_path(name)
            node = data
            for k in keys[:-1]:
                node = node[int(k) if k.isdigit() and int(k) in node else k]
            node[keys[-1]] = float(v)


@dataclass
class FitReport:
    """Result of a bounded least-squares fit."""

    names: list[str]
    values: np.ndarray
    stderr: np.ndarray
    correlation: np.ndarray
    residuals: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    success: bool
    message: str
    nfev: int
    warnings: list[str] = field(default_factory=list)
    condition: float = float("nan")
    scale: np.ndarray | None = None  # typical magnitudes: "at a bound" means within 1e-4 of them
    dof: int = 0  # m − n
    interval_method: str = ""  # how stderr was obtained (see `least_squares_fit`)
    quantile: float = 1.959963984540054  # the 95 % two-sided quantile for ci95 (normal, or Student's t)

    def ci95(self) -> dict[str, tuple[float, float]]:
        """value ± quantile·stderr per parameter (NaN where there is no stderr)."""
        return {n: (float(v - self.quantile * e), float(v + self.quantile * e))
                for n, v, e in zip(self.names, self.values, self.stderr, strict=True)}

    @property
    def chi2(self) -> float:
        return float(np.sum(self.residuals**2))

    def reduced_chi2(self) -> float:
        return self.chi2 / self.dof if self.dof > 0 else float("nan")

    @property
    def params(self) -> dict[str, float]:
        return dict(zip(self.names, map(float, self.values), strict=True))

    def at_bound(self) -> list[str]:
        out = []
        scale = self.scale if self.scale is not None else np.maximum(np.abs(self.values), 1e-30)
        for n, v, lo, hi, sc in zip(self.names, self.values, self.lower, self.upper, scale, strict=True):
            tol = 1e-4 * sc
            if abs(v - lo) <= tol or (math.isfinite(hi) and abs(hi - v) <= tol):
                out.append(n)
        return out

    def table(self) -> pd.DataFrame:
        import pandas as pd

        return pd.DataFrame({"parameter": self.names, "value": self.values, "stderr": self.stderr,
                             "lower": self.lower, "upper": self.upper,
                             "at_bound": [n in self.at_bound() for n in self.names]})

    def as_dict(self) -> dict:
        return {"params": self.params, "stderr": dict(zip(self.names, map(float, self.stderr), strict=True)),
                "correlation": self.correlation.tolist(), "chi2": self.chi2,
                "n_data": int(self.residuals.size), "ci95": {k: list(v) for k, v in self.ci95().items()},
                "interval_method": self.interval_method, "reduced_chi2": self.reduced_chi2(),
                "success": self.success, "message": self.message, "nfev": self.nfev,
                "at_bound": self.at_bound(), "warnings": list(self.warnings), "condition": self.condition}

    def __str__(self) -> str:
        from hiscli.output.tables import fmt_pm

        lines = [f"fit: {'converged' if self.success else 'NOT converged'} ({self.message}); "
                 f"{self.nfev} evaluations; chi2 {self.chi2:.4g} over {self.residuals.size} residuals"]
        for n, v, e in zip(self.names, self.values, self.stderr, strict=True):
            rel = f" ({100 * e / abs(v):.2g} %)" if abs(v) > e and np.isfinite(e) else ""
            lines.append(f"  {n:32s} = {fmt_pm(v, e)}{rel}")  # the value to its error's precision
        lines += [f"  warning: {w}" for w in self.warnings]
        return "\n".join(lines)


class _Differenced:
    """r(x) and its forward-difference Jacobian with h_i = step·max(|x_i|, 1) in the scaled variables
    (x ~ 1): a parameter on a bound at 0 gets a step that moves the model (scipy's relative step,
    step·|x_i|, is then ~1e-16 and leaves its column zero).  Backward where x + h would leave the bounds;
    r at the last point is reused (least squares asks for J where it has just evaluated r)."""

    def __init__(self, fun, step: float, upper: np.ndarray):
        self.fun, self.step, self.upper = fun, step, upper
        self._x, self._r = None, None

    def __call__(self, x: np.ndarray) -> np.ndarray:
        self._x, self._r = np.array(x, dtype=float), self.fun(x)
        return self._r

    def jac(self, x: np.ndarray) -> np.ndarray:
        r0 = self._r if self._x is not None and np.array_equal(x, self._x) else self.fun(x)
        J = np.empty((r0.size, x.size))
        for i in range(x.size):
            h = self.step * max(abs(x[i]), 1.0)
            h = -h if x[i] + h > self.upper[i] else h
            xi = x.copy()
            xi[i] += h
            J[:, i] = (self.fun(xi) - r0) / (xi[i] - x[i])
        return J


def least_squares_fit(residual: Callable[[dict[str, float]], np.ndarray], params: Sequence[Param],
                      sigma_known: bool = True, max_nfev: int = 200, diff_step: float = 1e-6,
                      widen: bool = False, floor_step: bool = False, tol: float = 1e-8) -> FitReport:
    """Minimise ‖r(θ)‖² within bounds; standard errors from the Jacobian at the optimum.

    With `sigma_known` the residuals are already divided by their standard deviations, so
    cov = (JᵀJ)⁻¹ (× max(1, χ²/(m − n)) with `widen`: σ that do not explain the misfit widen the
    interval), and ci95 uses the normal quantile; otherwise cov is scaled by the reduced chi-square
    χ²/(m − n) and ci95 uses Student's t on m − n degrees of freedom.  With `floor_step` the Jacobian's
    steps are floored at `diff_step` in the scaled variables (`_Differenced`).  `tol` is scipy's ftol and
    xtol: the fit stops when an iteration lowers ‖r‖² or moves θ by less than that fraction.
    """
    names = [p.name for p in params]
    scale = np.array([p.scale for p in params], dtype=float)
    lo = np.array([p.lower for p in params], dtype=float)
    hi = np.array([p.upper for p in params], dtype=float)
    x0 = np.array([p.value for p in params], dtype=float) / scale

    def fun(x):
        return np.asarray(residual(dict(zip(names, x * scale, strict=True))), dtype=float)

    if floor_step:
        fun = _Differenced(fun, diff_step, hi / scale)
    jacobian = {"jac": fun.jac} if floor_step else {"diff_step": diff_step}
    res = least_squares(fun, x0, bounds=(lo / scale, hi / scale), method="trf", x_scale="jac",
                        max_nfev=max_nfev, ftol=tol, xtol=tol, **jacobian)
    values = res.x * scale
    Js = res.jac  # d r / d x in the scaled variables x = θ / scale (columns comparable)
    m, n = Js.shape
    warnings: list[str] = []
    sv = np.linalg.svd(Js, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf")
    try:
        cov = np.linalg.inv(Js.T @ Js) * np.outer(scale, scale)  # covariance of θ
        red = float(np.sum(res.fun**2)) / (m - n) if m > n else float("nan")
        if not sigma_known and m > n:
            cov *= red
        elif widen and red > 1:
            cov *= red
        stderr = np.sqrt(np.clip(np.diag(cov), 0, None))
        d = np.where(stderr > 0, stderr, np.nan)
        corr = cov / np.outer(d, d)
    except np.linalg.LinAlgError:
        stderr = np.full(n, np.nan)
        corr = np.full((n, n), np.nan)
        warnings.append("uncertainties could not be estimated (singular Jacobian)")
    red = float(np.sum(res.fun**2)) / (m - n) if m > n else float("nan")
    if sigma_known:
        method = f"sigma from data (reduced chi2 = {red:.3g}" + (", widened)" if widen and red > 1 else ")")
        q = 1.959963984540054
    elif m > n:
        method = f"residual scale (reduced chi2 = {red:.3g}, Student t on {m - n} dof)"
        q = float(t_ppf(0.975, m - n))
    else:
        method = "not determined: no σ and no spare degrees of freedom"
        stderr = np.full(n, np.nan)
        q = float("nan")
    report = FitReport(names=names, values=values, stderr=stderr, correlation=corr, residuals=res.fun,
                       lower=lo, upper=hi, success=bool(res.success), message=str(res.message),
                       nfev=int(res.nfev), warnings=warnings, condition=cond, scale=scale, dof=m - n,
                       interval_method=method, quantile=q)
    for name in report.at_bound():
        warnings.append(f"{name} sits at its bound; its standard error is not meaningful")
    if cond > 1e8:
        warnings.append(f"ill-conditioned: the data barely constrain some combination of parameters "
                        f"(condition number {cond:.2g})")
    if n > 1 and np.all(np.isfinite(corr)):
        iu = np.triu_indices(n, 1)
        for i, j in zip(*iu, strict=True):
            if abs(corr[i, j]) > 0.98:
                warnings.append(f"{names[i]} and {names[j]} are strongly correlated (r = {corr[i, j]:+.3f})")
    if not res.success:
        warnings.append(f"the optimiser did not converge: {res.message}")
    return report
