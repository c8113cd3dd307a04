"""The thresholds of the free-decay fit and its gates: the module constants (which hold the reasons) and
`DecayFitParams`, which gathers them for one fit; BLAS on one thread for the many small fits."""

from __future__ import annotations

from dataclasses import dataclass

from threadpoolctl import threadpool_limits

from hiscli.io.types import MIN_DECAY_S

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


def blas_single_thread() -> threadpool_limits:
    """Run BLAS on one thread inside the block (threadpoolctl), restoring the thread count after.

    The fits here are many small dense problems (n × ≤ 13).  Under CPU contention BLAS worker threads
    make them 10–20× slower (measured: 0.13 s → 3 s for one long event) while they gain nothing idle.
    """
    return threadpool_limits(limits=1, user_api="blas")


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
