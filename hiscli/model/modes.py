r"""Complex modes of the integrated half-car: the nonlinear eigenproblem det B(s) = 0.

Z depends on s, so the modes are roots of det B(s) = 0 rather than eigenvalues of a matrix pencil.
Each root is found in two stages:

1. Seed.  At a trial frequency ω0 the hydraulics are frozen into an equivalent stiffness and damping,
   K_eq = Re B(jω0) + ω0² M and C_eq = Im B(jω0)/ω0, and the quadratic eigenproblem
   (s² M + s C_eq + K_eq) v = 0 is solved; ω0 ← |s_k| is iterated for each mode k (a lumped linear
   model at that mode's own frequency).
2. Newton on the determinant, using d/ds ln det B = tr(B⁻¹ B'(s)):
   s ← s − 1 / tr(B⁻¹ B'),  with B' by a central difference.

ω_n = |s|, ζ = −Re s/|s|.  Modes are named by their mode shapes (null vectors of B(s)): the
kinetic-energy shares of bounce, roll, in-phase and out-of-phase wheel hop, assigned one-to-one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import linear_sum_assignment

from hiscli.units import rad_to_hz

if TYPE_CHECKING:
    import pandas as pd

    from hiscli.model.halfcar import HalfCar

MODE_NAMES = ("bounce", "roll", "wheel_hop_in_phase", "wheel_hop_out_of_phase")


@dataclass(frozen=True)
class Mode:
    name: str
    s: complex
    shape: np.ndarray  # null vector of B(s) in y = [y_wl, y_wr, y_v, θ]
    energy_shares: dict
    residual: float  # smallest singular value of B(s) relative to its largest
    iterations: int

    @property
    def omega_n(self) -> float:
        return float(abs(self.s))

    @property
    def zeta(self) -> float:
        return float(-self.s.real / abs(self.s))

    @property
    def frequency_hz(self) -> float:
        return rad_to_hz(self.omega_n)

    def as_dict(self) -> dict:
        return {"name": self.name, "omega_n_rad_s": self.omega_n, "frequency_Hz": self.frequency_hz,
                "zeta": self.zeta, "s_real": float(self.s.real), "s_imag": float(self.s.imag)}


@dataclass
class ModalResult:
    modes: list[Mode]
    label: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> Mode:
        for m in self.modes:
            if m.name == name:
                return m
        raise KeyError(name)

    def __contains__(self, name: str) -> bool:
        return any(m.name == name for m in self.modes)

    @property
    def names(self) -> list[str]:
        return [m.name for m in self.modes]

    def table(self) -> pd.DataFrame:
        """One row per mode: its `as_dict` but s, and its kinetic-energy shares."""
        import pandas as pd

        rows = []
        for m in self.modes:
            d = {k: v for k, v in m.as_dict().items() if k not in ("s_real", "s_imag")}
            rows.append({"mode": d.pop("name"), **d, **{f"share_{k}": v for k, v in m.energy_shares.items()}})
        return pd.DataFrame(rows)


HALF_CAR_WHEEL_PATTERNS = np.array([[1.0, 1.0], [1.0, -1.0]])  # in phase, out of phase (left, right)


def kinetic_shares(m_body: np.ndarray, v_body: np.ndarray, m_wheel: np.ndarray, patterns: np.ndarray,
                   v_wheel: np.ndarray) -> np.ndarray:
    """Kinetic-energy shares (summing to 1 on the last axis) of mode shapes (…, n): the body's m_i|v_i|² per
    coordinate, then the wheels' displacement w on the patterns P made orthonormal in the unsprung masses
    (Gram–Schmidt, i.e. p̂ = L⁻¹ P with L Lᵀ = P M_u Pᵀ), |p̂_jᵀ M_u w|²; masses broadcast against the
    shapes' leading axes."""
    P = np.asarray(patterns, dtype=float)
    L = np.linalg.cholesky((P * m_wheel[..., None, :]) @ P.T)
    wheels = np.abs(np.linalg.solve(L, P @ (m_wheel * v_wheel)[..., None])[..., 0]) ** 2
    body = m_body * np.abs(v_body) ** 2
    lead = np.broadcast_shapes(body.shape[:-1], wheels.shape[:-1])
    e = np.concatenate([np.broadcast_to(body, lead + body.shape[-1:]),
                        np.broadcast_to(wheels, lead + wheels.shape[-1:])], axis=-1)
    return e / e.sum(axis=-1, keepdims=True)


