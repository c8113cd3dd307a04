r"""`valve_nonlinearity`: the cylinder damper valves open past a knee (bleed → blow-off).

Config: `effects: {valve_nonlinearity: {knee_flow: 9e-5 m^3/s, slope_ratio: 0.5}}`; the incremental loss
coefficient falls from k_v to r·k_v (r = slope_ratio ∈ (0, 1]) above the knee flow q_k.  Null: r = 1.

Frequency domain (first-harmonic describing function).  Under q = Q̂ sin φ,

    k_eq/k_v = r + (1 − r)·N_sat(q_k/Q̂),   N_sat(a) = (2/π)(asin a + a√(1 − a²)) for a < 1, 1 for a ≥ 1.

Virtual rig: Δp_v(q) = k_v [r q + (1 − r) q_k sat_ε(q/q_k)] with the hyperbolic smooth clip
sat_ε(x) = [√((x+1)² + ε²) − √((x−1)² + ε²)]/(2/√(1+ε²)), odd, sat_ε'(0) = 1 exactly (incremental k_v
below the knee, r k_v above), ε = the rig's `valve_knee_smoothing`.

Candidate: the knee exists only when r < 1 (alt-only); the screen holds it on a grid.
"""

from __future__ import annotations

from functools import partial
from typing import Annotated

import numpy as np
from pydantic import model_validator

from hiscli.config.quantities import Pos, Strict, _q, _within
from hiscli.effects.base import Candidate, CandidateParam, Effect, FDElement, RigLaw

NAME = "valve_nonlinearity"
# A valve whose knee sits below ~14 mm/s of piston speed (1e-5 m³/s on the rig's 30 mm bore) is not a
# bleed → blow-off valve but a dry-friction element in disguise: the bound keeps the two identifiable.
KNEE_MIN = 1e-5
KNEE_GRID = (3e-5, 1e-4, 3e-4)  # m³/s: knees the screen holds fixed (the knee is alt-only)


class Params(Strict):
    knee_flow: Annotated[float, _q("flow"), Pos, _within(1e-9, 1.0, "m^3/s")]
    slope_ratio: Annotated[float, _q("dimensionless"), Pos]

    @model_validator(mode="after")
    def _check(self):
        if self.slope_ratio > 1:
            raise ValueError(f"slope_ratio {self.slope_ratio:g} must be in (0, 1]")
        return self


# --- frequency domain -------------------------------------------------------------------------------


def saturation_df(a: np.ndarray) -> np.ndarray:
    """N_sat(a) for a unit-slope saturation at a (in units of the amplitude)."""
    a = np.asarray(a, dtype=float)
    ac = np.clip(a, 0.0, 1.0)
    n = (2.0 / np.pi) * (np.arcsin(ac) + ac * np.sqrt(1.0 - ac**2))
    return np.where(a >= 1.0, 1.0, n)


def valve_df(flow_amplitude: np.ndarray, knee_flow: float, slope_ratio: float) -> np.ndarray:
    """k_eq/k_v of a valve whose incremental loss coefficient drops to slope_ratio·k_v past the knee."""
    q = np.maximum(np.asarray(flow_amplitude, dtype=float), 1e-300)
    return slope_ratio + (1.0 - slope_ratio) * saturation_df(knee_flow / q)


def fd_element(p: Params, cfg) -> FDElement | None:
    if p.slope_ratio >= 1:
        return None
    return FDElement(valve_df=partial(valve_df, knee_flow=p.knee_flow, slope_ratio=p.slope_ratio))


# --- virtual rig ------------------------------------------------------------------------------------


def smooth_clip(x: np.ndarray, eps: float) -> np.ndarray:
    """sat_ε(x): odd, smooth clip of x to about ±1, slope exactly 1 at 0; ε → 0 gives clip(x, −1, 1)."""
    e2 = eps * eps
    return (np.sqrt((x + 1.0) ** 2 + e2) - np.sqrt((x - 1.0) ** 2 + e2)) * (0.5 * np.sqrt(1.0 + e2))


def _valve_excess(k_excess: np.ndarray, knee: float, eps: float):
    def fn(q):  # the part of Δp_v beyond r k_v q: k_v (1 − r) q_k sat_ε(q/q_k)
        return (k_excess * knee) * smooth_clip(q * (1.0 / knee), eps)

    return fn


def rig_law(p: Params, cfg, options) -> RigLaw | None:
    if p.slope_ratio >= 1:
        return None
    return RigLaw(valve_slope=p.slope_ratio,
                  valve_excess=partial(_valve_excess, knee=p.knee_flow, eps=options.valve_knee_smoothing))


# --- candidate --------------------------------------------------------------------------------------


def _to_effect(v: dict) -> dict | None:
    r = float(v["slope_ratio"])
    if r >= 1.0:
        return None
    knee = float(np.clip(v["knee_flow"], 1e-9, 1.0))
    return {"knee_flow": knee, "slope_ratio": max(r, 1e-6)}


def candidate(cfg) -> Candidate:
    return Candidate(
        NAME,
        (
            CandidateParam("knee_flow", 1e-4, KNEE_MIN, 1e-3, 1e-4, 1e-4, "m^3/s", alt_only=True),
            CandidateParam("slope_ratio", 1.0, 0.05, 1.0, 0.1, 0.7, ""),
        ),
        _to_effect,
        "cylinder damper valves (bleed → blow-off past a knee flow)",
        "damping falls at high flow: wheel-hop and resonant peaks rise with amplitude",
        screen_grid=tuple({"knee_flow": q} for q in KNEE_GRID),
    )


EFFECT = Effect(NAME, Params, fd_element, rig_law, candidate,
                summary="cylinder damper valves open past a knee (bleed → blow-off)")
