"""The fit of shared poles to a window: variable projection (Golub-Pereyra, Kaufman's Jacobian), the
standard errors, the significance of each pole and the pruned fit (module docstring, steps 5 and 7)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.optimize import least_squares

from hiscli.analysis.decay.params import MAX_FIT_RATE_HZ, N_LIN, NOISE_EXCESS, NUISANCE_ZETA
from hiscli.analysis.decay.pencil import _block_mean, _lsq_qr, _near
from hiscli.distributions import f_isf


class _VarPro:
    """r(θ) = (I − Φ Φ⁺) Y for θ = (α_1, β_1, …), Φ = [1, t, e^{-α t} cos β t, e^{-α t} sin β t]."""

    def __init__(self, t: np.ndarray, Y: np.ndarray):
        self.t, self.Y = t, Y
        self._x = None

    def basis(self, x: np.ndarray):
        Ec, Es = _pole_columns(self.t, x[0::2], x[1::2])
        return np.column_stack([np.ones_like(self.t), self.t, Ec, Es]), Ec, Es

    def _eval(self, x: np.ndarray) -> None:
        if self._x is not None and np.array_equal(x, self._x):
            return
        if not np.all(np.isfinite(x)):
            raise FloatingPointError("non-finite pole parameters")
        Phi, Ec, Es = self.basis(x)
        Q, R = np.linalg.qr(Phi)
        QtY = Q.T @ self.Y
        self.coef = np.linalg.lstsq(R, QtY, rcond=None)[0]
        self.resid = self.Y - Q @ QtY
        self.Q, self.Ec, self.Es = Q, Ec, Es
        self._x = x.copy()

    def fun(self, x: np.ndarray) -> np.ndarray:
        self._eval(x)
        return self.resid.ravel()

    def jac(self, x: np.ndarray) -> np.ndarray:
        self._eval(x)
        p = len(x) // 2
        n, C = self.Y.shape
        cc, cs = self.coef[N_LIN:N_LIN + p], self.coef[N_LIN + p:]  # (p, C)
        Ec, Es, t = self.Ec[:, :, None], self.Es[:, :, None], self.t[:, None, None]
        D = np.empty((n, p, 2, C))
        D[:, :, 0] = -t * (Ec * cc + Es * cs)  # ∂(Φc)/∂α
        D[:, :, 1] = t * (Ec * cs - Es * cc)  # ∂(Φc)/∂β
        Dm = D.reshape(n, 2 * p * C)
        Dm = Dm - self.Q @ (self.Q.T @ Dm)  # project out the linear parameters (Kaufman)
        return -Dm.reshape(n, 2 * p, C).transpose(0, 2, 1).reshape(n * C, 2 * p)


@dataclass
class _Fit:
    poles: np.ndarray  # complex, Im > 0
    cov: np.ndarray  # (2p, 2p) of (α_1, β_1, ...)
    resid_ms: np.ndarray  # per channel mean squared weighted residual
    coef: np.ndarray  # (N_LIN + 2p, C) weighted units: offset, drift, cos, sin


def _nls(y: np.ndarray, fs: float, poles0: np.ndarray) -> _Fit:
    """Variable-projection fit of shared poles to y (n, C) (weighted units), t from the first sample.

    Levenberg-Marquardt on u = (ln α_k, β_k) (α > 0 without bounds; the sign of β is immaterial).
    """
    q = max(1, int(np.ceil(fs / MAX_FIT_RATE_HZ)))
    yq = _block_mean(y, q)
    t = np.arange(len(yq)) * (q / fs)
    vp = _VarPro(t, yq)
    a0 = np.maximum(-poles0.real, 1e-4)
    u0 = np.column_stack([np.log(a0), np.abs(poles0.imag)]).ravel()

    def to_ab(u: np.ndarray) -> np.ndarray:
        x = u.copy()
        x[0::2] = np.exp(np.clip(u[0::2], -15.0, 15.0))
        return x

    def jac(u: np.ndarray) -> np.ndarray:
        x = to_ab(u)
        J = vp.jac(x)
        J[:, 0::2] *= x[0::2]
        return J

    try:
        sol = least_squares(lambda u: vp.fun(to_ab(u)), u0, jac=jac, method="lm", x_scale="jac",
                            max_nfev=min(120, 20 * (len(u0) + 1)), xtol=1e-8, ftol=1e-10, gtol=1e-10)
        x = to_ab(sol.x)
    except (np.linalg.LinAlgError, FloatingPointError):  # a wild step: bounded trust-region instead
        vp._x = None
        x0 = to_ab(u0)
        lb, ub = np.tile([1e-6, 1e-6], len(a0)), np.tile([np.inf, np.pi * fs / q], len(a0))
        x0 = np.clip(x0, 2 * lb, 0.999 * ub)
        x = least_squares(vp.fun, x0, jac=vp.jac, bounds=(lb, ub), method="trf", x_scale=np.abs(x0),
                          max_nfev=200, xtol=1e-10, ftol=1e-12, gtol=1e-12).x
    x[1::2] = np.abs(x[1::2])
    vp._x = None
    vp._eval(x)
    J = vp.jac(x)
    n, C = yq.shape
    p = len(x) // 2
    # a pole that has left the data (α huge: its columns vanish) makes JᵀJ singular; the others keep
    # their covariance (pseudo-inverse), the dead one gets inf
    JtJ = J.T @ J
    dead = np.diag(JtJ) <= 1e-12 * max(float(np.max(np.diag(JtJ))), 1e-300)
    dead = np.repeat(dead[0::2] | dead[1::2], 2)
    cov = np.full((2 * p, 2 * p), np.inf)
    if (~dead).any():
        live = np.ix_(~dead, ~dead)
        try:
            inv = np.linalg.inv(JtJ[live])
            if _noise_is_steady(vp.resid):
                cov[live] = float(np.sum(vp.resid**2)) / max(n * C - 2 * p - (N_LIN + 2 * p) * C, 1) * inv
            else:  # noise that changes along the window (e.g. grows with the signal): the HC3 sandwich,
                # each squared residual over (1 − h)², h its leverage (the linear part's, Q Qᵀ, plus the
                # poles', J A⁻¹ Jᵀ); the early samples that carry the information have the largest h
                Jl = J[:, ~dead]
                h = np.repeat(np.sum(vp.Q**2, axis=1), C) + np.sum((Jl @ inv) * Jl, axis=1)
                e2 = vp.resid.ravel() ** 2 / np.maximum(1.0 - h, 0.05) ** 2
                cov[live] = inv @ ((Jl * e2[:, None]).T @ Jl) @ inv
        except np.linalg.LinAlgError:
            pass
    # block averaging scales the residue of each pole by H_q(s) (a phase delay and a tiny gain); refit
    # the linear part at full rate for the residues
    Phi, _, _ = _VarPro(np.arange(len(y)) / fs, y).basis(x)
    coef = _lsq_qr(Phi, y)
    res = y - Phi @ coef
    return _Fit(-x[0::2] + 1j * x[1::2], cov, np.mean(res ** 2, axis=0), coef)


@lru_cache(maxsize=4096)
def _f_bounds(d1: int, d2: int, alpha: float) -> tuple[float, float]:
    """The two-sided acceptance interval of F(d1, d2) at `alpha` (cached: the same windows recur)."""
    return float(f_isf(1 - alpha / 2, d1, d2)), float(f_isf(alpha / 2, d1, d2))


def _noise_is_steady(resid: np.ndarray, alpha: float = 0.01) -> bool:
    """F test of one noise level along the window: mean r² over its first quarter against the rest
    (two-sided at `alpha`)."""
    n1 = len(resid) // 4
    if n1 < 4:
        return True
    d1, d2 = n1 * resid.shape[1], (len(resid) - n1) * resid.shape[1]
    ratio = float(np.mean(resid[:n1] ** 2) / max(float(np.mean(resid[n1:] ** 2)), 1e-300))
    lo, hi = _f_bounds(d1, d2, alpha)
    return bool(lo <= ratio <= hi)


def _modal_params(fit: _Fit) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """ω_n, ζ and their standard errors (delta method) for every pole of a fit."""
    a, b = -fit.poles.real, fit.poles.imag
    wn = np.hypot(a, b)
    zeta = a / wn
    wn_se, z_se = np.empty_like(wn), np.empty_like(wn)
    for k in range(len(wn)):
        c = fit.cov[2 * k:2 * k + 2, 2 * k:2 * k + 2]
        if not np.all(np.isfinite(c)):
            wn_se[k] = z_se[k] = np.inf
            continue
        g_w = np.array([a[k], b[k]]) / wn[k]
        g_z = np.array([b[k] ** 2, -a[k] * b[k]]) / wn[k] ** 3
        wn_se[k] = np.sqrt(max(g_w @ c @ g_w, 0.0))
        z_se[k] = np.sqrt(max(g_z @ c @ g_z, 0.0))
    return wn, zeta, wn_se, z_se


def _pole_energy(fit: _Fit, n: int, fs: float) -> np.ndarray:
    """Σ_t Σ_c (contribution of pole k)² in weighted (noise = 1) units, for every pole."""
    p = len(fit.poles)
    t = np.arange(n) / fs
    env = np.exp(-np.outer(t, -fit.poles.real))
    wt = np.outer(t, fit.poles.imag)
    Ec, Es = env * np.cos(wt), env * np.sin(wt)
    out = np.empty(p)
    for k in range(p):
        m = np.outer(Ec[:, k], fit.coef[N_LIN + k]) + np.outer(Es[:, k], fit.coef[N_LIN + p + k])
        out[k] = np.sum(m * m)
    return out


def _pole_columns(t: np.ndarray, alpha: np.ndarray, beta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """e^{-α t} cos β t and e^{-α t} sin β t (n, p) of poles s = −α + jβ: the damped-sine columns of Φ."""
    env = np.exp(-np.outer(t, alpha))
    wt = np.outer(t, beta)
    return env * np.cos(wt), env * np.sin(wt)


def _ssr_of(Phi: np.ndarray, y: np.ndarray) -> float:
    """Residual sum of squares of the linear fit of y on the columns of Phi."""
    r = y - Phi @ _lsq_qr(Phi, y)
    return float(np.sum(r * r))


def _ssr_gains(y: np.ndarray, fs: float, poles, cands=None) -> np.ndarray:
    """Rises and falls of the residual sum of squares of the linear fit (offset, drift, residues; poles
    fixed), the pole columns computed once for all the fits.

    Without `cands`: for each pole, the rise when it is left out (its unique contribution, the
    likelihood-ratio statistic of the pole, noise = 1).  With `cands`: for each candidate, the fall when
    it is added to `poles`."""
    t = np.arange(len(y)) / fs
    lin = np.column_stack([np.ones_like(t), t])
    ps = np.asarray(poles, complex)
    hc, hs = _pole_columns(t, -ps.real, ps.imag)
    full = _ssr_of(np.column_stack([lin, hc, hs]), y)
    if cands is None:
        return np.array([_ssr_of(np.column_stack([lin, np.delete(hc, k, 1), np.delete(hs, k, 1)]), y) - full
                         for k in range(hc.shape[1])])
    zp = np.asarray(cands, complex)
    zc, zs = _pole_columns(t, -zp.real, zp.imag)
    return np.array([full - _ssr_of(np.column_stack([lin, hc, zc[:, j], hs, zs[:, j]]), y)
                     for j in range(zc.shape[1])])


def _model(fit: _Fit, n: int, fs: float) -> np.ndarray:
    """The fitted model (n, C) in weighted units, t from the window start."""
    x = np.column_stack([-fit.poles.real, fit.poles.imag]).ravel()
    Phi, _, _ = _VarPro(np.arange(n) / fs, np.empty((n, 1))).basis(x)
    return Phi @ fit.coef


def _far(z: complex, poles) -> bool:
    """z is a new candidate: its ω_n is more than 15 % from every pole of `poles`."""
    return all(abs(abs(z) - abs(p)) > 0.15 * abs(p) for p in poles)


def _window_noise(y: np.ndarray) -> float:
    """v = mean over the window y (n, C) and its channels of (Δ²y)²/6: the white-noise variance (E[(Δ²e)²]
    = 6σ² for white e) plus what the decay adds (a mode of ω_n passes with gain (ω_n/f_s)⁴/6)."""
    return float(np.mean(np.diff(y, n=2, axis=0) ** 2) / 6.0) if len(y) > 2 else 1.0


def _noise_unit(v: float, fit: _Fit | None, excess: float) -> float:
    """The noise variance (pre-trigger noise units) that the pole gains of a window are judged in.

    u = min(v, s²): v from `_window_noise`, s² the mean square residual of the window's current fit; both
    hold the noise variance plus something (the decay's second differences, or the misfit), so the smaller
    is the tighter.  u when u > `excess` (noise that grows with the signal: the pre-trigger σ understates
    the window's noise, and noise lines would pass as poles), else 1; 1 without a fit.
    """
    u = min(v, float(np.mean(fit.resid_ms))) if fit is not None else 1.0
    return u if u > excess else 1.0


def _fit_pruned(y: np.ndarray, fs: float, base: np.ndarray, cands=(), strict: bool = True,
                excess: float = NOISE_EXCESS) -> _Fit | None:
    """NLS fit of the poles `base`, pruned until all are sound; then greedy forward selection of `cands`.

    Pruning (`_prune`) drops a pole when
    - its relative standard error (ω_n or ζ) exceeds 25 %; for a transient (ζ ≥ 0.9: a non-oscillatory
      part of the response such as hydraulic relaxation, kept as a nuisance term and never named) when
      that of |s| exceeds 50 %;
    - it does not complete a quarter cycle in the window, or duplicates another pole;
    - its contribution dwarfs the data (cancelling pairs);
    - its gain (rise of the residual sum of squares, noise = 1, without it: `_ssr_gains`) is below
      30 + 3 ln(n·C); the best noise line a fit can pick out of white noise gains ~2 ln(n·C).
    While the window start is still moving (`strict` False) there is no limit on the standard error and
    the gain limit is 10 + 2 ln(n·C): a mode weak in the late, conservative window becomes strong once
    the window reaches the push.  Gains are in noise units: the pre-trigger σ, or the window's own white-noise
    level when that is more than `excess` times larger (`_noise_unit`).

    Candidates (pencil poles; those within 15 % in ω_n of a pole already in the model are skipped) are
    tried one at a time, strongest first (gain in a linear fit with the model's poles, at least
    30 + 3 ln(n·C)), and kept when the refit keeps more poles.  Adding
    one at a time keeps near-collinear seed sets from collapsing the fit.  None when no sound pole is
    left.
    """
    n, C = y.shape
    t_span = n / fs
    v = _window_noise(y)
    e_add = 30.0 + 3.0 * np.log(n * C)
    fit = _prune(y, fs, np.asarray(base, complex), strict, v, excess) if len(base) else None
    have = list(fit.poles) if fit is not None else []
    cands = [z for z in cands if z.imag >= np.pi / (2.0 * t_span) and -z.real / abs(z) < 0.95]
    tried: list[complex] = []
    while True:
        todo = [z for z in cands if _far(z, have) and _far(z, tried)]
        if not todo:
            return fit
        energy = _ssr_gains(y, fs, have, todo)  # gain of a linear fit with the poles and the candidate
        energy[~np.isfinite(energy)] = 0.0
        k = int(np.argmax(energy))
        z = todo[k]
        tried.append(z)
        if energy[k] < e_add * _noise_unit(v, fit, excess):
            return fit
        trial = _prune(y, fs, np.array(have + [z]), strict, v, excess)
        if trial is not None and len(trial.poles) > len(have):
            fit, have = trial, list(trial.poles)


def _prune(y: np.ndarray, fs: float, poles: np.ndarray, strict: bool, v: float = 1.0,
           excess: float = NOISE_EXCESS) -> _Fit | None:
    """The pruning loop of `_fit_pruned`; `v`, `excess`: the window's noise unit (`_noise_unit`)."""
    n, C = y.shape
    t_span = n / fs
    e_min = 30.0 + 3.0 * np.log(n * C) if strict else 10.0 + 2.0 * np.log(n * C)
    e_max = 100.0 * float(np.sum(y * y))
    se_max = 0.25 if strict else np.inf
    while True:
        fit = _nls(y, fs, poles)
        wn, zeta, wn_se, z_se = _modal_params(fit)
        energy = np.maximum(_pole_energy(fit, n, fs), 1e-300)
        gain = _ssr_gains(y, fs, fit.poles) if len(fit.poles) > 1 else energy
        # badness: relative SE; the worst category goes first, the weakest pole within a category
        bad = np.maximum(wn_se / wn, z_se / np.maximum(zeta, 0.01))
        tr = zeta >= NUISANCE_ZETA  # a transient: only its rate |s| must be determined (to 50 %)
        bad[tr] = wn_se[tr] / wn[tr] / 2.0
        bad = np.where(np.isfinite(bad), bad, 1e9 + 1.0 / energy)  # undetermined
        weak = gain < e_min * _noise_unit(v, fit, excess)
        bad[weak] = np.maximum(bad[weak], 1e6 / np.maximum(gain[weak], 1e-300))
        dup = [j for i in range(len(wn)) for j in range(i + 1, len(wn)) if _near(fit.poles[i], fit.poles[j])]
        degenerate = (fit.poles.imag < np.pi / (2.0 * t_span)) | ~np.isfinite(energy)
        degenerate |= energy > e_max
        degenerate[dup[:1]] = True
        bad[degenerate] = 1e12 + 1.0 / np.minimum(energy[degenerate], 1e300)
        if bad.max() < 1e6 and bad.max() <= se_max:
            return fit
        # degenerate, insignificant and undetermined (SE > 100 %) poles go all at once, otherwise the
        # worst-determined one
        drop = np.nonzero(bad >= 1.0)[0] if bad.max() >= 1.0 else [int(np.argmax(bad))]
        if len(drop) >= len(poles):
            return None
        poles = np.delete(fit.poles, drop)
