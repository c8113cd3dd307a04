r"""Theory 2: the valve loss coefficient from stepped-sine transmissibilities (the paper's Eqs. 8–9).

    ε = (1/n) Σ_i { [Δȳ_wr(f_i)]² + [Δȳ_v(f_i)]² + [Δθ̄(f_i)]² },
    Δȳ(f_i) = |y^t(f_i)|/|y^t_wl(f_i)| − |y^e(f_i)|/|y^e_wl(f_i)|

over the n measured frequencies from 0 to 20 Hz (t: theory, e: experiment; roll in rad/m as the paper
mixes it).  k_v is found by a bounded search in log k_v.  Its confidence interval comes from the
profile of ε: with Gaussian residuals of unknown variance, 3n·ln(ε(k)/ε_min) ≤ χ²₁(0.95) = 3.84.
That profile interval assumes independent residuals of one common variance: it is optimistic when the
noise grows with |T| (proportional noise) or the residuals follow model-form error (correlated along
frequency).  It is kept as `ci_profile`; the interval reported (`ci`, `interval_method`) is
`kv_interval`'s: the sandwich variance of the Eq. 8 estimator with each point's own σ, from the data's
σ columns or, without them, from a noise model fitted to the residuals, widened by the reduced χ².

The part of ε that measurement noise explains is estimated from the data itself: each step's
harmonic fit gives the standard deviation σ of each |T|, and E[ε] at the true model is (1/n) Σ σ².

Broadband data (`FRFData.from_broadband`, H1 estimates) carry weights w (n, 3) from the coherence-based σ
(`hiscli.analysis.broadband.eq8_weights`: 1 for a bin measured to 5 % or better, the inverse relative
variance for a noisier one, 0 for a low-coherence one); Eq. 8 becomes ε = (1/n) Σ_i Σ_c w_ic Δ_ic², the
paper's form when every w = 1.  Stepped sines and CSVs have no weights.

The complex form (`use_phase`, measured complex T needed) compares phase as well as magnitude,

    ε_c = (1/n) Σ_i Σ_c w_ic |T^t_c(f_i) − T^e_c(f_i)|² / |T^e_c(f_i)|²,

relative complex residuals (each channel dimensionless, so roll's rad/m no longer sets its share); its
noise part is E[ε_c] ≈ (1/n) Σ w·2σ²/|T^e|² (σ of |T| is also the σ of each quadrature component).

A recording with circuit pressures (`pressure_A`, `pressure_B`) adds each pressure transmissibility |T_p|
(Pa/m) as a further output of ε, its terms weighted by `FRFData.pressure_weights` (w_p = v̄/v_p: a
pressure term's noise variance counts as the mean |T| term's), in Eq. 8, its complex form, `kv_interval`
(Var(ln k̂) = Σ w²J²σ²/(Σ wJ²)²) and `fit_forced_params`.  Without pressures every figure is as before.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from scipy.optimize import brentq, minimize_scalar, nnls

from hiscli.analysis.frf import CHANNELS, FRFData, load_frf
from hiscli.distributions import norm_ppf, t_ppf
from hiscli.errors import InputError
from hiscli.fitting.params import FitReport, Param, fit_verdict, get_param, least_squares_fit, with_params
from hiscli.model import Transmissibility, halfcar_from_config

if TYPE_CHECKING:
    from hiscli.config.schema import RigConfig

CHI2_1_95 = 3.841458820694124
PROFILE_NOTE = ("the profile interval k_v_profile_ci95 assumes independent residuals of one variance and is "
                "optimistic under proportional noise or model-form error; k_v_ci95 is the one to quote")
__all__ = ["CHANNELS", "FRFData", "FRFModel", "fit_forced_params", "fit_theory2", "load_frf", "model_curve"]


def model_curve(cfg: RigConfig, data: FRFData, k_v: float, omega: np.ndarray,
                describing: bool = False) -> Transmissibility:
    """The model's transmissibility for `data`'s setup at `k_v` on any axis (e.g. a dense one for plots)."""
    cfg = with_params(cfg, {"k_v_cyl": k_v})
    model = halfcar_from_config(cfg, data.mass_config, data.arrangement, data.mean_pressure_Pa, data.source)
    return model.transmissibility(omega, data.amplitude_m if describing else None)


def epsilon(model_mag: np.ndarray, measured_mag: np.ndarray, weight: np.ndarray | None = None) -> float:
    """Eq. 8: mean over frequency points of the summed squared magnitude differences (Eq. 9), each term
    times its weight when `weight` (n, 3) is given."""
    d = np.asarray(model_mag) - np.asarray(measured_mag)
    d2 = d**2 if weight is None else weight * d**2
    return float(np.sum(d2) / d.shape[0])


def epsilon_complex(model: np.ndarray, measured: np.ndarray, weight: np.ndarray | None = None) -> float:
    """Complex Eq. 8: (1/n) Σ_i Σ_c w |T^t − T^e|²/|T^e|² over complex (n, 3) transmissibilities."""
    r2 = np.abs(np.asarray(model) - np.asarray(measured)) ** 2 / np.abs(measured) ** 2
    return float(np.sum(r2 if weight is None else weight * r2) / r2.shape[0])


def data_epsilon(model: FRFModel, values: dict[str, float], use_phase: bool = False) -> float:
    """Eq. 8 (or its complex form) of one data set at parameter `values`, with the data's weights."""
    d = model.data
    tr = model.transmissibility(values)
    if use_phase:
        return epsilon_complex(d.outputs(tr, True), d.outputs(complex_values=True), d.output_weights(True))
    return epsilon(d.outputs(tr), d.outputs(), d.output_weights())


