"""The window of one event's free decay: the event in noise units (`_prepare`), the start of the decay
moved back to where the force ends and forward again if the final poles need it, a missed pole
(`_fit_window`; module docstring, step 6)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import NoReturn

import numpy as np
from scipy.ndimage import uniform_filter1d

from hiscli.analysis.decay.impulse import _noise_std, find_impulse
from hiscli.analysis.decay.params import DecayFitParams
from hiscli.analysis.decay.pencil import seed_poles
from hiscli.analysis.decay.results import UnusableEvent
from hiscli.analysis.decay.varpro import (
    _far,
    _Fit,
    _fit_pruned,
    _model,
    _prune,
    _ssr_gains,
    _VarPro,
    _window_noise,
)
from hiscli.distributions import chi2_isf
from hiscli.errors import InputError
from hiscli.io.types import WHEELS


def _scan_start(yw: np.ndarray, fs: float, poles: np.ndarray, s2: np.ndarray, lo: int, i0: int,
                i_e: int, n_test: int = 2) -> int:
    """Move the window start back from i0 towards lo while the free-decay model explains its first samples.

    For each candidate start i the offsets and residues are re-solved (normal equations, updated one row
    at a time) on [i, i_e) with the poles fixed.  With z = r²/s2 (normalised squared residuals), the
    start may move to i while both the mean of z over the block [i, i + 40 ms) and over [i, i + 3) stay
    below their χ² bounds (tail probability 1e-5).  Only the first `n_test` columns (the sprung channels,
    where the push acts and its feed-through shows) are tested.  The start returned is the last accepted
    candidate plus a margin of max(2, 6 ms) samples, for the samples of a smoothly ending force that slip
    through.
    """
    if i0 <= lo:
        return i0
    nb, ns, thr_b, thr_s = _start_tests(fs, n_test)
    x = np.column_stack([-poles.real, poles.imag]).ravel()
    Phi, _, _ = _VarPro(np.arange(lo, i_e) / fs, yw).basis(x)
    scale = 1.0 / np.sqrt(np.mean(Phi ** 2, axis=0) + 1e-300)
    Phi = Phi * scale
    Y = yw[lo:i_e]
    k0 = i0 - lo
    G = Phi[k0:].T @ Phi[k0:]
    B = Phi[k0:].T @ Y[k0:]
    inv_s2 = 1.0 / s2[:n_test]
    best = k0
    for k in range(k0 - 1, -1, -1):
        ph = Phi[k]
        G += np.outer(ph, ph)
        B += np.outer(ph, Y[k])
        try:
            coef = np.linalg.solve(G, B)
        except np.linalg.LinAlgError:
            break
        r = Y[k:k + nb, :n_test] - Phi[k:k + nb] @ coef[:, :n_test]
        z = r * r * inv_s2
        if np.mean(z) > thr_b or np.mean(z[:ns]) > thr_s:
            break
        best = k
    if best == k0:
        return i0
    return lo + min(k0, best + max(2, int(round(0.006 * fs))))


@lru_cache(maxsize=64)
def _start_tests(fs: float, n_test: int) -> tuple[int, int, float, float]:
    """The window tests of a decay's start: block lengths (40 ms and 3 samples) and their χ² thresholds
    per degree of freedom at tail probability 1e-5, over `n_test` channels."""
    nb = max(8, int(round(0.04 * fs)))
    ns = 3
    return nb, ns, chi2_isf(1e-5, nb * n_test) / (nb * n_test), chi2_isf(1e-5, ns * n_test) / (ns * n_test)


def _check_start(yw: np.ndarray, fs: float, poles: np.ndarray, s2: np.ndarray, i0: int, i_e: int,
                 n_test: int = 2) -> int:
    """The first start ≥ i0 at which the model with `poles` passes the tests of `_scan_start` (plus its
    margin), moving forward one sample at a time (normal equations downdated a row at a time), at most
    0.4 s; i0 itself when it passes."""
    nb, ns, thr_b, thr_s = _start_tests(fs, n_test)
    x = np.column_stack([-poles.real, poles.imag]).ravel()
    Phi, _, _ = _VarPro(np.arange(i0, i_e) / fs, yw).basis(x)
    Phi = Phi / np.sqrt(np.mean(Phi ** 2, axis=0) + 1e-300)
    Y = yw[i0:i_e]
    G, B = Phi.T @ Phi, Phi.T @ Y
    inv_s2 = 1.0 / s2[:n_test]
    last = min(len(Y) - 2 * nb, int(0.4 * fs))
    for k in range(max(last, 0) + 1):
        if k:
            G -= np.outer(Phi[k - 1], Phi[k - 1])
            B -= np.outer(Phi[k - 1], Y[k - 1])
        try:
            coef = np.linalg.solve(G, B)
        except np.linalg.LinAlgError:
            return i0
        z = (Y[k:k + nb, :n_test] - Phi[k:k + nb] @ coef[:, :n_test]) ** 2 * inv_s2
        if np.mean(z) <= thr_b and np.mean(z[:ns]) <= thr_s:
            return i0 + (k + max(2, int(round(0.006 * fs))) if k else 0)
    return i0


@dataclass
class _Event:
    """One event prepared for the fit: the fitted channels in noise units and where the decay lies.

    `y` (n, C) the fitted recorded channels, `yw` = (y − bias)/σ, `ybr` the body coordinates (bounce and
    roll; a vehicle's bounce, roll, pitch) in noise units, `ya` the wheel channels left out of the fit
    (noise units; None when none), `Tm` the map from the recorded channels to the outputs (the body
    coordinates, then the wheels), `onset`, `i_c` (conservative end of the force) and `i_e` (end of the
    window) sample indices; the first `n_push` recorded channels are the body's (where the push acts)."""

    y: np.ndarray
    yw: np.ndarray
    ybr: np.ndarray
    ya: np.ndarray | None
    sig: np.ndarray
    bias: np.ndarray
    Tm: np.ndarray
    names: tuple[str, ...]
    onset: int
    i_c: int
    i_e: int
    fs: float
    where: str
    params: DecayFitParams
    n_push: int = 2

    @property
    def n(self) -> int:
        return len(self.y)

    def seeds(self, i: int) -> list[complex]:
        """Pencil poles on [i, i_e): of the fitted channels, of each body coordinate separately (bounce,
        roll, …: each is dominated by its own mode, so its pencil resolves that mode even when the joint
        pencil merges two heavily damped neighbours), and of the wheels left out of the fit (the poles are
        shared)."""
        fs, i_e = self.fs, self.i_e
        out = list(seed_poles(self.yw[i:i_e], fs))
        for c in range(self.ybr.shape[1]):
            out += list(seed_poles(self.ybr[i:i_e, c:c + 1], fs))
        return out + list(seed_poles(self.ya[i:i_e], fs)) if self.ya is not None else out

    def min_move(self) -> int:
        return max(2, int(self.params.min_start_move_s * self.fs))

    def s2(self, fit: _Fit) -> np.ndarray:
        return np.maximum(fit.resid_ms, self.params.min_noise_ms)

    def scan(self, poles: np.ndarray, s2: np.ndarray, i_s: int) -> int:
        return _scan_start(self.yw, self.fs, poles, s2, self.onset, i_s, self.i_e, self.n_push)

    def fail(self) -> NoReturn:
        have = (self.n - self.onset) / self.fs
        if have < 2.0:
            raise UnusableEvent(self.where, f"decay too short to fit: {have:.3g} s after the impulse onset, "
                                            "and no decaying oscillation could be fitted to it")
        raise UnusableEvent(self.where, "no oscillatory free decay found after the impulse")


def _prepare(data: np.ndarray, channels: list[str], used: list[str], y: np.ndarray, fs: float,
             offset_m: float, hint_s: float | None, where: str, params: DecayFitParams) -> _Event:
    """The half-car's event (`prepare_event`): outputs bounce = (sl + sr)/2, roll = (sl − sr)/(2·offset),
    then the fitted wheels as they are; the wheels left out of the fit offered as seeds."""
    C = y.shape[1]
    Tm = np.zeros((C, C))
    Tm[0, :2] = 0.5
    Tm[1, :2] = np.array([1.0, -1.0]) / (2.0 * offset_m)
    Tm[2:, 2:] = np.eye(C - 2)
    aux = [c for c in WHEELS if c in channels and c not in used]
    ya = np.column_stack([data[:, channels.index(c)] for c in aux]) if aux else None
    return prepare_event(y, fs, Tm, ("bounce", "roll") + tuple(used[2:]), 2, hint_s, where, params, aux=ya)


def prepare_event(y: np.ndarray, fs: float, Tm: np.ndarray, names: tuple[str, ...], n_body: int,
                  hint_s: float | None, where: str, params: DecayFitParams, *, n_push: int = 2,
                  aux: np.ndarray | None = None) -> _Event:
    """The impulse, the noise weights and the window end of one event: `y` (n, C) the fitted recorded
    channels, the first `n_push` of them the body's; `Tm` (n_out, C) maps them to the outputs `names`,
    the first `n_body` of which are the body coordinates; `aux` (n, A) channels left out of the fit whose
    pencils offer seeds (the poles are shared), or None."""
    n, C = y.shape
    onset, i_c = find_impulse(y[:, :n_push], fs, hint_s, where=where)
    if (n - i_c) / fs < params.min_decay_s:
        raise InputError(where, f"decay too short to fit: {(n - onset) / fs:.3g} s after the impulse "
                                f"(need ≥ {params.min_decay_s + (i_c - onset) / fs:.3g} s)")
    sig = _noise_std(y, onset, fs)
    pre_end = max(0, onset - int(params.pre_guard_s * fs))
    bias = np.mean(y[:pre_end], axis=0) if pre_end >= params.min_pre_samples else np.zeros(C)
    yw = (y - bias) / sig
    # end of the window: the weighted envelope back at the noise level, plus a generous margin
    env = np.sqrt(uniform_filter1d(np.mean(yw ** 2, axis=1), size=max(3, int(params.envelope_s * fs)),
                                   mode="nearest"))
    loud = np.nonzero(env[i_c:] > params.loud)[0]
    i_last = i_c + (int(loud[-1]) if len(loud) else 0)
    i_e = int(min(n, i_last + int(params.end_margin_s * fs) + (i_last - i_c) // 2))
    i_e = max(i_e, min(n, i_c + int(params.min_decay_s * fs)))
    # channels left out of the fit (the wheels) still show the wheel-hop poles clearly; they are offered
    # as candidates (the poles are shared), kept only if significant in the fitted channels
    ya = None
    if aux is not None and np.all(np.isfinite(aux)):
        ya = (aux - np.mean(aux[: max(1, pre_end)], axis=0)) / _noise_std(aux, onset, fs)
    Tb = Tm[:n_body, :n_push]
    ybr = (y[:, :n_push] - bias[:n_push]) @ Tb.T
    ybr = ybr / np.sqrt((Tb ** 2) @ sig[:n_push] ** 2)
    return _Event(y=y, yw=yw, ybr=ybr, ya=ya, sig=sig, bias=bias, Tm=Tm, names=tuple(names), onset=onset,
                  i_c=i_c, i_e=i_e, fs=fs, where=where, params=params, n_push=n_push)


def _fit_window(ev: _Event) -> tuple[_Fit, int]:
    """The poles and the start of the free decay (module docstring, steps 4–6): move the start back while
    the model explains it, look for a missed pole when it stops, prune strictly, and move the start
    forward again if the poles that stay do not explain it."""
    yw, fs, i_e = ev.yw, ev.fs, ev.i_e
    # candidates from the conservative window and from one starting halfway into the push (richer in
    # signal; poles the push adds there fail the significance tests of the fit)
    i_s = ev.i_c
    half_in = list(seed_poles(yw[(ev.onset + i_s) // 2:i_e], fs))
    excess = ev.params.noise_excess
    fit = _fit_pruned(yw[i_s:i_e], fs, [], ev.seeds(i_s) + half_in, strict=False, excess=excess)
    if fit is None:
        ev.fail()
    i_seeded = i_s
    for _ in range(ev.params.max_start_passes):
        i_new = ev.scan(fit.poles, ev.s2(fit), i_s)
        if i_s - i_new > ev.min_move():
            i_s = i_new
            # new candidates once it moved far enough
            cand = ev.seeds(i_s) if i_seeded - i_s > ev.params.reseed_after_s * fs else []
            i_seeded = i_s if cand else i_seeded
            fit = _fit_pruned(yw[i_s:i_e], fs, fit.poles, cand, strict=False, excess=excess)
            if fit is None:
                ev.fail()
            continue
        trial = _missed_pole(ev, fit, i_s)
        if trial is None:
            break
        fit = trial
    fit = _fit_pruned(yw[i_s:i_e], fs, fit.poles, excess=excess)
    if fit is None:
        ev.fail()
    # the final poles must explain the start of their window too (a pole dropped by the strict pruning
    # may have been what let the start move back): if not, move the start forward until they do
    i_chk = _check_start(yw, fs, fit.poles, ev.s2(fit), i_s, i_e, ev.n_push)
    if i_chk > i_s:
        i_s = i_chk
        fit = _fit_pruned(yw[i_s:i_e], fs, fit.poles, excess=excess)
        if fit is None:
            ev.fail()
    return fit, i_s


def _missed_pole(ev: _Event, fit: _Fit, i_s: int) -> _Fit | None:
    """Once the start no longer moves: a pole the model misses (pencils on its residual, on the channels,
    bounce, roll and the wheels), strongest first; the refit with it, if the window start can then move
    back, else None."""
    fs, i_e = ev.fs, ev.i_e
    y_w = ev.yw[i_s:i_e]
    cand = list(seed_poles(y_w - _model(fit, i_e - i_s, fs), fs)) + ev.seeds(i_s)
    cand = [z for z in cand if _far(z, fit.poles) and z.imag >= np.pi / (2.0 * (i_e - i_s) / fs)]
    cand = [cand[j] for j in np.argsort(-_ssr_gains(y_w, fs, fit.poles, cand), kind="stable")]
    s2 = ev.s2(fit)
    for z in cand[:ev.params.missed_candidates]:
        # cheap test first: with the candidate as seeded (no refit), can the start move at all?
        if i_s - ev.scan(np.append(fit.poles, z), s2, i_s) <= 0:
            continue
        trial = _prune(y_w, fs, np.append(fit.poles, z), False, _window_noise(y_w), ev.params.noise_excess)
        if trial is None or len(trial.poles) <= len(fit.poles):
            continue
        if i_s - ev.scan(trial.poles, ev.s2(trial), i_s) > ev.min_move():
            return trial
    return None
