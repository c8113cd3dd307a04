r"""Prediction intervals from a fit's parameter uncertainty (`his predict --uncertainty FIT_SUMMARY`).

The fitted parameters come from a fit's summary.json:
- fit-forced: the joint free fit's covariance (`free_fit`: params, stderr, correlation) when there is
  one, else Theory 2's k_v with its profile interval (`theory2.k_v_ci95`), taken as a split log-normal
  that reproduces the (asymmetric) profile interval: ln k_v = ln k̂_v + z σ_±, σ₋ = (ln k̂_v − ln k_lo)/1.96
  for z < 0 and σ₊ = (ln k_hi − ln k̂_v)/1.96 for z > 0;
- fit-free: the calibration's covariance (`calibration`) when there is one, else Theory 1's joint
  k_v,cyl with its standard error (`theory1`).

Draws: a Latin hypercube in the unit cube (scipy.stats.qmc, seeded) mapped through the normal inverse
CDF, z = Φ⁻¹(u), then x = μ + L z with L Lᵀ the covariance (log space for a log-normal parameter).  Each
draw is a point of a Monte Carlo study: the config with the drawn values, its modes (batched Newton
seeded from the modes at the fitted values, as in `his study`) and, on request, its transmissibilities.
The 95 % interval of each output is the 2.5–97.5 % range of the draws.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from pydantic import ValidationError
from scipy import stats
from scipy.stats import qmc

from hiscli.errors import InputError
from hiscli.fitting.results import FitForcedResult, FitFreeResult, FitReportSummary
from hiscli.results import Result, read_summary

Z95 = float(stats.norm.ppf(0.975))
QUANTITIES = ("omega_n_rad_s", "frequency_Hz", "zeta")


@dataclass
class FitParameters:
    """Fitted parameters (names as `hiscli.fitting.params` takes them) and their joint distribution."""

    names: list[str]
    centre: np.ndarray  # in the sampling space (ln of a log-normal parameter)
    cov: np.ndarray  # in the sampling space
    log: np.ndarray  # bool per parameter: sampled as ln x
    source: str
    what: str
    split: np.ndarray | None = None  # (d, 2): σ₋, σ₊ of independent split normals (then cov is unused)

    @property
    def values(self) -> dict[str, float]:
        c = np.where(self.log, np.exp(np.where(self.log, self.centre, 0.0)), self.centre)
        return dict(zip(self.names, map(float, c), strict=True))

    def draw(self, n: int, seed: int = 0) -> np.ndarray:
        """(n, d) draws: Latin hypercube u, z = Φ⁻¹(u), x = centre + L z (then exp where log)."""
        d = len(self.names)
        u = qmc.LatinHypercube(d=d, rng=np.random.default_rng(np.random.SeedSequence(seed))).random(n)
        z = stats.norm.ppf(u)
        if self.split is not None:
            x = self.centre + np.where(z < 0, z * self.split[:, 0], z * self.split[:, 1])
        else:
            x = self.centre + z @ np.linalg.cholesky(self.cov + 1e-300 * np.eye(d)).T
        return np.where(self.log, np.exp(np.where(self.log, x, 0.0)), x)  # exp only where log: no overflow

    def as_dict(self) -> dict:
        sd = np.sqrt(np.diag(self.cov))
        split = {} if self.split is None else {"sigma_minus_plus": dict(zip(self.names, self.split.tolist(),
                                                                           strict=True))}
        return {**split, "source": self.source, "what": self.what, "values": self.values,
                "sampling": {n: ("log-normal, sigma of ln" if lg else "normal, stderr") for n, lg in
                             zip(self.names, self.log, strict=True)},
                "sigma": dict(zip(self.names, map(float, sd), strict=True))}


def _from_report(rep: FitReportSummary, source: str, what: str) -> FitParameters | None:
    """A fit report (params, stderr, correlation): multivariate normal."""
    params, se = rep.params, rep.stderr
    names = [n for n in params if se.get(n) is not None and np.isfinite(se[n]) and se[n] > 0]
    if not names:
        return None
    idx = [list(params).index(n) for n in names]
    corr = np.asarray(rep.correlation or np.eye(len(params)), dtype=float)
    corr = corr[np.ix_(idx, idx)] if corr.shape == (len(params), len(params)) else np.eye(len(names))
    corr = np.where(np.isfinite(corr), corr, 0.0)
    s = np.array([se[n] for n in names])
    return FitParameters(names, np.array([params[n] for n in names], float), corr * np.outer(s, s),
                         np.zeros(len(names), bool), source, what)


FITS = {"fit-forced": FitForcedResult, "fit-free": FitFreeResult}


def fit_parameters(path: str | Path) -> FitParameters:
    """The fitted parameters of a fit-forced or fit-free summary.json (see the module docstring)."""
    return parameters_from_summary(read_summary(path), str(path))


def parameters_from_summary(data: dict, source: str) -> FitParameters:
    """`data` (a summary.json's content) read through its fit's typed result."""
    try:
        command = Result.model_validate(data).command
    except ValidationError:
        command = "?"
    if command not in FITS:
        raise InputError(source, f"is a summary of {command!r}; --uncertainty needs fit-forced or fit-free")
    try:
        result = FITS[command].model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        raise InputError(f"{source}: {'.'.join(map(str, err['loc']))}", err["msg"]) from None
    return parameters_from_result(result, source)


def parameters_from_result(res: FitForcedResult | FitFreeResult, source: str) -> FitParameters:
    if isinstance(res, FitForcedResult):
        if res.free_fit is not None and res.free_fit.params:
            out = _from_report(res.free_fit, source, "fit-forced joint free fit (covariance)")
            if out is not None:
                return out
        kv, ci = res.theory2.k_v, res.theory2.k_v_ci95
        if not (isinstance(kv, int | float) and kv > 0 and isinstance(ci, list) and len(ci) == 2
                and all(isinstance(c, int | float) and c > 0 for c in ci) and ci[0] < ci[1]):
            raise InputError(f"{source}: theory2", "needs k_v and its interval k_v_ci95 [lo, hi]")
        if not ci[0] <= kv <= ci[1]:
            raise InputError(f"{source}: theory2", f"k_v {kv:g} lies outside its interval {ci}")
        split = np.array([[np.log(kv / ci[0]), np.log(ci[1] / kv)]]) / Z95
        return FitParameters(["k_v_cyl"], np.array([np.log(kv)]), np.diag(split.mean(axis=1) ** 2),
                             np.array([True]), source, "Theory 2 k_v, split log-normal on its 95 % profile "
                             "interval", split)
    if res.calibration is not None and res.calibration.params:
        out = _from_report(res.calibration, source, "fit-free calibration (covariance)")
        if out is not None:
            return out
    kv, se = res.theory1.k_v_cyl, res.theory1.k_v_cyl_se
    if not (isinstance(kv, int | float) and isinstance(se, int | float) and kv > 0 and se > 0):
        raise InputError(f"{source}: theory1", "needs k_v_cyl and its standard error")
    return FitParameters(["k_v_cyl"], np.array([float(kv)]), np.array([[float(se) ** 2]]),
                         np.array([False]), source, "Theory 1 k_v,cyl, normal with its standard error")


@dataclass
class Uncertainty:
    """Modes (and optionally transmissibility bands) over the draws of a fit's parameters."""

    params: FitParameters
    draws: int
    seed: int
    samples: pd.DataFrame  # one row per draw: the drawn values, then each mode's ω_n, f, ζ
    failed: int
    omega: np.ndarray | None = None
    band: np.ndarray | None = None  # (2, n, 3): 2.5 and 97.5 % of |T| (right wheel, bounce, roll)
    label: dict = field(default_factory=dict)

    def interval(self, mode: str, quantity: str) -> tuple[float, float, float]:
        """(median, 2.5 %, 97.5 %) over the draws that gave the mode."""
        v = self.samples[f"{mode}_{quantity}"].to_numpy(float)
        v = v[np.isfinite(v)]
        med, lo, hi = np.percentile(v, [50, 2.5, 97.5])
        return float(med), float(lo), float(hi)

    def table(self) -> pd.DataFrame:
        rows = []
        for mode in ("bounce", "roll"):
            for q in QUANTITIES:
                med, lo, hi = self.interval(mode, q)
                rows.append({"mode": mode, "quantity": q, "median": med, "lo95": lo, "hi95": hi})
        return pd.DataFrame(rows)

    def summary_line(self) -> str:
        """e.g. `20 bar: bounce ω_n 7.60 rad/s (95 %: 7.59–7.61), ζ 41.2 % (…); roll …`."""
        parts = []
        for mode in ("bounce", "roll"):
            w, wl, wh = self.interval(mode, "omega_n_rad_s")
            z, zl, zh = (100 * v for v in self.interval(mode, "zeta"))
            parts.append(f"{mode} ω_n {w:.5g} rad/s (95 %: {wl:.5g}–{wh:.5g}), "
                         f"ζ {z:.4g} % ({zl:.4g}–{zh:.4g})")
        p = self.label.get("mean_pressure_Pa", 0.0) / 1e5
        return f"from {self.params.source} ({self.draws} draws), {p:g} bar: " + "; ".join(parts)

    def as_dict(self) -> dict:
        modes = [{"name": m, **{q: dict(zip(("median", "lo95", "hi95"), self.interval(m, q), strict=True))
                                for q in QUANTITIES}} for m in ("bounce", "roll")]
        return {"parameters": self.params.as_dict(), "draws": self.draws, "seed": self.seed,
                "failed_draws": self.failed, "method": "Latin hypercube through Φ⁻¹, 2.5-97.5 % of the draws",
                "modes": modes, **self.label}


def propagate(cfg, mass_config: int, arrangement: str, pressure: float, params: FitParameters,
              draws: int = 200, seed: int = 0, omega: np.ndarray | None = None) -> Uncertainty:
    """Draw the fit's parameters, and evaluate each draw's modes (and |T| on `omega`, if given).

    The draws' models are stacked (`hiscli.study.stack`) CHUNK at a time where they differ only in
    quantities a stack varies (e.g. k_v, masses, the accumulator), and their modes found together
    (`fast_modes_many`); any other draw, and any draw the stacked search fails, takes its own model's
    `fast_modes`, then the full search."""
    from hiscli.fitting.params import with_params
    from hiscli.model import halfcar_from_config

    ref = halfcar_from_config(with_params(cfg, params.values), mass_config, arrangement, pressure).modes()
    built, failed = [], 0
    for xi in params.draw(draws, seed):
        row = dict(zip(params.names, map(float, xi), strict=True))
        try:
            model = halfcar_from_config(with_params(cfg, row), mass_config, arrangement, pressure)
        except (InputError, ValueError):  # a draw the validator refuses (e.g. k_v < 0): not a rig
            failed += 1
            continue
        built.append((row, model))
    rows, mags = [], []
    for i in range(0, len(built), CHUNK):
        r, m, f = _evaluate(built[i:i + CHUNK], ref, omega)
        rows, mags, failed = rows + r, mags + m, failed + f
    if not rows:
        raise InputError(params.source, "no draw of the fitted parameters gives a valid rig")
    band = np.percentile(np.array(mags), [2.5, 97.5], axis=0) if mags else None
    return Uncertainty(params, draws, seed, pd.DataFrame(rows), failed, omega, band,
                       {"mass_config": mass_config, "arrangement": arrangement, "mean_pressure_Pa": pressure})


CHUNK = 128  # draws stacked into one model: B on 12 points per draw per Newton step (more: out of cache)


def _evaluate(built: list, ref, omega: np.ndarray | None) -> tuple[list[dict], list[np.ndarray], int]:
    """Rows (drawn values, then each mode's ω_n, f, ζ), |T| on ω and the failures of (row, model) draws."""
    from hiscli.model.modes import MODE_NAMES
    from hiscli.study.stack import ModelStack
    from hiscli.study.tasks import fast_modes, fast_modes_many

    models = [m for _, m in built]
    stack = ModelStack.of(models)
    fast = [None] * len(models)
    if stack is not None:
        try:
            fast = fast_modes_many(stack, ref)
        except (np.linalg.LinAlgError, ValueError, FloatingPointError):  # the stack only saves time:
            # each draw then goes alone
            stack = None
    rows, kept, failed = [], [], 0
    for j, ((row, model), modes) in enumerate(zip(built, fast, strict=True)):
        try:
            modes = modes or fast_modes(model, ref) or model.modes()
        except (InputError, ValueError):
            failed += 1
            continue
        by = {m.name: m for m in modes.modes}
        for name in MODE_NAMES:
            m = by.get(name)
            row[f"{name}_omega_n_rad_s"] = m.omega_n if m else np.nan
            row[f"{name}_frequency_Hz"] = m.frequency_hz if m else np.nan
            row[f"{name}_zeta"] = m.zeta if m else np.nan
        rows.append(row)
        kept.append(j)
    if omega is None or not kept:
        return rows, [], failed
    if stack is not None:
        return rows, list(stack.magnitudes(omega, np.array(kept))), failed
    return rows, [models[j].transmissibility(omega).magnitudes() for j in kept], failed
