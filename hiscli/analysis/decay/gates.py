"""The quality gates of one event's fit: a long enough decay, a single push's free decay, plausible
body modes (module docstring, step 9)."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import uniform_filter1d

from hiscli.analysis.decay.params import DEFAULT_PARAMS, DecayFitParams
from hiscli.errors import InputError
from hiscli.units import rad_to_hz


def _check_length(modes: dict, have: float, where: str, params: DecayFitParams) -> None:
    """The free decay must last `min_bounce_periods` of the identified bounce (or slowest named) mode."""
    slow = modes.get("bounce") or (min(modes.values(), key=lambda m: m["omega_n"]) if modes else None)
    if slow is None:
        return
    need = max(params.min_decay_s, params.min_bounce_periods * 2.0 * np.pi / slow["omega_n"])
    if have < need:
        raise InputError(where, f"decay too short to fit: {have:.3g} s of free decay after the impulse, "
                                f"need ≥ {need:.3g} s ({params.min_bounce_periods:g} bounce periods)")


def decay_quality(yw: np.ndarray, z: np.ndarray, fs: float, onset: int, i_c: int, n_push: int = 2,
                  n_body: int = 2) -> dict[str, float]:
    """Measures of how well one event fits the model of a single push followed by a free decay.

    `yw` (n, C): the recorded channels over the whole event in noise units (pre-trigger σ = 1);
    `z` (n_window, C): the fit residual in the same units (outputs: the `n_body` body coordinates first;
    `yw`'s first `n_push` columns are the body's recorded channels).  The noise a residual is judged
    against is the larger of the pre-trigger σ and the local white-noise level of the residual itself,
    σ_loc (median absolute second difference / (0.6745·√6), scaled by the pre-trigger's ratio of the two
    estimates, 1 for white noise): noise that grows with the signal (proportional noise) raises σ_loc and
    passes, while a smooth misfit (a second push's decay, a flat top) barely changes it.  Returns
    - `residual_block_ratio`: the largest RMS of the residual over that noise in 0.25 s blocks of the
      window, per sprung channel (σ_loc per block);
    - `residual_ratio`: the RMS of those block ratios (≈ 1 when the model explains the decay);
    - `rebound`: the largest rise of the smoothed energy (0.5 s moving RMS of the sprung channels) after
      it first fell to the noise (≤ 2) following the push, in noise units: a second push or knock;
    - `peak`: the largest value of that smoothed energy (the push's own).
    """
    def loc_sigma(r: np.ndarray) -> np.ndarray:
        return np.median(np.abs(np.diff(r, n=2, axis=0)), axis=0) / 0.6745 / np.sqrt(6.0)

    pre = yw[: max(0, onset - int(0.02 * fs)), :n_push]
    colour = (float(np.mean(np.std(pre, axis=0) / np.maximum(loc_sigma(pre), 1e-300)))
              if len(pre) >= 20 else 1.0)
    r = z[:, :n_body]
    nb = max(8, int(round(0.25 * fs)))
    m = max(1, len(r) // nb)
    blocks = [r[k * nb:(k + 1) * nb] if k < m - 1 else r[k * nb:] for k in range(m)]
    ratios = np.array([np.sqrt(np.mean(b**2, axis=0)) / np.maximum(1.0, colour * loc_sigma(b))
                       for b in blocks])
    ratio = float(np.sqrt(np.mean(ratios**2)))
    block = float(np.max(ratios))
    env = np.sqrt(uniform_filter1d(np.mean(yw[:, :n_push] ** 2, axis=1), size=max(3, int(0.5 * fs)),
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