def halfcar_shares(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Kinetic-energy shares (…, 4) of [bounce, roll, wheel in phase, wheel out of phase] in shapes
    y = [y_wl, y_wr, y_v, θ] (…, 4), masses m = diag M (…, 4) (equal wheel masses: in phase
    (M₀+M₁)|(v₀+v₁)/2|²)."""
    return kinetic_shares(m[..., 2:], v[..., 2:], m[..., :2], HALF_CAR_WHEEL_PATTERNS, v[..., :2])


def _energy_shares(model, v: np.ndarray) -> np.ndarray:
    return halfcar_shares(np.diag(model.mech.M), v)


def frozen_eigs(M: np.ndarray, dynamic_stiffness, omegas: np.ndarray) -> list[np.ndarray]:
    """At each trial ω0 of `omegas` (one evaluation of B(s) for all), the eigenvalues (Im > 0, by |λ|) of the
    quadratic problem s²M + sC_eq + K_eq with the hydraulics of `dynamic_stiffness` (B(s), any size) frozen
    at ω0: K_eq = Re B(jω0) + ω0²M, C_eq = Im B(jω0)/ω0."""
    w = np.asarray(omegas, dtype=float).reshape(-1, 1, 1)
    n = M.shape[0]
    B0 = dynamic_stiffness(1j * w.reshape(-1))
    Minv = np.linalg.inv(M)
    A = np.zeros((w.shape[0], 2 * n, 2 * n))
    A[:, :n, n:] = np.eye(n)
    A[:, n:, :n] = -Minv @ (B0.real + w**2 * M)
    A[:, n:, n:] = -Minv @ (B0.imag / w)
    out = []
    for lam in np.linalg.eigvals(A):
        lam = lam[lam.imag > 1e-9]
        out.append(lam[np.argsort(np.abs(lam))])
    return out


def _seed_eigs(model, omegas: np.ndarray) -> list[np.ndarray]:
    return frozen_eigs(model.mech.M, model.dynamic_stiffness, omegas)


def newton_root(dynamic_stiffness, s0: complex, tol: float = 1e-12, maxit: int = 60,
                known: tuple[complex, ...] = ()) -> tuple[complex, int, bool]:
    """`newton_many` from one start."""
    return newton_many(dynamic_stiffness, [s0], tol, maxit, known)[0]


def _newton(model, s0: complex, tol: float = 1e-12, maxit: int = 60) -> tuple[complex, int, bool]:
    return newton_root(model.dynamic_stiffness, s0, tol, maxit)


def _newton_many(model, starts, tol: float = 1e-12, maxit: int = 60) -> list[tuple[complex, int, bool]]:
    return newton_many(model.dynamic_stiffness, starts, tol, maxit)


def newton_many(dynamic_stiffness, starts, tol: float = 1e-12, maxit: int = 60,
                known: tuple[complex, ...] = ()) -> list[tuple[complex, int, bool]]:
    """(root, iterations, converged) from each start: Newton on ln det B(s) − Σ ln(s − r) over the `known`
    roots r (deflation: they repel), d/ds ln det B = tr(B⁻¹ B′), B′ by central differences; huge steps
    damped to 0.3 |s|.  Each iteration evaluates B(s) for every unfinished root in one call (3 points per
    root); each root's iterations are those it would follow alone."""
    s = [complex(x) for x in starts]
    out: list = [None] * len(s)
    active = list(range(len(s)))
    for it in range(1, maxit + 1):
        if not active:
            break
        h = [1e-6 * abs(s[k]) for k in active]
        pts = np.array([p for k, hk in zip(active, h, strict=True) for p in (s[k], s[k] + hk, s[k] - hk)])
        Bs = dynamic_stiffness(pts)
        Bs = Bs.reshape(len(active), 3, *Bs.shape[1:])
        still = []
        for j, (k, hk) in enumerate(zip(active, h, strict=True)):
            dB = (Bs[j, 1] - Bs[j, 2]) / (2 * hk)
            try:
                g = np.trace(np.linalg.solve(Bs[j, 0], dB))
                if known:
                    g -= sum(1.0 / (s[k] - r) for r in known)
            except np.linalg.LinAlgError:
                out[k] = (s[k], it, True)  # exactly singular: s is a root
                continue
            if g == 0:
                out[k] = (s[k], it, False)
                continue
            step = 1.0 / g
            if abs(step) > 0.3 * abs(s[k]):  # damp huge steps (stay near the seed's basin)
                step *= 0.3 * abs(s[k]) / abs(step)
            s[k] -= step
            if abs(step) < tol * abs(s[k]):
                out[k] = (s[k], it, True)
            else:
                still.append(k)
        active = still
    for k in active:
        out[k] = (s[k], maxit, False)
    return out


def root_seeds(M: np.ndarray, K: np.ndarray, frozen_eigs, seed_iterations: int = 8
               ) -> tuple[list[complex], float]:
    """Starting points for Newton on det B(s) = 0, and the cap 10× the highest mechanical frequency
    (structural modes only, not line resonances).  `frozen_eigs(ω)` gives, for an array of trial
    frequencies, the eigenvalues of the model with its hydraulics frozen at each.  Each seed: a trial
    frequency ω0 (the mechanical ones and those of the model frozen at 1 rad/s), then the fixed point
    ω0 ← |s| on the nearest eigenvalue (all seeds' iterations in one evaluation each); and, as a
    fallback, every frozen eigenvalue at each mechanical frequency."""
    w_mech = np.sqrt(np.abs(np.linalg.eigvals(np.linalg.solve(M, K))))
    w = np.concatenate([w_mech, np.abs(frozen_eigs(np.array([1.0]))[0])])
    lam: list = [None] * w.size
    active = list(range(w.size))
    for _ in range(seed_iterations):
        if not active:
            break
        still = []
        for k, eig in zip(active, frozen_eigs(w[active]), strict=True):
            if eig.size == 0:
                continue
            lam[k] = eig[np.argmin(np.abs(np.abs(eig) - w[k]))]
            if abs(abs(lam[k]) - w[k]) >= 1e-8 * w[k]:
                w[k] = abs(lam[k])
                still.append(k)
        active = still
    seeds = [x for x in lam if x is not None]
    for eig in frozen_eigs(w_mech):
        seeds.extend(eig)
    return seeds, 10.0 * float(w_mech.max())


def find_roots(M: np.ndarray, K: np.ndarray, dynamic_stiffness, seed_iterations: int = 8, wanted: int = 0
               ) -> list[tuple[complex, int]]:
    """(root, iterations) of the oscillatory roots (Im s > 0) of det B(s) below 10× the highest mechanical
    frequency, sorted by |s|: Newton from every seed of `root_seeds` (batched); then, while fewer than
    `wanted` are found, from the seeds again with the found roots (and conjugates) deflated, each result
    polished on det B itself (a spurious root of the deflated function goes to a known one)."""
    seeds, w_cap = root_seeds(M, K, lambda w: frozen_eigs(M, dynamic_stiffness, w), seed_iterations)
    roots: list[tuple[complex, int]] = []

    def add(s: complex, its: int, ok: bool) -> None:
        if ok and s.imag > 0 and abs(s) < w_cap and all(abs(s - r) > 1e-6 * abs(s) for r, _ in roots):
            roots.append((s, its))

    for s, its, ok in newton_many(dynamic_stiffness, seeds):
        add(s, its, ok)
    for lam in seeds:
        if len(roots) >= wanted:
            break
        known = tuple(r for r, _ in roots) + tuple(r.conjugate() for r, _ in roots)
        s, its, ok = newton_root(dynamic_stiffness, lam, known=known)
        if ok:
            s, its2, ok = newton_root(dynamic_stiffness, s)
            add(s, its + its2, ok)
    return sorted(roots, key=lambda r: abs(r[0]))


def classify(dynamic_stiffness, roots: list[tuple[complex, int]], shares_of
             ) -> list[tuple[complex, int, np.ndarray, float, np.ndarray, int | None]]:
    """Per root: (s, iterations, shape (null vector of B(s), largest entry 1), residual (smallest singular
    value of B(s) relative to its largest), kinetic-energy shares (`shares_of` the null vectors, (n, ·)
    at once), the class
    assigned one-to-one by `linear_sum_assignment` on −ln share, or None for a root left over)."""
    if not roots:
        return []
    _, sv, vh = np.linalg.svd(dynamic_stiffness(np.array([s for s, _ in roots])))
    vs = vh[:, -1, :].conj()
    shares = shares_of(vs)
    rows, cols = linear_sum_assignment(-np.log(shares + 1e-300))
    assigned = dict(zip(rows.tolist(), cols.tolist(), strict=True))
    return [(s, its, _unit_largest(vs[r]), float(sv[r, -1] / sv[r, 0]), shares[r], assigned.get(r))
            for r, (s, its) in enumerate(roots)]


def _unit_largest(v: np.ndarray) -> np.ndarray:
    """v scaled so that its largest entry is 1; of entries equal in size to 1e-9 (a symmetric shape,
    e.g. warp's ±1), the first, so that rounding does not flip the sign."""
    a = np.abs(v)
    return v / v[np.flatnonzero(a >= (1 - 1e-9) * a.max())[0]]


def solve_modes(model: HalfCar, seed_iterations: int = 8, guesses: ModalResult | None = None) -> ModalResult:
    """The four structural modes (bounce, roll, in/out-of-phase wheel hop) of a `HalfCar`.

    `guesses` (the modes of a nearby model, e.g. the previous step of a fit) start Newton directly
    and skip the seeding; if any of them fails to converge the full search runs.
    """
    if guesses is not None:
        warm = _from_guesses(model, guesses)
        if warm is not None:
            return warm
    return _classify(model, find_roots(model.mech.M, model.mech.K, model.dynamic_stiffness, seed_iterations))


def _from_guesses(model, guesses: ModalResult) -> ModalResult | None:
    roots: list[tuple[complex, int]] = []
    for s, its, ok in _newton_many(model, [m.s for m in guesses.modes]):
        if not ok or s.imag <= 0 or any(abs(s - r) <= 1e-6 * abs(s) for r, _ in roots):
            return None
        roots.append((s, its))
    result = _classify(model, roots)
    if [m.name for m in result.modes] != [m.name for m in guesses.modes]:
        return None  # the modes swapped character: search afresh
    return result


def _classify(model, roots: list[tuple[complex, int]]) -> ModalResult:
    """The roots named one-to-one by their shapes' energy shares (a root left over is dropped)."""
    modes = [Mode(name=MODE_NAMES[c], s=s, shape=v, residual=res, iterations=its,
                  energy_shares=dict(zip(MODE_NAMES, map(float, e), strict=True)))
             for s, its, v, res, e, c in classify(model.dynamic_stiffness, roots,
                                                  lambda v: _energy_shares(model, v)) if c is not None]
    modes.sort(key=lambda m: MODE_NAMES.index(m.name))
    return ModalResult(modes=modes, label=dict(model.label))
