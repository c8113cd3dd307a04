r"""`top_mount_compliance`: a rubber top mount in series between each cylinder rod and the sprung mass.

Config: `effects: {top_mount_compliance: {stiffness: 6e6 N/m, damping: 0 N*s/m, loss_factor: 0}}` per strut.
Null: stiffness → ∞ (absent).

Frequency domain: the mount's dynamic stiffness (Kelvin–Voigt plus a hysteretic loss factor)

    k_m(s) = k (1 + jη) + s c

in series with the strut; the model condenses the massless rod node out at every frequency.

Virtual rig: the mount k, c between each rod node and the body; the loss factor as the viscous
c_η = η k/ω_ref, ω_ref the drive frequency of each stepped-sine step (the hysteretic law exactly there),
or a reference frequency in free decay.

Candidate: the compliance 1/k (m/N, null 0, so that "absent" is the edge of the range) and the loss factor η,
which exists only when the mount does (alt-only, held on a grid while screening).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np

from hiscli.config.quantities import Damping, NonNeg, Stiffness, Strict, _q, _within
from hiscli.effects.base import Candidate, CandidateParam, Effect, FDElement, RigLaw

NAME = "top_mount_compliance"
STIFFNESS_MAX = 1e10  # N/m, the schema's top: a compliance below 1/STIFFNESS_MAX is no mount
LOSS_MAX = 10.0
LOSS_FIT_MAX = 1.0  # the candidate's bound on η (rubber: 0.05–0.3; filled compounds up to ~1)
LOSS_GRID = (0.0, 0.1, 0.3)


class Params(Strict):
    stiffness: Stiffness
    damping: Damping = 0.0
    loss_factor: Annotated[float, _q("dimensionless"), NonNeg, _within(0.0, LOSS_MAX, "")] = 0.0


@dataclass(frozen=True)
class Mount:
    """Rubber top mount per strut: complex stiffness k (1 + jη) + s c."""

    stiffness: float
    damping: float = 0.0
    loss_factor: float = 0.0

    def dynamic_stiffness(self, s: np.ndarray) -> np.ndarray:
        return self.stiffness * (1.0 + 1j * self.loss_factor) + s * self.damping


def fd_element(p: Params, cfg) -> FDElement:
    return FDElement(strut_mount=Mount(p.stiffness, p.damping, p.loss_factor).dynamic_stiffness)


def rig_law(p: Params, cfg, options) -> RigLaw:
    return RigLaw(mount=(p.stiffness, p.damping, p.loss_factor))


def _to_effect(v: dict) -> dict | None:
    c = float(v["compliance"])
    if c <= 1.0 / STIFFNESS_MAX:
        return None
    out = {"stiffness": 1.0 / c}
    eta = float(np.clip(v.get("loss_factor", 0.0), 0.0, LOSS_MAX))
    if eta > 0:
        out["loss_factor"] = eta
    return out


def candidate(cfg) -> Candidate:
    return Candidate(
        NAME,
        (CandidateParam("compliance", 0.0, 0.0, 1e-5, 1e-7, 5e-8, "m/N"),
         CandidateParam("loss_factor", 0.0, 0.0, LOSS_FIT_MAX, 0.1, 0.1, "", alt_only=True)),
        _to_effect,
        "rubber mount in series between each rod and the sprung mass",
        "amplitude-independent; softens the gas spring's path (roll in AO, bounce in AS) and "
        "detunes the valves' damping of wheel hop; a lossy mount damps where it deflects",
        screen_grid=tuple({"loss_factor": e} for e in LOSS_GRID),
    )


EFFECT = Effect(NAME, Params, fd_element, rig_law, candidate,
                summary="rubber top mount in series between each rod and the sprung mass")
