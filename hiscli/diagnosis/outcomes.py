r"""Honest outcomes (specs/effects.md, "Outcomes of a diagnosis"): what a name must show beyond the tests of
the selector, and when two candidates are equally good.  Generic over candidates: each rule reads only the
candidate's `CandidateParam`s (null, bounds, `plausible`, `limits`).

- A value that is a physical limit (`limits`: a thermal rate of 0, the adiabatic gas; a sharp knee) is the
  candidate's simpler law: a fit that stops there is held at it and judged with one parameter fewer
  (`limits`), never rejected as pinned.
- A candidate is named only when some free parameter of it lies more than one standard error from its null
  (|θ − θ₀| > se; alt-only parameters have no null and do not count): `at_null`.
- A fitted value outside the parameter's plausible range (default: its bounds) is implausible, not named.
- The drop test: with the effect removed and the rest refitted, the held-out reduced χ² must rise above the
  practical threshold G (`GAP_RED_CHI2`), and by more than G − 1, the threshold's margin over the noise
  (χ²/n = 1): χ²_drop/n > G and χ²_drop/n − χ²/n > G − 1.
- `ambiguous` needs every candidate of it to close the held-out gap: χ²_test/n ≤ G (`closes`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hiscli.fitting.params import PRACTICAL_RED_CHI2

GAP_RED_CHI2 = PRACTICAL_RED_CHI2  # held-out reduced χ² above this is a practical gap (2)
BOUND_RTOL = 1e-4  # of a parameter's scale: at its bound (as `FitReport.at_bound`)


def closes(chi2_test: float, n_test: int) -> bool:
    """Does a model close the held-out gap to the practical threshold?"""
    return bool(chi2_test / max(n_test, 1) <= GAP_RED_CHI2)


def limits(cand, values: dict[str, float]) -> dict[str, float]:
    """The parameters of `cand` at a value that is a physical limit of its law (`CandidateParam.limit_of`,
    within BOUND_RTOL of its scale): name -> that value."""
    hits = {p.name: p.limit_of(values[p.name], BOUND_RTOL) for p in cand.params}
    return {n: hit[0] for n, hit in hits.items() if hit}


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


def drop_reasons(red_full: float, red_drop: float) -> list[str]:
    """The drop test on held-out reduced χ² (with the effect, and refitted without it)."""
    if red_drop > GAP_RED_CHI2 and red_drop - red_full > GAP_RED_CHI2 - 1.0:
        return []
    return [f"does not matter on the held-out data: without it the held-out reduced χ² is {red_drop:.3g} "
            f"(with it {red_full:.3g}; a name must raise it above {GAP_RED_CHI2:g} and by more than "
            f"{GAP_RED_CHI2 - 1:g})"]
