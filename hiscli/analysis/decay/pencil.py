"""The seed poles of a free decay: matrix pencil (ESPRIT) with a stabilisation check (module docstring,
step 4)."""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from hiscli.analysis.decay.params import KAPPA, MAX_MODES, SEED_RATE_HZ


def _block_mean(y: np.ndarray, q: int) -> np.ndarray:
    m = len(y) // q
    return y[: m * q].reshape(m, q, y.shape[1]).mean(axis=1) if q > 1 else y


def _lsq_qr(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """min ||A X − B|| by QR (LAPACK's SVD-based drivers are avoided: erratic under thread contention)."""
    Q, R = np.linalg.qr(A)
    return np.linalg.lstsq(R, Q.T @ B, rcond=None)[0]


def _esprit(U: np.ndarray, order: int, dt: float) -> np.ndarray:
    Um = U[:, :order]
    A = _lsq_qr(Um[:-1], Um[1:])
    z = np.linalg.eigvals(A).astype(complex)
    z = z[np.abs(z) > 1e-12]
    return np.log(z) / dt


def _physical(s: np.ndarray, t_span: float, nyq_rad: float) -> np.ndarray:
    """Oscillatory, decaying poles that the window can resolve (Im s > 0)."""
    s = s[(s.imag > 0) & (s.real < 0)]
    if len(s) == 0:
        return s
    zeta = -s.real / np.abs(s)
    keep = (zeta < 0.95) & (s.imag > np.pi / (2.0 * t_span)) & (np.abs(s) < 0.8 * nyq_rad)
    return s[keep]


def _near(a: complex, b: complex) -> bool:
    wa, wb = abs(a), abs(b)
    za, zb = -a.real / wa, -b.real / wb
    return abs(wa - wb) < 0.05 * wa and abs(za - zb) < 0.05 + 0.2 * za


def seed_poles(y: np.ndarray, fs: float, max_modes: int = MAX_MODES) -> np.ndarray:
    """Matrix-pencil (ESPRIT) pole estimates of the free decay y (n, n_channels), with a stabilisation check.

    The data are block-averaged to ~100 Hz (an FIR filter: it changes residues, not poles).  With the
    stacked Hankel matrices H_c (L × K, L ≤ 150) of all channels, G = Σ_c H_c H_cᵀ = U Λ Uᵀ; the model
    order M counts the eigenvalues above max(4·median Λ, 1e-10·max Λ) (at least 4); poles z = eig(U_M↑⁺ U_M↓),
    s = ln z / Δt.  A pole of order M is stable when orders M+1 and M+2 reproduce it (`_near`).  The
    physical poles of order M are returned, the stable ones first when more than `max_modes`; spurious
    ones are left to the significance tests of the nonlinear fit (`_fit_pruned`), since a heavily damped
    mode in noise need not be stable to 5 % across orders.  Returns complex s (Im > 0), rad/s.
    """
    y = np.asarray(y, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    q = max(1, int(fs // SEED_RATE_HZ))
    yd = _block_mean(y, q)
    dt = q / fs
    m = len(yd)
    L = int(min(max(m // 3, 4), 150))
    if m - L < 4:
        return np.empty(0, complex)
    G = np.zeros((L, L))
    for c in range(yd.shape[1]):
        H = sliding_window_view(yd[:, c], L)
        G += H.T @ H
    ev, U = np.linalg.eigh(G)
    ev, U = np.clip(ev[::-1], 0.0, None), U[:, ::-1]
    n_sig = int(np.sum(ev > max(KAPPA * np.median(ev), 1e-10 * ev[0])))
    m0 = int(np.clip(n_sig, 4, min(2 * max_modes + 1, L - 4)))
    t_span = len(y) / fs
    nyq = np.pi / dt
    sets = [_physical(_esprit(U, k, dt), t_span, nyq) for k in (m0, m0 + 1, m0 + 2) if k <= L - 2]
    cand = sets[0]
    stable = np.array([all(any(_near(s, o) for o in other) for other in sets[1:]) for s in cand], dtype=bool)
    out = np.concatenate([cand[stable], cand[~stable]])[:max_modes]  # stable poles first
    return out[np.argsort(np.abs(out))]
