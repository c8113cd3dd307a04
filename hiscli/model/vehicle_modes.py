r"""Modes of any `Vehicle` (roots of det B(s) = 0), their classification, and quasi-static modal stiffness.

Roots.  As `hiscli.model.modes` does for the half-car: seeds from the quadratic eigenproblem with the
hydraulics frozen at a trial frequency ω0 (K_eq = Re B(jω0) + ω0² M, C_eq = Im B(jω0)/ω0, ω0 ← |s|
iterated), then Newton on ln det B with d/ds ln det B = tr(B⁻¹ B'(s)).  ω_n = |s|, ζ = −Re s/|s|.

Classification.  Each root's mode shape v (the null vector of B(s)) is split into kinetic-energy shares:
the body's bounce m|v_z|², roll I_xx|v_φ|², pitch I_yy|v_θ|², and the wheels' displacement w projected on
wheel patterns made orthonormal in the unsprung masses (share_j = |p̂_jᵀ M_u w|²).  The patterns are

- four stations, one in each quadrant about the stations' centre: bounce (+,+,+,+), roll sign y,
  pitch sign x, and warp (articulation) sign x · sign y, i.e. +,−,−,+ for FL, FR, RL, RR; these wheel
  modes are named wheel_hop_bounce, wheel_hop_roll, wheel_hop_pitch and warp;
- two stations on either side (the roll rig): wheel_hop_in_phase, wheel_hop_out_of_phase;
- otherwise one per station: wheel_hop_<station>.

Roots and classes are matched one-to-one (`linear_sum_assignment` on −ln share); a root left over
(e.g. a line resonance below the cap) is named `other`.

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
from scipy.optimize import linear_sum_assignment

from hiscli.model.modes import Mode, frozen_eigs, newton_root, root_seeds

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
class VehicleModes:
    modes: list[VehicleMode]
    dof: tuple[str, ...]
    label: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> VehicleMode:
        for m in self.modes:
            if m.name == name:
                return m
        raise KeyError(name)

    @property
    def names(self) -> list[str]:
        return [m.name for m in self.modes]

    def table(self) -> pd.DataFrame:
        import pandas as pd

        return pd.DataFrame([{"mode": m.name, "kind": m.kind, "omega_n_rad_s": m.omega_n,
                              "frequency_Hz": m.frequency_hz, "zeta": m.zeta,
                              **{f"share_{k}": v for k, v in m.energy_shares.items()}} for m in self.modes])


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


def _mass_orthonormal(patterns: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Gram–Schmidt in the inner product ⟨a, b⟩ = aᵀ diag(m) b."""
    out = []
    for p in patterns.astype(float):
        for q in out:
            p = p - (q @ (m * p)) * q
        out.append(p / np.sqrt(p @ (m * p)))
    return np.array(out)


def energy_shares(v: Vehicle, shape: np.ndarray) -> tuple[tuple[str, ...], np.ndarray]:
    """(class names, kinetic-energy shares summing to 1) of a mode shape over `v.dof`."""
    nb = v.n_body
    names, patterns = wheel_patterns(v)
    basis = _mass_orthonormal(patterns, v.unsprung_mass)
    body = np.diag(v.M)[:nb] * np.abs(shape[:nb]) ** 2
    wheels = np.abs(basis @ (v.unsprung_mass * shape[nb:])) ** 2
    e = np.concatenate([body, wheels])
    return BODY[:nb] + names, e / e.sum()


# --- roots -----------------------------------------------------------------------------------------
def _seed_eigs(v: Vehicle, omegas: np.ndarray) -> list[np.ndarray]:
    return frozen_eigs(v.M, v.dynamic_stiffness, omegas)


def _newton(v: Vehicle, s0: complex, known: tuple[complex, ...] = ()) -> tuple[complex, int, bool]:
    return newton_root(v.dynamic_stiffness, s0, known=known)


def find_roots(v: Vehicle, seed_iterations: int = 8) -> list[tuple[complex, int]]:
    """The oscillatory roots (Im s > 0) of det B(s) below 10× the highest mechanical frequency."""
    seeds, w_cap = root_seeds(v.M, v.K, lambda w: _seed_eigs(v, w), seed_iterations)
    roots: list[tuple[complex, int]] = []

    def add(s: complex, its: int, ok: bool) -> None:
        if ok and s.imag > 0 and abs(s) < w_cap and all(abs(s - r) > 1e-6 * abs(s) for r, _ in roots):
            roots.append((s, its))

    for lam in seeds:
        add(*_newton(v, lam))
    # seeds that fell into a root already found: again, with the found roots deflated (conjugates too)
    for lam in seeds:
        if len(roots) >= len(v.dof):
            break
        known = tuple(r for r, _ in roots) + tuple(r.conjugate() for r, _ in roots)
        s, its, ok = _newton(v, lam, known=known)
        if ok:  # polish on det B itself (a spurious root of the deflated function goes to a known one)
            s, its2, ok = _newton(v, s)
            add(s, its + its2, ok)
    return sorted(roots, key=lambda r: abs(r[0]))


def solve_modes(v: Vehicle, seed_iterations: int = 8) -> VehicleModes:
    """The classified modes of a Vehicle, sorted body first (bounce, roll, pitch) then wheel modes."""
    roots = find_roots(v, seed_iterations)
    shapes, shares, residuals = [], [], []
    names: tuple[str, ...] = ()
    for s, _ in roots:
        _, sv, vh = np.linalg.svd(v.dynamic_stiffness(np.array([s]))[0])
        shape = vh[-1].conj()
        shapes.append(shape / shape[np.argmax(np.abs(shape))])
        residuals.append(float(sv[-1] / sv[0]))
        names, e = energy_shares(v, shape)
        shares.append(e)
    modes: list[VehicleMode] = []
    assigned: dict[int, int] = {}
    if roots:
        rows, cols = linear_sum_assignment(-np.log(np.array(shares) + 1e-300))
        assigned = dict(zip(rows.tolist(), cols.tolist(), strict=True))
    for r, (s, its) in enumerate(roots):
        c = assigned.get(r)
        name = names[c] if c is not None else "other"
        kind = "body" if name in BODY else ("other" if c is None else "wheel hop")
        modes.append(VehicleMode(name=name, kind=kind, s=s, shape=shapes[r], residual=residuals[r],
                                 iterations=its, energy_shares=dict(zip(names, map(float, shares[r]),
                                                                        strict=True))))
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
