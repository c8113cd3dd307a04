r"""Modes of any `Vehicle` (roots of det B(s) = 0), their classification, and quasi-static modal stiffness.

Roots.  `hiscli.model.modes.find_roots`, shared with the half-car: seeds from the quadratic
eigenproblem with the hydraulics frozen at a trial frequency ω0 (K_eq = Re B(jω0) + ω0² M,
C_eq = Im B(jω0)/ω0, ω0 ← |s| iterated), then Newton on ln det B with
d/ds ln det B = tr(B⁻¹ B'(s)).  ω_n = |s|, ζ = −Re s/|s|.

Classification.  Each root's mode shape v (the null vector of B(s)) is split into kinetic-energy shares:
the body's bounce m|v_z|², roll I_xx|v_φ|², pitch I_yy|v_θ|², and the wheels' displacement w projected on
wheel patterns made orthonormal in the unsprung masses (share_j = |p̂_jᵀ M_u w|²).  The patterns are

- four stations, one in each quadrant about the stations' centre: bounce (+,+,+,+), roll sign y,
  pitch sign x, and warp (articulation) sign x · sign y, i.e. +,−,−,+ for FL, FR, RL, RR; these wheel
  modes are named wheel_hop_bounce, wheel_hop_roll, wheel_hop_pitch and warp;
- two stations on either side (the roll rig): wheel_hop_in_phase, wheel_hop_out_of_phase;
- otherwise one per station: wheel_hop_<station>.

Roots and classes are matched one-to-one (`hiscli.model.modes.classify`: `linear_sum_assignment` on
−ln share); a root left over (e.g. a line resonance below the cap) is named `other`.

Quasi-static modal stiffness (`modal_stiffness`), from K_qs = lim_{ω→0} Re B(jω) (`Vehicle.static_stiffness`):

- bounce (N/m), roll (N·m/rad), pitch (N·m/rad): the body's stiffness with the wheels condensed out
  (tyres on a fixed road), K_body = K_bb − K_bw K_ww⁻¹ K_wb, its diagonal entries;
- warp (N/m): the contact patches displaced by w·e, e = (+1, −1, −1, +1) (FL, FR, RL, RR), everything
  else free: k_warp = eᵀ K_road e with K_road = K_t − F₀ᵀ K_qs⁻¹ F₀ (F₀ = F̄(0), K_t = diag k_t); the
  force Σ e_i F_i per unit w.  A conventional car with equal corners has k_warp = 4 k_s k_t/(k_s + k_t).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from hiscli.model.modes import ModalResult, Mode, classify, find_roots, kinetic_shares

if TYPE_CHECKING:
    import pandas as pd

    from hiscli.model.vehicle import Vehicle

BODY = ("bounce", "roll", "pitch")


@dataclass(frozen=True)
class VehicleMode(Mode):
    """A mode of a vehicle: `shape` over Vehicle.dof (largest entry 1), and its kind."""

    kind: str = "other"  # "body", "wheel hop" or "other"

    def as_dict(self) -> dict:
        return {"name": self.name, "kind": self.kind, **{k: v for k, v in super().as_dict().items()
                                                          if k != "name"}}


@dataclass
class VehicleModes(ModalResult):
    """The modes of a vehicle (`ModalResult`'s look-up and table), over `dof`."""

    modes: list[VehicleMode] = field(default_factory=list)
    dof: tuple[str, ...] = ()


# --- classification --------------------------------------------------------------------------------
def wheel_patterns(v: Vehicle) -> tuple[tuple[str, ...], np.ndarray]:
    """Names and patterns (n_pattern, nstation) of the wheel modes (module docstring)."""
    n = len(v.stations)
    sx = np.sign(np.round(v.x - v.x.mean(), 9))
    sy = np.sign(np.round(v.y - v.y.mean(), 9))
    quads = {(a, b) for a, b in zip(sx, sy, strict=True)}
    if n == 4 and len(quads) == 4 and 0 not in sx and 0 not in sy:
        return (("wheel_hop_bounce", "wheel_hop_roll", "wheel_hop_pitch", "warp"),
                np.vstack([np.ones(n), sy, sx, sx * sy]))
    if n == 2 and set(sy) == {-1.0, 1.0}:
        return ("wheel_hop_in_phase", "wheel_hop_out_of_phase"), np.vstack([np.ones(2), sy])
    return tuple(f"wheel_hop_{s}" for s in v.stations), np.eye(n)


def energy_shares(v: Vehicle, shape: np.ndarray) -> tuple[tuple[str, ...], np.ndarray]:
    """(class names, kinetic-energy shares summing to 1) of mode shapes (…, len(v.dof)) over `v.dof`."""
    nb = v.n_body
    names, patterns = wheel_patterns(v)
    return BODY[:nb] + names, kinetic_shares(np.diag(v.M)[:nb], shape[..., :nb], v.unsprung_mass, patterns,
                                             shape[..., nb:])


# --- roots -----------------------------------------------------------------------------------------
def solve_modes(v: Vehicle, seed_iterations: int = 8) -> VehicleModes:
    """The classified modes of a Vehicle, sorted body first (bounce, roll, pitch) then wheel modes."""
    roots = find_roots(v.M, v.K, v.dynamic_stiffness, seed_iterations, wanted=len(v.dof))
    names = BODY[:v.n_body] + wheel_patterns(v)[0]
    modes: list[VehicleMode] = []
    for s, its, shape, res, e, c in classify(v.dynamic_stiffness, roots, lambda x: energy_shares(v, x)[1]):
        name = names[c] if c is not None else "other"
        kind = "body" if name in BODY else ("other" if c is None else "wheel hop")
        modes.append(VehicleMode(name=name, kind=kind, s=s, shape=shape, residual=res, iterations=its,
                                 energy_shares=dict(zip(names, map(float, e), strict=True))))
    order = {n: i for i, n in enumerate(names)}
    modes.sort(key=lambda m: (order.get(m.name, len(order)), m.omega_n))
    return VehicleModes(modes=modes, dof=v.dof, label={"vehicle": v.name, "his": v.with_his})


# --- quasi-static modal stiffness ------------------------------------------------------------------
UNITS = {"bounce": "N/m", "roll": "N m/rad", "pitch": "N m/rad", "warp": "N/m"}


def warp_pattern(v: Vehicle) -> np.ndarray | None:
    """e = sign x · sign y per station (+,−,−,+ for FL, FR, RL, RR), or None without four quadrants."""
    names, patterns = wheel_patterns(v)
    return patterns[names.index("warp")] if "warp" in names else None


def body_mode_stiffness(v: Vehicle, K: np.ndarray | None = None) -> dict[str, float]:
    """{bounce, roll, [pitch], [warp]} quasi-static stiffness of `v` (module docstring)."""
    K = v.static_stiffness() if K is None else K
    nb = v.n_body
    Kbb, Kbw, Kww = K[:nb, :nb], K[:nb, nb:], K[nb:, nb:]
    K_body = Kbb - Kbw @ np.linalg.solve(Kww, Kbw.T)
    out = {name: float(K_body[i, i]) for i, name in enumerate(BODY[:nb])}
    e = warp_pattern(v)
    if e is not None:
        F0 = v.road_forcing(np.array([0.0]))[0].real
        K_road = np.diag(v.tyre_stiffness) - F0.T @ np.linalg.solve(K, F0)
        out["warp"] = float(e @ K_road @ e)
    return out


@dataclass
class ModalStiffness:
    """Quasi-static stiffness of each body mode, conventional and with the HIS."""

    conventional: dict[str, float]
    his: dict[str, float]
    label: dict = field(default_factory=dict)

    def ratio(self, mode: str) -> float:
        return self.his[mode] / self.conventional[mode]

    def table(self) -> pd.DataFrame:
        import pandas as pd

        return pd.DataFrame([{"mode": k, "unit": UNITS[k], "conventional": self.conventional[k],
                              "with_his": self.his[k], "ratio": self.ratio(k)} for k in self.conventional])


def modal_stiffness(v: Vehicle) -> ModalStiffness:
    """The quasi-static modal stiffness table of `v` and of `v.conventional()`."""
    return ModalStiffness(conventional=body_mode_stiffness(v.conventional()), his=body_mode_stiffness(v),
                          label={"vehicle": v.name})