def _check_phase(datasets: Sequence[FRFData]) -> None:
    for d in datasets:
        if d.complex_values is None:
            raise InputError(d.source, "--use-phase needs complex transmissibilities (an .h5 recording); "
                                       "a transmissibility CSV holds magnitudes only")


class FRFModel:
    """Model transmissibility magnitudes at a data set's frequencies for parameter values.

    With `describing` the amplitude-dependent elements (gas law, and any nonlinear effect of the
    config) enter as describing functions at the data's drive amplitude; otherwise the model is the
    paper's linear one."""

    def __init__(self, cfg, data: FRFData, describing: bool = False, tol: float = 1e-6):
        self.cfg, self.data, self.describing, self.tol = cfg, data, describing, tol
        self._last: dict | None = None  # the previous describing-function state: a warm start
        if describing and data.amplitude_m is None:
            raise InputError(data.source, "describing functions need the drive amplitude (amplitude_m)")

    def transmissibility(self, values: dict[str, float]) -> Transmissibility:
        cfg = with_params(self.cfg, values) if values else self.cfg
        d = self.data
        model = halfcar_from_config(cfg, d.mass_config, d.arrangement, d.mean_pressure_Pa, d.source)
        if not self.describing:
            return model.transmissibility(d.omega)
        res = model.response(d.omega, d.amplitude_m, start=self._last, tol=self.tol)
        self._last = res.info
        return res.transmissibility

    def magnitudes(self, values: dict[str, float]) -> np.ndarray:
        return self.transmissibility(values).magnitudes()

    def outputs(self, values: dict[str, float]) -> np.ndarray:
        """|T| and the measured pressures' |T_p| (`FRFData.outputs`) at `values`."""
        return self.data.outputs(self.transmissibility(values))


@dataclass
class Theory2Fit:
    """Eq. 8 best fit of k_v over one or several data sets."""

    k_v: float
    epsilon: float
    epsilon_theory1: float
    k_v_theory1: float
    ci: tuple[float, float]
    profile_k: np.ndarray
    profile_eps: np.ndarray
    per_data: list[dict]
    noise_epsilon: float | None
    label: str = ""
    warnings: list[str] = field(default_factory=list)
    curves: dict = field(default_factory=dict)  # model Transmissibility per data set: theory1, theory2
    describing: bool = False
    ci_profile: tuple[float, float] | None = None  # the ε-profile interval (optimistic, see the docstring)
    interval_method: str = ""
    reduced_chi2: float = float("nan")
    noise_source: str = "sigma columns"  # or "estimated from residuals" (then noise_epsilon is estimated)
    verdict: str = "ok"  # or "unusable: ..." or "misfit: ..." (`fit_verdict`)

    def as_dict(self) -> dict:
        """The fit as summary.json holds it (`fitting.results.Theory2Summary`, where its keys are)."""
        from hiscli.fitting.results import Theory2Summary

        return Theory2Summary.from_fit(self).dump()


