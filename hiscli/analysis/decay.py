r"""Free-decay modal identification (the input of the paper's Theory 1).

Each event of a free-decay recording is a human push on one side of the sprung mass; afterwards the
bounce and roll modes (and, briefly, the wheel-hop modes) decay freely.  After the force is over every
channel c is a sum of damped exponentials with poles shared by all channels:

    y_c(t) = d_c + g_c t + Σ_k e^{-α_k t} (a_{ck} cos β_k t + b_{ck} sin β_k t)
           = d_c + g_c t + Σ_k Re[R_{ck} e^{s_k t}],

    s_k = -α_k + jβ_k,   R_{ck} = a_{ck} - j b_{ck},   ω_n = |s_k|,   ζ = -Re s_k / |s_k|,

with t measured from the start of the fitted window; d_c + g_c t is a sensor offset and slow drift
(a drift of a few per cent of the peak otherwise biases the heavily damped bounce).  The fit runs on
the recorded channels sprung_left, sprung_right (independent noise); bounce = (sl + sr)/2 and
roll = (sl − sr)/(2·offset) are linear in them, so their poles are the same and their residues follow
linearly — this is the joint bounce/roll fit with the noise correlation between bounce and roll
respected.  Results are reported for
bounce (m/s²) and roll (rad/s²).  The wheel channels can join the fit (`use_wheels`), off by default.

Method, per event:

1. Checks: finite samples, no clipped (flat-topped) channel.  After the fit (step 9), quality gates.
2. `find_impulse`: onset from the smoothed |a| of the sprung channels against the pre-trigger noise,
   and a conservative (late) end of the forced part (see its docstring).
3. Channels are weighted by 1/σ_c (σ_c: pre-trigger noise std), so the joint fit is a maximum-likelihood
   fit for white noise.
4. Seed: matrix pencil (ESPRIT on the stacked multi-channel Hankel matrix of data block-averaged to
   ~100 Hz).  Model order = number of Hankel singular values clearly above the noise floor; poles stable
   (ω_n within 5 %, ζ within 0.05 + 20 %) across three consecutive model orders are preferred.
5. Fit: variable projection (Golub-Pereyra with Kaufman's Jacobian) — the poles (α_k, β_k) by
   `scipy.optimize.least_squares` (Levenberg-Marquardt on ln α_k, β_k), the offsets and residues of
   every channel by linear least squares.  Above 130 Hz it runs on block means of q samples (an FIR
   filter: poles unchanged, out-of-band noise averaged); the residues are then re-solved at full rate.
   Poorly determined or insignificant poles are pruned and the fit repeated (`_fit_pruned`); gains are
   judged in the window's own noise units where its noise is well above the pre-trigger's (noise that
   grows with the signal, `_noise_unit`), else noise lines pass as poles only to be pruned again.
6. Start of the free decay: from the conservative end, the window start is moved back one sample at a
   time while the poles of the current fit, with residues re-solved on the longer window, still explain
   the first samples of the window at the noise level (χ² tests on the sprung channels over the first
   3 samples and the first 40 ms).  The force is unknown, but while it acts the acceleration carries
   its direct feed-through F/m, which no free-decay model can follow, so the test stops where the force
   ends.  Steps 4–6 repeat until the start no longer moves; new pencil poles seen in the longer window
   are added.  When the start stops, pencils on the fit residual, on bounce, roll and the unfitted
   wheel channels offer a missed pole (wheel hop, a transient); it is taken if the start can then move
   back.  A final strict pruning decides which poles stay, and the start moves forward again if the
   poles that stay do not explain it (`_check_start`).
7. Standard errors from the Jacobian: Cov(α, β) = s² A⁻¹, A = J_rᵀ J_r, with J_r the Jacobian projected
   onto the complement of the linear parameters (the exact marginal covariance) when the noise level is
   steady along the window (F test, first quarter against the rest); else, e.g. for noise that grows
   with the signal, the sandwich (HC3) A⁻¹ J_rᵀ diag(r²/(1−h)²) J_r A⁻¹; then the delta method:
   ∂ω_n/∂(α, β) = (α, β)/ω_n,  ∂ζ/∂(α, β) = (β², −αβ)/ω_n³.
8. Naming: `bounce` is the pole with the largest energy Σ_t |Re R_{ck} e^{s_k t}|² in the bounce channel,
   `roll` the pole with the largest energy in the roll channel.  If one pole dominates both channels it
   takes the name of the channel where its share of the energy is larger, and the other name goes to
   the strongest other pole in the other channel (if any).  With the wheels in the fit, poles that move
   a wheel more than the sprung mass (max |R| over the wheel channels > max |R| over the sprung
   channels, all m/s²: wheel hop) are not candidates.

9. Quality gates (`decay_quality_problem`): the event must be one push's free decay.  Refused when the
   smoothed motion rises again after it died away (a second push), when the residual is well above the
   noise (over the window or any 0.25 s of it), or when a named mode has an implausible ζ or ω_n.

Accuracy (tests): at 500 Hz and 2 % noise the errors are unbiased and at the Cramér-Rao bound.  That
bound is 0.2–0.5 % on ω_n for ζ = 0.3–0.5 (barely one visible cycle), so a 0.5 % tolerance on such
modes holds only at about 1–2 σ; for ζ ≤ 0.25 it holds at > 3.5 σ.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import NoReturn

import numpy as np
import pandas as pd
from numpy.lib.stride_tricks import sliding_window_view
from scipy.ndimage import uniform_filter1d
from scipy.optimize import least_squares
from threadpoolctl import threadpool_limits

from hiscli.distributions import chi2_isf, f_isf
from hiscli.errors import InputError
from hiscli.io.types import MIN_DECAY_S, Recording
from hiscli.units import rad_to_hz

BODY_MODES = ("bounce", "roll")
MAX_FORCE_S = 0.6  # cap on the conservative end of the forced part after onset
MIN_FORCE_S = 0.35  # the conservative end is at least this long after onset (pushes last ≤ 0.3 s)
MIN_BOUNCE_PERIODS = 1.5  # ... and so is one holding fewer bounce periods
SEED_RATE_HZ = 100.0  # the pencil works on data block-averaged to about this rate
MAX_FIT_RATE_HZ = 130.0  # above this the nonlinear fit works on block-averaged data
MAX_MODES = 6  # poles per pencil order estimate
NUISANCE_ZETA = 0.9  # poles damped more than this are transients (kept if significant, never named)
N_LIN = 2  # offset and linear drift per channel, linear parameters besides the residues
KAPPA = 4.0  # Hankel eigenvalues above KAPPA·median are signal
# a window whose noise variance exceeds NOISE_EXCESS × the pre-trigger's (noise that grows with the signal)
# has its pole gains judged in its own noise units (`_noise_unit`); white noise of one level gives 1 ± 0.1
# on a 1 s window, so the pre-trigger σ stays the unit there
NOISE_EXCESS = 2.0
# quality gates (`decay_quality_problem`).  On the committed campaigns (6 effects × 3 mass configs × 8
# pushes, 2 % noise) residual_ratio ≤ 1.23, residual_block_ratio ≤ 1.4, rebound ≤ 2.0 (its definition's
# floor); an event holding all eight pushes of a recording gives 8.2, 46 and 46.
MAX_RESIDUAL_RATIO = 1.75  # the model must explain the window to within 1.75× the noise RMS ...
MAX_BLOCK_RATIO = 2.5  # ... and every 0.25 s of it within 2.5× (a second push 1–1.5 s later: 3.4–4)
MAX_REBOUND = 5.0  # a 0.5 s RMS rising again above 5× noise, after the decay reached the noise: a new push
REBOUND_OF_PEAK = 0.1  # ... and above 10 % of the push's own 0.5 s RMS peak
RESIDUAL_FLOOR = 1e-3  # residuals are judged against max(noise, 1e-3 × peak): noise-free synthetic data
# body modes of a vehicle on its tyres: ζ of a few to ~50 %, never below ~1 % (tyre and mount damping);
# ω_n 0.5–3 Hz (the rig's 1.1–2.1 Hz).  The limits leave a wide margin: outside them a mode is not a body
# mode (a misnamed wheel hop, or a fit of several pushes as one slow decay).
ZETA_MIN = 2e-3
OMEGA_N_RANGE_HZ = (0.2, 8.0)


# ------------------------------------------------------------------------------------------ BLAS threads
def blas_single_thread() -> threadpool_limits:
    """Run BLAS on one thread inside the block (threadpoolctl), restoring the thread count after.

    The fits here are many small dense problems (n × ≤ 13).  Under CPU contention BLAS worker threads
    make them 10–20× slower (measured: 0.13 s → 3 s for one long event) while they gain nothing idle.
    """
    return threadpool_limits(limits=1, user_api="blas")


# ----------------------------------------------------------------------------------------------- results
class UnusableEvent(InputError):
    """An event whose decay cannot be fitted, or that the fit-quality gates refuse (several pushes, a
    knock, clipping, an implausible mode); bad data (NaN, a missing channel) stays a plain InputError."""


@dataclass
class DecayFit:
    """The modal fit of one free-decay event.

    `modes[name]` holds `omega_n` (rad/s), `zeta`, `omega_n_se`, `zeta_se` for `bounce` and `roll` (a mode
    that could not be identified is absent).  `amplitude[name]` is |R| of the mode in its own channel at
    the start of the fitted window (m/s² for bounce, rad/s² for roll).  `window` = (start, end) sample
    indices of the fitted free decay (end exclusive); `t` the times of those samples (s, event time base
    i/fs); `model_signals` (n_window, n_channels) the fitted model in channel units, for `channels`;
    `data_signals` the measured channels on the same window; `residual_rms` per channel.  `poles` holds
    every fitted pole s_k (rad/s, Im > 0) with `pole_names` ("bounce", "roll" or "mode<k>") and
    `residues` (n_channels, n_poles), complex, channel units.  `quality`: the gates' measures
    (`decay_quality`; the table carries `residual_ratio`, residual RMS over the noise, ≈ 1 when good).
    """

    event: str
    impulse_side: str
    modes: dict[str, dict[str, float]]
    amplitude: dict[str, float]
    window: tuple[int, int]
    onset: int
    sample_rate_Hz: float
    channels: tuple[str, ...]
    t: np.ndarray
    model_signals: np.ndarray
    data_signals: np.ndarray
    residual_rms: np.ndarray
    poles: np.ndarray
    pole_names: list[str]
    residues: np.ndarray
    pole_cov: np.ndarray = field(repr=False, default_factory=lambda: np.empty((0, 0)))
    noise_std: np.ndarray = field(default_factory=lambda: np.empty(0))  # per output channel, channel units
    quality: dict[str, float] = field(default_factory=dict)  # the measures of `decay_quality_problem`

    @property
    def window_s(self) -> tuple[float, float]:
        return self.window[0] / self.sample_rate_Hz, self.window[1] / self.sample_rate_Hz

    def table(self) -> pd.DataFrame:
        rows = []
        for name, m in self.modes.items():
            rows.append({"event": self.event, "impulse_side": self.impulse_side, "mode": name,
                         "omega_n_rad_s": m["omega_n"], "frequency_Hz": rad_to_hz(m["omega_n"]),
                         "zeta": m["zeta"], "omega_n_se": m["omega_n_se"], "zeta_se": m["zeta_se"],
                         "amplitude": self.amplitude[name], "window_start_s": self.window_s[0],
                         "window_end_s": self.window_s[1],
                         "residual_ratio": self.quality.get("residual_ratio", float("nan"))})
        return pd.DataFrame(rows)


@dataclass
class FreeDecayResult:
    """All events of a free-decay recording.

    `mean[mode]` / `std[mode]`: {"omega_n", "zeta"} over the events that identified the mode (the mean
    weighted by each event's inverse variance, std
    ddof = 1; NaN for a single event), as the paper averaged its eight impulses.  `n_events[mode]` counts
    them.  `zeta_vs_amplitude`: one row per event and mode (event, impulse_side, mode, amplitude, zeta,
    omega_n).
    """

    source: str
    events: list[DecayFit]
    mean: dict[str, dict[str, float]]
    std: dict[str, dict[str, float]]
    n_events: dict[str, int]
    zeta_vs_amplitude: pd.DataFrame
    skipped: list[str] = field(default_factory=list)  # unusable events left out ("<where>: <why>")
    import_warnings: list[str] = field(default_factory=list)  # the recording's (`his import`'s warnings)

    def table(self) -> pd.DataFrame:
        """One row per event and mode."""
        frames = [e.table() for e in self.events]
        return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()

    def summary(self) -> pd.DataFrame:
        """One row per mode: mean and std over the events."""
        rows = [{"mode": m, "omega_n_rad_s": self.mean[m]["omega_n"], "omega_n_std": self.std[m]["omega_n"],
                 "zeta": self.mean[m]["zeta"], "zeta_std": self.std[m]["zeta"], "n_events": self.n_events[m]}
                for m in self.mean]
        return pd.DataFrame(rows)


# ------------------------------------------------------------------------------------- checks, impulse
def _longest_run(mask: np.ndarray) -> int:
    if not mask.any():
        return 0
    d = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return int((np.nonzero(d == -1)[0] - np.nonzero(d == 1)[0]).max())


def clipping_problem(x: np.ndarray) -> str | None:
    """Why channel `x` looks clipped or flat, or None.

    Clipped: ≥ 5 consecutive samples, or ≥ max(3, 0.5 % of the samples), sitting exactly at the channel's
    maximum or minimum (a saturated sensor flat-tops; real noisy data never repeats its extreme exactly).
    A run of 3 at the extreme suffices when the channel is not coarsely quantised (fewer than 1 % of
    consecutive samples equal): a sensor saturated for 15 ms at 200 Hz.  Clipping under noise added after
    the saturation (no exact repeats) is not seen here; the residual gates of the fit refuse it where it
    distorts the free decay.
    """
    hi, lo = float(np.max(x)), float(np.min(x))
    if hi == lo:
        return f"is flat (constant {hi:.6g})"
    repeats = float(np.mean(x[1:] == x[:-1])) if len(x) > 1 else 0.0
    for val in (hi, lo):
        at = x == val
        count = int(at.sum())
        run = _longest_run(at)
        if run >= 5 or count >= max(3, 0.005 * len(x)) or (run >= 3 and repeats < 0.01):
            return f"is clipped: {count} samples sit at {val:+.6g} (longest run {run})"
    return None


def _envelope(x: np.ndarray, w: int) -> np.ndarray:
    """Centred moving RMS over w samples of the rows of x (summed over columns)."""
    return np.sqrt(np.maximum(uniform_filter1d((x * x).sum(axis=1), size=w, mode="nearest"), 0.0))


def find_impulse(accel_sprung: np.ndarray, fs: float, hint_s: float | None = None, *,
                 where: str = "") -> tuple[int, int]:
    """Locate the impulse in the sprung-mass accelerations (n, 2) (or (n,)): (start_idx, end_idx).

    e(t) = moving RMS (10 ms, centred) of the bias-free channels, summed over channels.  The peak e_pk
    is searched in the whole record, or in [hint − 0.25 s, hint + 0.5 s] with a hint.  The noise floor N
    is the median of e over the record up to 0.3 s before the peak (the pre-trigger), or its 10th
    percentile if that is lower or there is no pre-trigger.  The impulse is detectable if e_pk > 10 N.
    start = the last sample before the peak where e < max(4 N, 0.05 e_pk), less half the smoothing window.

    end is a conservative (late) end of the forced part: start + clip(3 (t_pk − t_start), 0.35 s, 0.6 s)
    (pushes last 0.05–0.3 s; the acceleration peaks during the push or in the first half cycle after it).
    The decay fit moves it back to where the force really ends (see the module docstring, step 6).

    Raises InputError(where, "no detectable impulse ...") when the signal never rises clearly above noise.
    """
    x = np.asarray(accel_sprung, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    n = len(x)
    w = max(3, int(round(0.01 * fs)))
    if n < 4 * w:
        raise InputError(where, f"no detectable impulse (record of {n} samples is too short)")
    x = x - np.median(x, axis=0)
    e = _envelope(x, w)
    lo, hi = 0, n
    if hint_s is not None:
        ih = int(round(float(hint_s) * fs))
        lo, hi = max(0, ih - int(0.25 * fs)), min(n, ih + int(0.5 * fs))
        if hi - lo < w:
            raise InputError(where, f"no detectable impulse: impulse_time_s = {hint_s} s is outside the "
                                    "record")
    i_pk = lo + int(np.argmax(e[lo:hi]))
    e_pk = float(e[i_pk])
    floor = float(np.percentile(e, 10))
    pre = e[: max(0, i_pk - int(0.3 * fs))]
    if len(pre) >= 5 * w:
        floor = min(floor, float(np.median(pre)))
    if not e_pk > 10.0 * floor:
        ratio = e_pk / max(floor, 1e-300)
        raise InputError(where, f"no detectable impulse (peak of the smoothed |a| is {ratio:.3g} times the "
                                "noise level, need > 10)")
    thr = max(4.0 * floor, 0.05 * e_pk)
    below = np.nonzero(e[:i_pk] < thr)[0]
    start = int(below[-1]) + 1 if len(below) else 0
    start = max(0, start - w // 2)
    dur = min(max(MIN_FORCE_S, 3.0 * (i_pk - start) / fs), MAX_FORCE_S)
    end = min(n - 1, start + int(round(dur * fs)))
    return start, end


# ---------------------------------------------------------------------------------------- matrix pencil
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


# -------------------------------------------------------------------------------- variable projection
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


@dataclass(frozen=True)
class DecayFitParams:
    """The thresholds of one event's fit and of its quality gates, in one place (defaults: the module's
    constants, which hold the reasons).  Pass one to `fit_event` / `analyse_free_decay` to change them."""

    min_decay_s: float = MIN_DECAY_S  # a free decay shorter than this is refused
    min_bounce_periods: float = MIN_BOUNCE_PERIODS  # ... and so is one holding fewer bounce periods
    pre_guard_s: float = 0.02  # the pre-trigger noise ends this long before the onset
    min_pre_samples: int = 20  # fewer pre-trigger samples: no pre-trigger bias
    envelope_s: float = 0.1  # smoothing of the window-end envelope
    loud: float = 2.0  # the envelope (noise units) above which the decay is still going on
    end_margin_s: float = 1.0  # the window ends this long after the last loud sample (+ half the decay)
    max_start_passes: int = 8  # passes of moving the start back (refit, reseed) before it is final
    min_start_move_s: float = 0.004  # a start that moves back less than this has stopped
    reseed_after_s: float = 0.02  # new pencil candidates once the start has moved back this far
    missed_candidates: int = 4  # missed-pole candidates tried (strongest first) once the start stops
    min_noise_ms: float = 1e-6  # floor of a fit's residual mean square (noise units) in the start tests
    nuisance_zeta: float = NUISANCE_ZETA  # poles damped more than this are never named
    noise_excess: float = NOISE_EXCESS  # window noise variance (pre-trigger units) above which it is the unit
    max_residual_ratio: float = MAX_RESIDUAL_RATIO
    max_block_ratio: float = MAX_BLOCK_RATIO
    max_rebound: float = MAX_REBOUND
    rebound_of_peak: float = REBOUND_OF_PEAK
    residual_floor: float = RESIDUAL_FLOOR
    zeta_min: float = ZETA_MIN
    omega_n_range_hz: tuple[float, float] = OMEGA_N_RANGE_HZ


DEFAULT_PARAMS = DecayFitParams()


# ------------------------------------------------------------------------------------------ one event
def _noise_std(y: np.ndarray, onset: int, fs: float) -> np.ndarray:
    """Per-channel noise std: pre-trigger std if ≥ 0.1 s of it, else from the 2nd difference (MAD)."""
    pre = y[: max(0, onset - int(0.02 * fs))]
    if len(pre) >= max(20, int(0.1 * fs)):
        sig = np.std(pre, axis=0)
    else:
        d2 = np.diff(y[onset:], n=2, axis=0)
        sig = np.median(np.abs(d2 - np.median(d2, axis=0)), axis=0) / 0.6745 / np.sqrt(6.0)
    peak = np.max(np.abs(y - np.median(y, axis=0)), axis=0)
    return np.maximum(sig, 1e-6 * peak)  # noise-free (synthetic) data: as if 1e-6 of the peak


def fit_event(data: np.ndarray, fs: float, channels: list[str], offset_m: float, *,
              hint_s: float | None = None, impulse_side: str = "", name: str = "", where: str = "",
              use_wheels: bool = False, params: DecayFitParams = DEFAULT_PARAMS) -> DecayFit:
    """Identify the bounce and roll modes of one free-decay event (acceleration array (n, n_channels)).

    `hint_s`: the event's impulse_time_s, if any; `where` prefixes error messages.  With `use_wheels` the
    wheel channels join the joint fit (off by default: the two wheel-hop modes, close and heavily damped,
    are poorly resolved, and their misfit biased the body-mode damping by ~1–3 % in tests, while the
    wheels add little information on the body modes).  `params`: the fit's thresholds and gates.
    """
    with blas_single_thread():
        return _fit_event(data, fs, channels, offset_m, hint_s=hint_s, impulse_side=impulse_side, name=name,
                          where=where, use_wheels=use_wheels, params=params)


@dataclass
class _Event:
    """One event prepared for the fit: the fitted channels in noise units and where the decay lies.

    `y` (n, C) the fitted recorded channels, `yw` = (y − bias)/σ, `ybr` bounce and roll in noise units,
    `ya` the wheel channels left out of the fit (noise units; None when none), `Tm` the map from the
    recorded channels to the outputs (bounce, roll, wheels), `onset`, `i_c` (conservative end of the
    force) and `i_e` (end of the window) sample indices."""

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

    @property
    def n(self) -> int:
        return len(self.y)

    def seeds(self, i: int) -> list[complex]:
        """Pencil poles on [i, i_e): of the fitted channels, of bounce and of roll separately (each is
        dominated by its own mode, so its pencil resolves that mode even when the joint pencil merges two
        heavily damped neighbours), and of the wheels left out of the fit (the poles are shared)."""
        fs, i_e = self.fs, self.i_e
        out = list(seed_poles(self.yw[i:i_e], fs))
        out += list(seed_poles(self.ybr[i:i_e, :1], fs)) + list(seed_poles(self.ybr[i:i_e, 1:], fs))
        return out + list(seed_poles(self.ya[i:i_e], fs)) if self.ya is not None else out

    def min_move(self) -> int:
        return max(2, int(self.params.min_start_move_s * self.fs))

    def s2(self, fit: _Fit) -> np.ndarray:
        return np.maximum(fit.resid_ms, self.params.min_noise_ms)

    def scan(self, poles: np.ndarray, s2: np.ndarray, i_s: int) -> int:
        return _scan_start(self.yw, self.fs, poles, s2, self.onset, i_s, self.i_e)

    def fail(self) -> NoReturn:
        have = (self.n - self.onset) / self.fs
        if have < 2.0:
            raise UnusableEvent(self.where, f"decay too short to fit: {have:.3g} s after the impulse onset, "
                                            "and no decaying oscillation could be fitted to it")
        raise UnusableEvent(self.where, "no oscillatory free decay found after the impulse")


def _fit_event(data: np.ndarray, fs: float, channels: list[str], offset_m: float, *,
               hint_s: float | None = None, impulse_side: str = "", name: str = "", where: str = "",
               use_wheels: bool = False, params: DecayFitParams = DEFAULT_PARAMS) -> DecayFit:
    """The work of `fit_event`, in steps: the channels (`_event_channels`), the event in noise units and
    its window (`_prepare`), the poles and the start of the free decay (`_fit_window`), the naming of the
    modes (`_name_modes`), the length check and the quality gates.

    The fit runs on the recorded channels sprung_left, sprung_right (and the wheels), whose noise is
    independent, each weighted by 1/σ_c.  Bounce = (sl + sr)/2 and roll = (sl − sr)/(2·offset) are linear
    in them, so the shared poles are those of the bounce/roll model and its residues follow linearly:
    R_bounce = (R_sl + R_sr)/2, R_roll = (R_sl − R_sr)/(2·offset).  This is the joint bounce/roll fit with
    the noise correlation between bounce and roll accounted for.  Results are reported for the channels
    bounce, roll (and wheel_left, wheel_right).
    """
    data = np.asarray(data, dtype=float)
    used, y = _event_channels(data, channels, use_wheels, where)
    ev = _prepare(data, channels, used, y, fs, offset_m, hint_s, where, params)
    fit, i_s = _fit_window(ev)
    i_e, Tm, sig = ev.i_e, ev.Tm, ev.sig
    wn, zeta, wn_se, z_se = _modal_params(fit)
    p = len(fit.poles)
    coef = fit.coef * sig  # recorded-channel units, bias removed
    R = Tm @ (coef[N_LIN:N_LIN + p] - 1j * coef[N_LIN + p:]).T  # (C, p) output channels: R = a − j b
    sig_out = np.sqrt((Tm ** 2) @ sig ** 2)
    t_rel = np.arange(i_e - i_s) / fs
    contrib = np.real(R[:, None, :] * np.exp(np.outer(t_rel, fit.poles))[None])  # (C, n_w, p)
    energy_w = np.sum(contrib ** 2, axis=1) / (sig_out[:, None] ** 2)  # (C, p), noise-normalised
    # body modes move the sprung mass more than the wheels (wheel hop the other way round)
    R_raw = np.abs(coef[N_LIN:N_LIN + p] - 1j * coef[N_LIN + p:])  # (p, C)
    C = R_raw.shape[1]
    body = R_raw[:, :2].max(axis=1) >= (R_raw[:, 2:].max(axis=1) if C > 2 else 0.0)
    body &= zeta < params.nuisance_zeta
    pole_names = [f"mode{k}" for k in range(p)]
    modes: dict[str, dict[str, float]] = {}
    amplitude: dict[str, float] = {}
    for c, k in sorted(_name_modes(energy_w, [k for k in range(p) if body[k]]).items()):
        nm = BODY_MODES[c]
        pole_names[k] = nm
        modes[nm] = {"omega_n": float(wn[k]), "zeta": float(zeta[k]), "omega_n_se": float(wn_se[k]),
                     "zeta_se": float(z_se[k])}
        amplitude[nm] = float(np.abs(R[c, k]))
    _check_length(modes, (ev.n - i_s) / fs, where, params)
    data_out = ev.y[i_s:i_e] @ Tm.T
    model = (coef[0] + ev.bias + np.outer(t_rel, coef[1])) @ Tm.T + contrib.sum(axis=2).T
    floor = params.residual_floor * np.max(np.abs(data_out - np.median(data_out, axis=0)), axis=0)
    quality = decay_quality(ev.yw, (data_out - model) / np.maximum(sig_out, floor), fs, ev.onset, ev.i_c)
    why = decay_quality_problem(quality, modes, params)
    if why:
        raise UnusableEvent(where, why)
    return DecayFit(event=name, impulse_side=impulse_side, modes=modes, amplitude=amplitude,
                    window=(int(i_s), int(i_e)), onset=int(ev.onset), sample_rate_Hz=float(fs),
                    channels=ev.names, t=np.arange(i_s, i_e) / fs, model_signals=model,
                    data_signals=data_out, residual_rms=np.sqrt(np.mean((data_out - model) ** 2, axis=0)),
                    poles=fit.poles, pole_names=pole_names, residues=R, pole_cov=fit.cov, noise_std=sig_out,
                    quality=quality)


def _event_channels(data: np.ndarray, channels: list[str], use_wheels: bool,
                    where: str) -> tuple[list[str], np.ndarray]:
    """The fitted channels (sprung_left, sprung_right, and the wheels with `use_wheels`) and their data,
    checked: the right shape, finite, not clipped."""
    if data.ndim != 2 or data.shape[1] != len(channels):
        raise InputError(where, f"acceleration has shape {data.shape}, expected (n, {len(channels)})")
    for ch in ("sprung_left", "sprung_right"):
        if ch not in channels:
            raise InputError(where, f"missing channel {ch} (a free-decay recording needs sprung_left and "
                                    "sprung_right)")
    used = ["sprung_left", "sprung_right"]
    if use_wheels:
        used += [c for c in ("wheel_left", "wheel_right") if c in channels]
    y = np.column_stack([data[:, channels.index(c)] for c in used])
    for c, x in zip(used, y.T, strict=True):
        bad = ~np.isfinite(x)
        if bad.any():
            raise InputError(where, f"channel {c} has {int(bad.sum())} NaN/inf samples "
                                    f"(first at sample {int(np.argmax(bad))})")
        why = clipping_problem(x)
        if why:
            raise InputError(where, f"channel {c} {why}")
    return used, y


def _prepare(data: np.ndarray, channels: list[str], used: list[str], y: np.ndarray, fs: float,
             offset_m: float, hint_s: float | None, where: str, params: DecayFitParams) -> _Event:
    """The impulse, the noise weights, the output map and the window end of one event."""
    n, C = y.shape
    onset, i_c = find_impulse(y[:, :2], fs, hint_s, where=where)
    if (n - i_c) / fs < params.min_decay_s:
        raise InputError(where, f"decay too short to fit: {(n - onset) / fs:.3g} s after the impulse "
                                f"(need ≥ {params.min_decay_s + (i_c - onset) / fs:.3g} s)")
    # outputs = Tm @ recorded channels: bounce, roll, then the wheels as they are
    Tm = np.zeros((C, C))
    Tm[0, :2] = 0.5
    Tm[1, :2] = np.array([1.0, -1.0]) / (2.0 * offset_m)
    Tm[2:, 2:] = np.eye(C - 2)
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
    # wheel channels left out of the fit still show the wheel-hop poles clearly; they are offered as
    # candidates (the poles are shared), kept only if significant in the fitted channels
    ya = None
    aux = [c for c in ("wheel_left", "wheel_right") if c in channels and c not in used]
    if aux:
        ya = np.column_stack([data[:, channels.index(c)] for c in aux])
        if np.all(np.isfinite(ya)):
            ya = (ya - np.mean(ya[: max(1, pre_end)], axis=0)) / _noise_std(ya, onset, fs)
        else:
            ya = None
    ybr = (y[:, :2] - bias[:2]) @ Tm[:2, :2].T
    ybr = ybr / np.sqrt((Tm[:2, :2] ** 2) @ sig[:2] ** 2)
    return _Event(y=y, yw=yw, ybr=ybr, ya=ya, sig=sig, bias=bias, Tm=Tm,
                  names=("bounce", "roll") + tuple(used[2:]), onset=onset, i_c=i_c, i_e=i_e, fs=fs,
                  where=where, params=params)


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
    i_chk = _check_start(yw, fs, fit.poles, ev.s2(fit), i_s, i_e)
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


def _name_modes(energy_w: np.ndarray, cand: list[int]) -> dict[int, int]:
    """Channel (0 bounce, 1 roll) -> pole: the body pole with the largest energy in each channel; when one
    pole dominates both it takes the channel of its larger share (or SNR), the other channel its strongest
    other pole."""
    if not cand:
        return {}
    kb = max(cand, key=lambda j: energy_w[0, j])
    kr = max(cand, key=lambda j: energy_w[1, j])
    if kb != kr:
        return {0: kb, 1: kr}
    share = energy_w[:2, kb] / np.maximum(energy_w[:2][:, cand].sum(axis=1), 1e-300)
    c = int(np.argmax(share if len(cand) > 1 and share[0] != share[1] else energy_w[:2, kb]))
    assign = {c: kb}
    rest = [j for j in cand if j != kb]
    if rest:
        assign[1 - c] = max(rest, key=lambda j: energy_w[1 - c, j])
    return assign


def _check_length(modes: dict, have: float, where: str, params: DecayFitParams) -> None:
    """The free decay must last `min_bounce_periods` of the identified bounce (or slowest named) mode."""
    slow = modes.get("bounce") or (min(modes.values(), key=lambda m: m["omega_n"]) if modes else None)
    if slow is None:
        return
    need = max(params.min_decay_s, params.min_bounce_periods * 2.0 * np.pi / slow["omega_n"])
    if have < need:
        raise InputError(where, f"decay too short to fit: {have:.3g} s of free decay after the impulse, "
                                f"need ≥ {need:.3g} s ({params.min_bounce_periods:g} bounce periods)")



# ------------------------------------------------------------------------------------ quality gates
def decay_quality(yw: np.ndarray, z: np.ndarray, fs: float, onset: int, i_c: int) -> dict[str, float]:
    """Measures of how well one event fits the model of a single push followed by a free decay.

    `yw` (n, C): the recorded channels over the whole event in noise units (pre-trigger σ = 1);
    `z` (n_window, C): the fit residual in the same units.  The noise a residual is judged against is
    the larger of the pre-trigger σ and the local white-noise level of the residual itself, σ_loc (median
    absolute second difference / (0.6745·√6), scaled by the pre-trigger's ratio of the two estimates, 1 for
    white noise): noise that grows with the signal (proportional noise) raises σ_loc and passes, while a
    smooth misfit (a second push's decay, a flat top) barely changes it.  Returns
    - `residual_block_ratio`: the largest RMS of the residual over that noise in 0.25 s blocks of the
      window, per sprung channel (σ_loc per block);
    - `residual_ratio`: the RMS of those block ratios (≈ 1 when the model explains the decay);
    - `rebound`: the largest rise of the smoothed energy (0.5 s moving RMS of the sprung channels) after
      it first fell to the noise (≤ 2) following the push, in noise units: a second push or knock;
    - `peak`: the largest value of that smoothed energy (the push's own).
    """
    def loc_sigma(r: np.ndarray) -> np.ndarray:
        return np.median(np.abs(np.diff(r, n=2, axis=0)), axis=0) / 0.6745 / np.sqrt(6.0)

    pre = yw[: max(0, onset - int(0.02 * fs)), :2]
    colour = (float(np.mean(np.std(pre, axis=0) / np.maximum(loc_sigma(pre), 1e-300)))
              if len(pre) >= 20 else 1.0)
    r = z[:, :2]
    nb = max(8, int(round(0.25 * fs)))
    m = max(1, len(r) // nb)
    blocks = [r[k * nb:(k + 1) * nb] if k < m - 1 else r[k * nb:] for k in range(m)]
    ratios = np.array([np.sqrt(np.mean(b**2, axis=0)) / np.maximum(1.0, colour * loc_sigma(b))
                       for b in blocks])
    ratio = float(np.sqrt(np.mean(ratios**2)))
    block = float(np.max(ratios))
    env = np.sqrt(uniform_filter1d(np.mean(yw[:, :2] ** 2, axis=1), size=max(3, int(0.5 * fs)),
                                   mode="nearest"))
    quiet = np.nonzero(env[i_c:] <= 2.0)[0]
    rebound = float(np.max(env[i_c + quiet[0]:])) if len(quiet) else 0.0
    return {"residual_ratio": ratio, "residual_block_ratio": block, "rebound": rebound,
            "peak": float(np.max(env[onset:]))}


def decay_quality_problem(quality: dict[str, float], modes: dict[str, dict[str, float]],
                          params: DecayFitParams = DEFAULT_PARAMS) -> str | None:
    """Why an event's fit is not a single push's free decay (the gates, see their constants), or None."""
    q, g = quality, params
    if q["rebound"] > max(g.max_rebound, g.rebound_of_peak * q["peak"]):
        return (f"holds more than one push: the motion rises again to {q['rebound']:.3g}× the noise after "
                "the decay had died away (an event must hold one push; cut the recording so it does)")
    if q["residual_ratio"] > g.max_residual_ratio or q["residual_block_ratio"] > g.max_block_ratio:
        return (f"is not a free decay of a single push: the fitted decay leaves a residual of "
                f"{q['residual_ratio']:.3g}× the noise (RMS; {q['residual_block_ratio']:.3g}× over the worst "
                f"0.25 s), need ≤ {g.max_residual_ratio:g}× ({g.max_block_ratio:g}×): several pushes, a "
                "knock, clipping or a nonlinearity the model cannot follow")
    lo, hi = g.omega_n_range_hz
    for name, m in modes.items():
        f = rad_to_hz(m["omega_n"])
        if m["zeta"] < g.zeta_min:
            return (f"the {name} mode has ζ = {100 * m['zeta']:.2g} %, implausibly small for a body mode "
                    f"(< {100 * g.zeta_min:g} %): several pushes fitted as one slow decay?")
        if not lo <= f <= hi:
            return (f"the {name} mode at {f:.3g} Hz is outside the range of a body mode ({lo:g}–{hi:g} Hz)")
    return None


# -------------------------------------------------------------------------------------- a recording
def _weighted_mean(x: np.ndarray, se) -> float:
    """Σ w x / Σ w with w = 1/se²; the plain mean where a standard error is missing."""
    se = np.asarray(se, dtype=float)
    if not np.all(np.isfinite(se) & (se > 0)):
        return float(np.mean(x))
    w = 1.0 / se**2
    return float(np.sum(w * x) / np.sum(w))


def analyse_free_decay(rec: Recording, where: str = "", *, use_wheels: bool = False,
                       params: DecayFitParams = DEFAULT_PARAMS,
                       skip_unusable: bool = False) -> FreeDecayResult:
    """Fit every event of a free-decay recording; mean and std of ω_n and ζ per mode over the events.

    Errors (InputError) name the event as f"{where}:/events/<name>": NaN samples, missing sprung channel,
    clipped channel, no detectable impulse, decay too short to fit.  An event that cannot be fitted or
    that the fit-quality gates refuse (`UnusableEvent`) is an error too, unless `skip_unusable`: then it is
    left out and listed in `skipped` (an error only when no event is left).
    """
    where = where or rec.source
    if rec.kind != "free-decay":
        raise InputError(where, f"not a free-decay recording (kind = {rec.kind!r})")
    for ch in ("sprung_left", "sprung_right"):
        if not rec.has(ch):
            raise InputError(where, f"missing channel {ch} (a free-decay recording needs sprung_left and "
                                    "sprung_right)")
    if not rec.events:
        raise InputError(where, "no events in /events")
    if not rec.sprung_sensor_offset_m > 0:
        raise InputError(where, f"sprung_sensor_offset_m = {rec.sprung_sensor_offset_m} must be > 0")
    fits, skipped = [], []
    with blas_single_thread():
        for i, ev in enumerate(rec.events):
            nm = ev.name or f"{i:03d}"
            try:
                fits.append(_fit_event(ev.acceleration, rec.sample_rate_Hz, list(rec.channels),
                                       rec.sprung_sensor_offset_m, hint_s=ev.impulse_time_s,
                                       impulse_side=ev.impulse_side, name=nm, where=f"{where}:/events/{nm}",
                                       use_wheels=use_wheels, params=params))
            except UnusableEvent as exc:
                if not skip_unusable or (not fits and i == len(rec.events) - 1):
                    raise  # refused, or every event refused: the last one's reason
                skipped.append(str(exc))
    mean, std, count = {}, {}, {}
    rows = []
    for mode in BODY_MODES:
        got = [f for f in fits if mode in f.modes]
        if not got:
            continue
        wn = np.array([f.modes[mode]["omega_n"] for f in got])
        z = np.array([f.modes[mode]["zeta"] for f in got])
        # inverse-variance weights: a weak push (low SNR) counts for less than a firm one
        mean[mode] = {"omega_n": _weighted_mean(wn, [f.modes[mode]["omega_n_se"] for f in got]),
                      "zeta": _weighted_mean(z, [f.modes[mode]["zeta_se"] for f in got])}
        std[mode] = {"omega_n": float(wn.std(ddof=1)) if len(got) > 1 else float("nan"),
                     "zeta": float(z.std(ddof=1)) if len(got) > 1 else float("nan")}
        count[mode] = len(got)
    for f in fits:
        for mode, m in f.modes.items():
            rows.append({"event": f.event, "impulse_side": f.impulse_side, "mode": mode,
                         "amplitude": f.amplitude[mode], "zeta": m["zeta"], "omega_n": m["omega_n"]})
    zva = pd.DataFrame(rows, columns=["event", "impulse_side", "mode", "amplitude", "zeta", "omega_n"])
    return FreeDecayResult(source=where, events=fits, mean=mean, std=std, n_events=count,
                           zeta_vs_amplitude=zva, skipped=skipped, import_warnings=rec.import_warnings)
