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

Layout: `params` (the thresholds, `DecayFitParams`), `results` (`DecayFit`, `FreeDecayResult`), `impulse`
(steps 1–3), `pencil` (step 4), `varpro` (steps 5, 7), `window` (step 6), `gates` (step 9), `analyse`
(the public entry, step 8).
"""

from hiscli.analysis.decay.analyse import analyse_free_decay, fit_event
from hiscli.analysis.decay.gates import decay_quality, decay_quality_problem
from hiscli.analysis.decay.impulse import clipping_problem, find_impulse
from hiscli.analysis.decay.params import (
    BODY_MODES,
    DEFAULT_PARAMS,
    KAPPA,
    MAX_BLOCK_RATIO,
    MAX_FIT_RATE_HZ,
    MAX_FORCE_S,
    MAX_MODES,
    MAX_REBOUND,
    MAX_RESIDUAL_RATIO,
    MIN_BOUNCE_PERIODS,
    MIN_FORCE_S,
    N_LIN,
    NOISE_EXCESS,
    NUISANCE_ZETA,
    OMEGA_N_RANGE_HZ,
    REBOUND_OF_PEAK,
    RESIDUAL_FLOOR,
    SEED_RATE_HZ,
    ZETA_MIN,
    DecayFitParams,
    blas_single_thread,
)
from hiscli.analysis.decay.pencil import seed_poles
from hiscli.analysis.decay.results import DecayFit, FreeDecayResult, UnusableEvent

__all__ = [
    "BODY_MODES", "DEFAULT_PARAMS", "KAPPA", "MAX_BLOCK_RATIO", "MAX_FIT_RATE_HZ", "MAX_FORCE_S", "MAX_MODES",
    "MAX_REBOUND", "MAX_RESIDUAL_RATIO", "MIN_BOUNCE_PERIODS", "MIN_FORCE_S", "N_LIN", "NOISE_EXCESS",
    "NUISANCE_ZETA", "OMEGA_N_RANGE_HZ", "REBOUND_OF_PEAK", "RESIDUAL_FLOOR", "SEED_RATE_HZ", "ZETA_MIN",
    "DecayFit", "DecayFitParams", "FreeDecayResult", "UnusableEvent", "analyse_free_decay",
    "blas_single_thread", "clipping_problem", "decay_quality", "decay_quality_problem", "find_impulse",
    "fit_event", "seed_poles",
]
