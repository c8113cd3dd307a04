r"""Honest outcomes (specs/effects.md, "Outcomes of a diagnosis"): what a name must show beyond the tests of
the selector, and when two candidates are equally good.  Generic over candidates: each rule reads only the
candidate's `CandidateParam`s (null, bounds, `plausible`, `limits`).

- A value that is a physical limit (`limits`: a thermal rate of 0, the adiabatic gas; a sharp knee) is the
  candidate's simpler law: a fit that stops there is held at it and judged with one parameter fewer
  (`limits`), never rejected as pinned.
- A fitted value at a bound, or within its standard error of one, that is neither its null nor a physical
  limit nor a declared range's edge is pinned there, and its candidate is not named (`pinned_at_bound`).
- A candidate is named only when some free parameter of it lies more than one standard error from its null
  (|θ − θ₀| > se; alt-only parameters have no null and do not count): `at_null`.
- A fitted value outside the parameter's plausible range (default: its bounds) is implausible, not named.
- The practical threshold on n held-out points: G(n) = max(G₀, χ²_n⁻¹(1 − α_G)/n) (`gap_threshold`), with
  G₀ = `GAP_RED_CHI2` the size of a gap worth naming and the noise's own 1 − α_G quantile where few points
  are held out (n = 444, the paper's programme: G = G₀).  The floors of `data` carry the model's measured
  error, so a nominal campaign's held-out χ²/n is 0.94 (pure noise: 0.87–1.14): G₀ = 1.3 leaves room for
  the noise and a model error of √0.3 ≈ 0.55 σ RMS beyond it, and no more.
- The drop test: with the effect removed and the rest refitted, the held-out reduced χ² must rise above G,
  and by more than G − 1, the threshold's margin over the noise (χ²/n = 1), in units of the full model's
  overdispersion ĉ = max(1, χ²/n) (a `partial` far above the noise must gain in proportion):
  χ²_drop/n > G and (χ²_drop/n − χ²/n)/ĉ > G − 1.
- `ambiguous` needs every candidate of it to close the held-out gap: χ²_test/n ≤ G (`closes`), the
  held-out data unable to tell the two apart (`told_apart`, Vuong's test for non-nested models), and the
  two explaining all the data equally well (`preferred`: the same test on every point, the fitted ones
  and the decays with the held-out ones, with Schwarz's correction for the parameters fitted).  The
  decays and the other pressures often tell what one held-out pressure cannot: a roll inertia from a
  sprung mass by the decays' roll frequency.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hiscli.distributions import chi2_isf, norm_ppf
from hiscli.fitting.params import PRACTICAL_RED_CHI2

GAP_RED_CHI2 = 1.3  # G₀: a held-out reduced χ² above this is a practical gap (the floors hold model error)
GAP_ALPHA = 1e-3  # and above the noise's own quantile at this tail, where few points are held out
REMAINDER_RED_CHI2 = PRACTICAL_RED_CHI2  # a block of the residual map (tens of points) left in the remainder
ALPHA_APART = 0.01  # Vuong's test (`told_apart`), one-sided: the better model is the one tested
BOUND_RTOL = 1e-4  # of a parameter's scale: at its bound (as `FitReport.at_bound`)


def gap_threshold(n_test: int) -> float:
    """G(n) = max(G₀, χ²_n⁻¹(1 − α_G)/n): the held-out reduced χ² above which a gap is practical."""
    n = max(int(n_test), 1)
    return max(GAP_RED_CHI2, float(chi2_isf(GAP_ALPHA, n)) / n)


def closes(chi2_test: float, n_test: int) -> bool:
    """Does a model close the held-out gap to the practical threshold?"""
    return bool(chi2_test / max(n_test, 1) <= gap_threshold(n_test))


def vuong(r_a: np.ndarray, r_b: np.ndarray, k_a: int = 0, k_b: int = 0) -> float:
    """Vuong's statistic (1989) of model a against a non-nested model b, from their noise-weighted
    residuals on the same n points: ℓᵢ = r_b,i² − r_a,i² (twice the log-likelihood ratio per point) and
    V = (Σℓᵢ − (k_a − k_b) ln n)/(√n·s_ℓ), Schwarz's correction for the fitted parameters k (none for
    points no fit has seen).  V > 0 favours a; 0 when the two do not differ."""
    ell = np.asarray(r_b, float) ** 2 - np.asarray(r_a, float) ** 2
    sd = float(np.std(ell, ddof=1)) if ell.size > 1 else 0.0
    if not sd > 0:
        return 0.0
    return float((ell.sum() - (k_a - k_b) * np.log(ell.size)) / (np.sqrt(ell.size) * sd))


def told_apart(r_best: np.ndarray, r_rival: np.ndarray) -> bool:
    """Do the held-out data prefer the better of two non-nested models significantly (`vuong` against the
    normal's 1 − α quantile, α = `ALPHA_APART`)?  A relative rule on χ² cannot say this: 444 points at
    χ²/n = 1.0 against 1.1 differ by 44, far beyond the noise, while two look-alikes far above the noise
    may differ by more by chance."""
    return vuong(r_best, r_rival) > norm_ppf(1.0 - ALPHA_APART)


def preferred(v_all: float) -> int:
    """Look-alikes that each close the held-out gap, which the held-out data cannot tell apart: +1 (−1)
    when all the data, the fitted points and the decays with the held-out ones, prefer the first (the
    second) significantly (`vuong` with Schwarz's correction, the same α), 0 when they explain the data
    equally well, and are `ambiguous` (effects.md)."""
    z = norm_ppf(1.0 - ALPHA_APART)
    return 1 if v_all > z else -1 if v_all < -z else 0


def limits(cand, values: dict[str, float]) -> dict[str, float]:
    """The parameters of `cand` at a value that is a physical limit of its law (`CandidateParam.limit_of`,
    within BOUND_RTOL of its scale): name -> that value."""
    hits = {p.name: p.limit_of(values[p.name], BOUND_RTOL) for p in cand.params}
    return {n: hit[0] for n, hit in hits.items() if hit}


def pinned_at_bound(p, value: float, se: float | None) -> bool:
    """Is a fitted value pinned at a bound that is neither its null nor a physical limit of the law (nor a
    declared range's edge)?  At it (within BOUND_RTOL of its scale, as `FitReport.at_bound`), or within its
    standard error of it: the fit would go past it.  A valve's knee at 1.003e-5 ± 2.0e-6 m³/s against the
    1e-5 below which a valve is a friction in disguise (`valve_nonlinearity.KNEE_MIN`) was named for a
    regularised friction."""
    if p.declared or se is None:  # held (not fitted), or declared
        return False
    tol = max(BOUND_RTOL * p.scale, se if np.isfinite(se) else 0.0)
    return any(abs(value - b) <= tol and not np.isclose(b, p.null) and not p.limit_at(b)
               for b in (p.lower, p.upper))


def plausible(p) -> tuple[float, float]:
    rng = getattr(p, "plausible", None)
    return (p.lower, p.upper) if rng is None else rng


def implausible(cand, values: dict[str, float], held: Sequence[str] = ()) -> list[str]:
    """`name = value outside lo..hi` for each free, non-null value outside its plausible range."""
    if cand.is_null(values):
        return []
    out = []
    for p in cand.params:
        lo, hi = plausible(p)
        v = values[p.name]
        if p.name not in held and abs(v - p.null) > 1e-6 * p.scale and not lo <= v <= hi:
            out.append(f"{p.name} = {v:.4g} outside {lo:.4g}..{hi:.4g}")
    return out


def at_null(key: str, cand, values: dict[str, float], stderr: dict[str, float],
            held: Sequence[str] = ()) -> bool:
    """Is every free parameter (alt-only ones aside) within its standard error of its null?  A parameter
    without a finite standard error is not taken as at its null."""
    judged = [p for p in cand.params if not p.alt_only and p.name not in held]
    if not judged:
        return False
    for p in judged:
        se = stderr.get(f"{key}.{p.name}", np.nan)
        if not (np.isfinite(se) and abs(values[p.name] - p.null) <= se):
            return False
    return True


def value_reasons(key: str, cand, values: dict[str, float], stderr: dict[str, float],
                  held: Sequence[str] = ()) -> list[str]:
    """Why a fitted candidate may not be named on its values: implausible, or within se of its null."""
    out = [f"implausible: {x}" for x in implausible(cand, values, held)]
    if not cand.is_null(values) and at_null(key, cand, values, stderr, held):
        out.append("within its standard error of the null")
    return out


def drop_reasons(red_full: float, red_drop: float, n_test: int) -> list[str]:
    """The drop test on held-out reduced χ² (with the effect, and refitted without it), n_test points."""
    g, c = gap_threshold(n_test), max(1.0, red_full)
    if red_drop > g and (red_drop - red_full) / c > g - 1.0:
        return []
    return [f"does not matter on the held-out data: without it the held-out reduced χ² is {red_drop:.3g} "
            f"(with it {red_full:.3g}; a name must raise it above {g:.3g} and by more than "
            f"{(g - 1) * c:.3g})"]
