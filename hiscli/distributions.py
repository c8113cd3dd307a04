"""The few distribution functions the statistics of hiscli use, straight from `scipy.special`.

They are the functions `scipy.stats` itself evaluates (`chi2.sf` is `chdtrc`, `t.ppf` is `stdtrit`, ...),
without importing `scipy.stats`, which costs about 0.3 s at every start of `his`.
"""

from __future__ import annotations

from scipy import special


def chi2_sf(x, k):
    """P(χ²_k > x)."""
    return special.chdtrc(k, x)


def chi2_isf(p, k):
    """x with P(χ²_k > x) = p."""
    return special.chdtri(k, p)


def f_isf(p, d1, d2):
    """x with P(F(d1, d2) > x) = p."""
    return special.fdtri(d1, d2, 1.0 - p)


def t_ppf(q, dof):
    """x with P(t_dof ≤ x) = q (Student's t)."""
    return special.stdtrit(dof, q)


def t_sf(x, dof):
    """P(t_dof > x) (Student's t)."""
    return special.stdtr(dof, -x)


def norm_ppf(q):
    """x with P(N(0, 1) ≤ x) = q."""
    return special.ndtri(q)