def fit_theory2(cfg: RigConfig, datasets: Sequence[FRFData], k_v_theory1: float | None = None,
                bounds_factor: float = 30.0, label: str = "", describing: bool = False,
                use_phase: bool = False) -> Theory2Fit:
    """Minimise ε (Eq. 8, or its complex form with `use_phase`, pooled over `datasets`) over log k_v,
    with its profile interval."""
    kv1 = k_v_theory1 if k_v_theory1 is not None else get_param(cfg, "k_v_cyl")
    if use_phase:
        _check_phase(datasets)
    models = [FRFModel(cfg, d, describing) for d in datasets]
    n_total = sum(d.frequency_hz.size for d in datasets)

    def eps_at(kv: float) -> tuple[float, list[float]]:
        per = [data_epsilon(m, {"k_v_cyl": kv}, use_phase) for m in models]
        pooled = sum(e * d.frequency_hz.size for e, d in zip(per, datasets, strict=True)) / n_total
        return pooled, per

    eps1, per1 = eps_at(kv1)
    if not np.isfinite(eps1):
        raise InputError(", ".join(d.source for d in datasets),
                         "the model or the transmissibilities overflow: Eq. 8 is not finite")
    lo, hi = np.log10(kv1 / bounds_factor), np.log10(kv1 * bounds_factor)
    opt = minimize_scalar(lambda x: eps_at(10.0**x)[0], bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-5})
    kv = float(10.0**opt.x)
    eps_min, per_min = eps_at(kv)
    # profile interval: where 3n·ln(ε/ε_min) crosses χ²₁(0.95), found by root bracketing in log k_v
    def g(x: float) -> float:
        return 3 * n_total * np.log(eps_at(10.0**x)[0] / eps_min) - CHI2_1_95

    warnings = []
    edges = []
    for end, side in ((lo, "lower"), (hi, "upper")):
        if g(end) <= 0:
            edges.append(end)
            warnings.append(f"the profile interval reaches the {side} edge of the search range "
                            f"({10.0**end:.3g} kg/s/m^4; k_v poorly determined)")
        else:
            edges.append(brentq(g, min(end, opt.x), max(end, opt.x), xtol=1e-5))
    ci = (float(10.0 ** edges[0]), float(10.0 ** edges[1]))
    half = max(opt.x - edges[0], edges[1] - opt.x, 1e-4)
    xs = np.linspace(max(lo, opt.x - 3 * half), min(hi, opt.x + 3 * half), 25)
    grid = 10.0**xs
    prof = np.array([eps_at(k)[0] for k in grid])
    at_bound = abs(opt.x - lo) < 1e-3 or abs(opt.x - hi) < 1e-3
    if at_bound:
        warnings.append(f"k_v sits at the bound of its search range [{10**lo:.3g}, {10**hi:.3g}]")
    honest = kv_interval(models, kv)  # magnitude-only and unweighted, also under --use-phase or weights
    noise = [d.noise_epsilon(use_phase) for d in datasets]
    if honest["noise_source"] != "sigma columns":  # no usable σ columns: the residuals' noise model
        noise = honest["noise_epsilon"]
    noise_eps = (sum(e * d.frequency_hz.size for e, d in zip(noise, datasets, strict=True)) / n_total
                 if all(e is not None for e in noise) else None)
    per_data = [{"source": d.source, "arrangement": d.arrangement, "mean_pressure_Pa": d.mean_pressure_Pa,
                 "epsilon": e, "epsilon_theory1": e1, "epsilon_noise": en}
                for d, e, e1, en in zip(datasets, per_min, per1, noise, strict=True)]
    return Theory2Fit(k_v=kv, epsilon=eps_min, epsilon_theory1=eps1, k_v_theory1=kv1, ci=honest["ci"],
                      profile_k=grid, profile_eps=prof, per_data=per_data, noise_epsilon=noise_eps,
                      label=label, warnings=warnings, ci_profile=ci, interval_method=honest["method"],
                      reduced_chi2=honest["reduced_chi2"], noise_source=honest["noise_source"],
                      verdict=fit_verdict(kv, at_bound, honest["reduced_chi2"], honest["dof"],
                                          honest["noise_source"] == "sigma columns"),
                      curves={"theory1": [m.transmissibility({"k_v_cyl": kv1}) for m in models],
                              "theory2": [m.transmissibility({"k_v_cyl": kv}) for m in models]},
                      describing=describing)


