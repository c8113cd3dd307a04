r"""`top_mount_compliance`: a rubber top mount in series between each cylinder rod and the sprung mass.

Config: `effects: {top_mount_compliance: {stiffness: 6e6 N/m, damping: 0 N*s/m, loss_factor: 0, mass: 0 kg}}`
per strut.  Null: stiffness → ∞ (absent).  Shape (specs/effects.md, "Shapes of laws"): `mass`, the mount
hardware between the rubber and the rod (default 0, a massless node).

Frequency domain: the mount's dynamic stiffness (Kelvin–Voigt plus a hysteretic loss factor)

    k_m(s) = k (1 + jη) + s c

in series with the strut; the model condenses the rod node out at every frequency, with the hardware's
mass m at it (Λ_zz gains s² m: the node's equation −s² m z = k_m(s)(z − body) + K_c(s)(z − wheel)).

Virtual rig: the mount k, c between each rod node and the body, the hardware's mass m at the node
(`RigLaw.mount_mass`); the loss factor as the viscous
c_η = η k/ω_ref, ω_ref the drive frequency of each stepped-sine step (the hysteretic law exactly there),
or a reference frequency in free decay.

Candidate: the compliance 1/k (m/N, null 0, so that "absent" is the edge of the range) and the damping time
τ_m = c/k (s; the mount's damping c = τ_m k, a loss η = ω τ_m at ω), which exists only when the mount does
(alt-only, held on a grid while screening); the hardware mass is held at 0 unless freeing it improves the
held-out fit (a shape parameter).  Viscous damping is fitted, not a loss factor: k + s c is exact at
every s, in sweeps and in free decays alike (a constant η is exact only on the frequency axis).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np

from hiscli.effects.base import Candidate, CandidateParam, Effect, FDElement, RigLaw
from hiscli.quantities import Damping, NonNeg, Stiffness, Strict, _q, _within

NAME = "top_mount_compliance"
STIFFNESS_MAX = 1e10  # N/m, the schema's top: a compliance below 1/STIFFNESS_MAX is no mount
DAMPING_MAX = 1e7  # N s/m, the schema's top
LOSS_MAX = 10.0
TAU_FIT_MAX = 1e-2  # s: the candidate's bound on c/k (a loss of 0.63 at 10 Hz)
TAU_GRID = (0.0, 1e-3, 3e-3)  # s: damping times the screen holds fixed (alt-only)
MASS_MAX = 100.0  # kg, the schema's top
MASS_FIT_MAX = 20.0  # kg: the candidate's bound on the hardware mass


class Params(Strict):
    stiffness: Stiffness
    damping: Damping = 0.0
    loss_factor: Annotated[float, _q("dimensionless"), NonNeg, _within(0.0, LOSS_MAX, "")] = 0.0
    mass: Annotated[float, _q("mass"), NonNeg, _within(0.0, MASS_MAX, "kg")] = 0.0


@dataclass(frozen=True)
class Mount:
    """Rubber top mount per strut: complex stiffness k (1 + jη) + s c."""

    stiffness: float
    damping: float = 0.0
    loss_factor: float = 0.0

    def dynamic_stiffness(self, s: np.ndarray) -> np.ndarray:
        return self.stiffness * (1.0 + 1j * self.loss_factor) + s * self.damping


def fd_element(p: Params, cfg) -> FDElement:
    return FDElement(strut_mount=Mount(p.stiffness, p.damping, p.loss_factor).dynamic_stiffness,
                     mount_mass=p.mass if p.mass > 0 else None)


def rig_law(p: Params, cfg, options) -> RigLaw:
    return RigLaw(mount=(p.stiffness, p.damping, p.loss_factor), mount_mass=p.mass)


def _to_effect(v: dict) -> dict | None:
    c = float(v["compliance"])
    if c <= 1.0 / STIFFNESS_MAX:
        return None
    out = {"stiffness": 1.0 / c}
    damping = float(np.clip(v.get("damping_time", 0.0), 0.0, None)) / c
    if damping > 0:
        out["damping"] = min(damping, DAMPING_MAX)
    mass = float(v.get("mass", 0.0))
    if mass > 0:
        out["mass"] = min(mass, MASS_MAX)
    return out


def candidate(cfg) -> Candidate:
    return Candidate(
        NAME,
        (CandidateParam("compliance", 0.0, 0.0, 1e-5, 1e-7, 5e-8, "m/N", plausible=(1e-9, 1e-5)),
         CandidateParam("damping_time", 0.0, 0.0, TAU_FIT_MAX, 1e-3, 1e-3, "s", alt_only=True),
         CandidateParam("mass", 0.0, 0.0, MASS_FIT_MAX, 1.0, 1.0, "kg", alt_only=True, shape=True,
                        limits=((0.0, "a massless mount"),))),
        _to_effect,
        "rubber mount in series between each rod and the sprung mass",
        "amplitude-independent; softens the gas spring's path (roll in AO, bounce in AS) and "
        "detunes the valves' damping of wheel hop; a lossy mount damps where it deflects",
        screen_grid=tuple({"damping_time": t} for t in TAU_GRID),
    )


EFFECT = Effect(NAME, Params, fd_element, rig_law, candidate,
                summary="rubber top mount in series between each rod and the sprung mass")
