r"""The 4-DOF roll-plane half-car: M, C, K, the cylinder coupling and the road forcing.

Coordinates y = [y_wl, y_wr, y_v, θ] (m, m, m, rad), up positive; θ > 0 lifts the left side.
The body points above the struts are at y_v ± bθ (+ left).  Suspension compressions:

    δ_l = y_wl − y_v − bθ,    δ_r = y_wr − y_v + bθ.

Cylinders (rig of record): barrel on the wheel, rod up to the sprung mass; chambers
1 left annulus, 2 left bore, 3 right annulus, 4 right bore.  Compression pushes oil out of the bore
(q = A_p δ̇) and draws it into the annulus (q = −A_a δ̇).  In the paper's notation (Eqs. 1–2)

    q = A D2 ẏ,   generalised force = D1 A p,   D1 = −D2ᵀ,

so the hydraulic damping matrix is C'(s) = −D1 A Z(s) A D2 = (A D2)ᵀ Z(s) (A D2), and power
balance reads (D1 A p)ᵀ ẏ = −pᵀ q.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from hiscli.config.setup import RESPONSES, chamber_areas

__all__ = ["DOF", "Mechanics", "chamber_areas"]

DOF = RESPONSES


@dataclass(frozen=True)
class Mechanics:
    """Mechanical matrices of the half-car, all SI."""

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    half_track: float
    tyre_stiffness: tuple[float, float]
    tyre_damping: tuple[float, float]

    @classmethod
    def build(cls, *, unsprung: tuple[float, float], sprung_mass: float, roll_inertia: float,
              half_track: float, k_s: tuple[float, float], c_s: tuple[float, float],
              k_t: tuple[float, float], c_t: tuple[float, float]) -> Mechanics:
        """Assemble M, C, K from springs as Σ k e eᵀ over the spring elongation vectors e."""
        b = half_track
        M = np.diag([unsprung[0], unsprung[1], sprung_mass, roll_inertia]).astype(float)
        return cls(M=M, C=_assemble(b, c_s, c_t), K=_assemble(b, k_s, k_t), half_track=b,
                   tyre_stiffness=tuple(k_t), tyre_damping=tuple(c_t))

    def with_damping(self, suspension: tuple[float, float], tyre: tuple[float, float]) -> Mechanics:
        """These mechanics with viscous damping added in the springs (per side, N s/m): C += Σ c e eᵀ, and
        the tyres' in the road forcing."""
        return replace(self, C=self.C + _assemble(self.half_track, suspension, tyre),
                       tyre_damping=(self.tyre_damping[0] + tyre[0], self.tyre_damping[1] + tyre[1]))

    def road_forcing(self, s: np.ndarray) -> np.ndarray:
        """F̄(s) (n, 4, 2): generalised force per unit road displacement [ξ_l, ξ_r] (Eq. 4)."""
        F = np.zeros(s.shape + (4, 2), dtype=complex)
        F[:, 0, 0] = self.tyre_stiffness[0] + s * self.tyre_damping[0]
        F[:, 1, 1] = self.tyre_stiffness[1] + s * self.tyre_damping[1]
        return F



def _assemble(b: float, ks, kt) -> np.ndarray:
    """Σ k e eᵀ over the spring elongation vectors: suspensions δ_l, δ_r and tyres (road at rest)."""
    e_sl = np.array([1.0, 0.0, -1.0, -b])  # δ_l
    e_sr = np.array([0.0, 1.0, -1.0, b])  # δ_r
    e_tl = np.array([1.0, 0.0, 0.0, 0.0])  # tyre deflections (road at rest)
    e_tr = np.array([0.0, 1.0, 0.0, 0.0])
    return (ks[0] * np.outer(e_sl, e_sl) + ks[1] * np.outer(e_sr, e_sr)
            + kt[0] * np.outer(e_tl, e_tl) + kt[1] * np.outer(e_tr, e_tr))