def noise_model(resid: np.ndarray, model_mag: np.ndarray, iterations: int = 4) -> np.ndarray:
    """σ (n, 3) of each |T| from the residuals alone, the best by AIC of three noise models:
    additive per channel σ²_ic = a_c, proportional σ²_ic = b·|T_ic|², or both.  a_c, b ≥ 0 are fitted to
    r² by iteratively reweighted non-negative least squares (E r² = σ², Var r² = 2σ⁴: weights 1/σ̂²); AIC
    from the Gaussian likelihood Σ (ln σ² + r²/σ²) + 2k.  (Always fitting both biases σ up: b̂ ≥ 0 is
    positive on purely additive noise, and the intervals covered 97 % instead of 95 %.)"""
    n, C = resid.shape
    A = np.zeros((n * C, C + 1))
    for c in range(C):
        A[c::C, c] = 1.0
    A[:, C] = (model_mag**2).ravel()
    y = (resid**2).ravel()
    floor = 1e-12 * max(float(y.mean()), 1e-300)
    best = None
    for cols in (list(range(C)), [C], list(range(C + 1))):
        Ak = A[:, cols]
        w = np.ones_like(y)
        for _ in range(iterations):
            coef = nnls(Ak * w[:, None], y * w)[0]
            var = np.maximum(Ak @ coef, floor)
            w = 1.0 / var
        aic = float(np.sum(np.log(var) + y / var)) + 2 * len(cols)
        if best is None or aic < best[0]:
            best = (aic, var)
    return np.sqrt(best[1]).reshape(n, C)


