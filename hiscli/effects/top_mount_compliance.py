r"""`top_mount_compliance`: a rubber top mount in series between each cylinder rod and the sprung mass.

Config: `effects: {top_mount_compliance: {stiffness: 6e6 N/m, damping: 0 N*s/m, loss_factor: 0}}` per strut.
Null: stiffness → ∞ (absent).

Frequency domain: the mount's dynamic stiffness (Kelvin–Voigt plus a hysteretic loss factor)

    k_m(s) = k (1 + jη) + s c

in series with the strut; the model condenses the massless rod node out at every frequency.

Virtual rig: the mount k, c between each rod node and the body; the loss factor as the viscous
c_η = η k/ω_ref, ω_ref the drive frequency of each stepped-sine step (the hysteretic law exactly there),
or a reference frequency in free decay.

Candidate: the compliance 1/k (m/N, null 0, so that "absent" is the edge of the range) and the damping time
τ_m = c/k (s; the mount's damping c = τ_m k, a loss η = ω τ_m at ω), which exists only when the mount does
(alt-only, held on a grid while screening).  Viscous damping is fitted, not a loss factor: k + s c is exact at
every s, in sweeps and in free decays alike (a constant η is exact only on the frequency axis).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np

from hiscli.config.quantities import Damping, NonNeg, Stiffness, Strict, _q, _within
from hiscli.effects.base import Candidate, CandidateParam, Effect, FDElement, RigLaw

NAME = "top_mount_compliance"
STIFFNESS_MAX = 1e10  # N/m, the schema's top: a compliance below 1/STIFFNESS_MAX is no mount
DAMPING_MAX = 1e7  # N s/m, the schema's top
LOSS_MAX = 10.0
TAU_FIT_MAX = 1e-2  # s: the candidate's bound on c/k (a loss of 0.63 at 10 Hz)
TAU_GRID = (0.0, 1e-3, 3e-3)  # s: damping times the screen holds fixed (alt-only)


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
    damping = float(np.clip(v.get("damping_time", 0.0), 0.0, None)) / c
    if damping > 0:
        out["damping"] = min(damping, DAMPING_MAX)
    return out


def candidate(cfg) -> Candidate:
    return Candidate(
        NAME,
        (CandidateParam("compliance", 0.0, 0.0, 1e-5, 1e-7, 5e-8, "m/N", plausible=(1e-9, 1e-5)),
         CandidateParam("damping_time", 0.0, 0.0, TAU_FIT_MAX, 1e-3, 1e-3, "s", alt_only=True)),
        _to_effect,
        "rubber mount in series between each rod and the sprung mass",
        "amplitude-independent; softens the gas spring's path (roll in AO, bounce in AS) and "
        "detunes the valves' damping of wheel hop; a lossy mount damps where it deflects",
        screen_grid=tuple({"damping_time": t} for t in TAU_GRID),
    )


EFFECT = Effect(NAME, Params, fd_element, rig_law, candidate,
                summary="rubber top mount in series between each rod and the sprung mass")
