r"""`structural_damping`: damping in the suspension and tyre springs and the rig's structure.

The paper measured it apart from the hydraulics; the config may take it as zero.  Config:
`effects: {structural_damping: {suspension: 150 N*s/m, tyre: 300 N*s/m}}`, viscous, per side (the same on
both sides), added to the config's `mechanics.suspension_damping` and `mechanics.tyre_damping`.  Null: 0.

Frequency domain: the mechanics' damping matrix gains the springs' Σ c e eᵀ (suspension deflections
δ_l, δ_r and tyre deflections), the road forcing the tyres' s c_t: exactly the model of a config with
that damping in its mechanics.

Virtual rig: the same viscous damping added to the rig's springs (`RigLaw.suspension_damping`,
`tyre_damping`).

Candidate: the two dampings (N s/m, null 0 on the edge of the range).  The bounds are the plausible range:
a few kN s/m is a shock absorber, not the structure of a spring.
"""

from __future__ import annotations

from dataclasses import replace
from functools import partial

from hiscli.effects.base import Candidate, CandidateParam, Effect, FDElement, RigLaw
from hiscli.quantities import Damping, Strict

NAME = "structural_damping"
PLAUSIBLE_MAX = 2000.0  # N s/m per side: the candidate's bound (the schema takes any damping)


class Params(Strict):
    suspension: Damping = 0.0
    tyre: Damping = 0.0


def _damped(mech, c_s: float, c_t: float):
    """`mech` (a hiscli.model Mechanics) with c_s in each suspension spring and c_t in each tyre."""
    return mech.with_damping((c_s, c_s), (c_t, c_t))


def _damped_vehicle(v, c_s: float, c_t: float):
    """`v` (a hiscli.model Vehicle) with c_s in each station's suspension spring and c_t in each tyre."""
    return replace(v, spring_damping=v.spring_damping + c_s, tyre_damping=v.tyre_damping + c_t)


def fd_element(p: Params, cfg) -> FDElement | None:
    if p.suspension <= 0 and p.tyre <= 0:
        return None
    return FDElement(mechanics=partial(_damped, c_s=p.suspension, c_t=p.tyre),
                     vehicle=partial(_damped_vehicle, c_s=p.suspension, c_t=p.tyre))


def rig_law(p: Params, cfg, options) -> RigLaw | None:
    if p.suspension <= 0 and p.tyre <= 0:
        return None
    return RigLaw(suspension_damping=p.suspension, tyre_damping=p.tyre)


def _to_effect(v: dict) -> dict | None:
    c_s, c_t = max(float(v["suspension"]), 0.0), max(float(v["tyre"]), 0.0)
    if c_s <= 1e-6 and c_t <= 1e-6:
        return None
    return {"suspension": c_s, "tyre": c_t}


def candidate(cfg) -> Candidate:
    return Candidate(
        NAME,
        (CandidateParam("suspension", 0.0, 0.0, PLAUSIBLE_MAX, 100.0, 100.0, "N s/m"),
         CandidateParam("tyre", 0.0, 0.0, PLAUSIBLE_MAX, 100.0, 100.0, "N s/m")),
        _to_effect,
        "viscous damping in the suspension and tyre springs (the structure)",
        "amplitude-independent damping: lowers the body and wheel-hop peaks alike, in every arrangement "
        "and at every pressure",
    )


EFFECT = Effect(NAME, Params, fd_element, rig_law, candidate,
                summary="damping in the suspension and tyre springs and the rig's structure",
                config_keys=tuple(f"mechanics.{k}_damping.{side}" for k in ("suspension", "tyre")
                                  for side in ("left", "right")))