def kv_interval(models: Sequence[FRFModel], k_v: float, level: float = 0.95, h: float = 1e-3) -> dict:
    """The interval of the Eq. 8 estimator k̂_v, honest about the noise (linearised, in ln k_v).

    With J = ∂|T|/∂ln k_v at k̂ (central difference) and r the residuals, the estimator's sandwich variance
    is Var(ln k̂) = Σ J²σ² / (Σ J²)² (× max(1, χ²_ν/ν) for given σ), χ²_ν = Σ r²/σ² over ν = m − 1 (− the noise
    model's parameters) degrees of freedom, r those of the σ-weighted fit (see the code): σ from the
    data's σ columns ("sigma from data"), else from `noise_model` fitted to the residuals of each data
    set.  The interval is ln k̂ ± q·SE, q the normal quantile (σ given) or Student's t on ν (σ estimated).
    Returns ci, method, reduced_chi2 (on dof degrees of freedom), dof, noise_source and noise_epsilon
    (per data set, (1/n) Σ σ²).
    """
    num = den = chi2 = 0.0
    m = n_par = 0
    # σ columns count when every σ is finite and positive (a zero σ would make χ² infinite)
    given = all(md.data.sigma is not None and bool(np.all(np.isfinite(md.data.sigma) & (md.data.sigma > 0)))
                for md in models)
    noise_eps = []
    for md in models:
        at = md.outputs({"k_v_cyl": k_v})
        up = md.outputs({"k_v_cyl": k_v * np.exp(h)})
        dn = md.outputs({"k_v_cyl": k_v * np.exp(-h)})
        J = (up - dn) / (2 * h)
        r = at - md.data.outputs()
        w = md.data.output_weights() if md.data.pressure_names else np.ones_like(r)
        # σ given, or from the residuals; then the residuals of the σ-weighted fit (a Gauss-Newton step from
        # k̂), for χ² and, without σ columns, for σ again (twice).  Where one frequency dominates Eq. 8 the
        # residuals at k̂ elsewhere carry k̂'s own error: a χ² or σ from them grows with it (σ from them
        # gave intervals covering 98–99 % instead of 95 % under proportional noise)
        sig = md.data.output_sigma() if given else noise_model(r, at)
        for _ in range(1 if given else 2):
            step = -np.sum(J * r / sig**2) / max(float(np.sum(J**2 / sig**2)), 1e-300)
            r = r + J * step
            if not given:
                sig = noise_model(r, at + J * step)
        n_par += 0 if given else r.shape[1] + 1
        num += float(np.sum(w**2 * J**2 * sig**2))
        den += float(np.sum(w * J**2))
        chi2 += float(np.sum(r**2 / sig**2))
        m += r.size
        noise_eps.append(float(np.sum(w * sig**2) / r.shape[0]))
    dof = max(m - 1 - n_par, 1)
    red = chi2 / dof
    widen = max(1.0, red) if given else 1.0  # σ from the residuals makes χ²_ν ≈ 1 by construction
    se = np.sqrt(num / den**2 * widen) if den > 0 else np.inf
    q = norm_ppf(0.5 + level / 2) if given else t_ppf(0.5 + level / 2, dof)
    if given:
        method = f"sigma from data (reduced chi2 = {red:.3g})"
    else:
        method = f"sigma from residuals, additive or proportional noise model (reduced chi2 = {red:.3g})"
    if widen > 1:
        method += f", widened ×{np.sqrt(widen):.3g}"
    ci = (float(k_v * np.exp(-q * se)), float(k_v * np.exp(q * se)))
    return {"ci": ci, "method": method, "reduced_chi2": red, "dof": dof,
            "noise_source": "sigma columns" if given else "estimated from residuals",
            "noise_epsilon": noise_eps}


def fit_forced_params(cfg: RigConfig, datasets: Sequence[FRFData], params: Sequence[Param],
                      describing: bool = False, use_phase: bool = False) -> FitReport:
    """Theory 2 with more free parameters: least squares on the Eq. 9 differences (χ² = n·ε pooled), each
    times √w; with `use_phase` on the real and imaginary parts of the relative complex residuals."""
    if use_phase:
        _check_phase(datasets)
    models = [FRFModel(cfg, d, describing) for d in datasets]

    def one(m: FRFModel, values) -> np.ndarray:
        d = m.data
        w = d.output_weights(use_phase)
        sw = np.sqrt(w) if w is not None else 1.0
        tr = m.transmissibility(values)
        if use_phase:
            r = sw * (d.outputs(tr, True) - d.outputs(complex_values=True)) / d.outputs()
            return np.concatenate([r.real.ravel(), r.imag.ravel()])
        return (sw * (d.outputs(tr) - d.outputs())).ravel()

    def residual(values):
        return np.concatenate([one(m, values) for m in models])

    return least_squares_fit(residual, params, sigma_known=False)


def table4(rows: Sequence[tuple[str, Theory2Fit]]) -> pd.DataFrame:
    """The paper's Table 4: arrangement, Theory 1 and Theory 2 k_v (×10⁻⁹) and ε (×10²); then the Theory 2
    interval and how it was obtained, the ε that noise explains and its source, and the verdict."""
    return pd.DataFrame([{
        "setup": name,
        "theory1_k_v_e9": f.k_v_theory1 / 1e9, "theory1_epsilon_e2": f.epsilon_theory1 * 1e2,
        "theory2_k_v_e9": f.k_v / 1e9, "theory2_epsilon_e2": f.epsilon * 1e2,
        "theory2_k_v_ci95_e9": f"{f.ci[0] / 1e9:.3f}–{f.ci[1] / 1e9:.3f}",
        "interval_method": f.interval_method,
        "noise_epsilon_e2": (f.noise_epsilon * 1e2) if f.noise_epsilon is not None else float("nan"),
        "noise_source": f.noise_source, "verdict": f.verdict,
    } for name, f in rows])
