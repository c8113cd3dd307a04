r"""The integrated half-car + HIS in the frequency domain (the paper's Eqs. 1–5).

    B(s) Y(s) = F̄(s) ξ(s),   B(s) = s² M + s (C + C'(s)) + K,   C'(s) = −D1 A Z(s) A D2.

The cylinders act on their compressions c = E y (E = [[1, 0, −1, −b], [0, 1, −1, b]]); the chamber
flows are q = A S ċ with S mapping compressions to chambers 1–4 (annulus −, bore +).  The hydraulic
dynamic stiffness on c is K_c(s) = s Sᵀ A Z(s) A S, so D2 = S E and C'(s) = Eᵀ Sᵀ A Z A S E.

Rubber top mounts (effect `top_mount_compliance`) put a massless node between each rod and the
body; the node is condensed out at every frequency: Λ_red = Λ_yy − Λ_yz Λ_zz⁻¹ Λ_zy.

The rig drives the left wheel by displacement, so its transmissibilities solve the remaining three
rows with y_wl prescribed: Y_r = −B_rr⁻¹ B_r,wl U.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from hiscli.model.mechanics import Mechanics
from hiscli.model.system import HydraulicSystem

if TYPE_CHECKING:
    from collections.abc import Sequence

    import pandas as pd
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from hiscli.model.modes import ModalResult


def congruence(X: np.ndarray, P: np.ndarray, Q: np.ndarray | None = None) -> np.ndarray:
    """Pᵀ X Q for a stack X (n, k, k) and constant P (k, i), Q (k, j), as two BLAS products."""
    Q = P if Q is None else Q
    n, k, _ = X.shape
    XQ = (X.reshape(n * k, k) @ Q).reshape(n, k, Q.shape[1])  # X Q
    return (np.swapaxes(XQ, 1, 2).reshape(-1, k) @ P).reshape(n, Q.shape[1], P.shape[1]).swapaxes(1, 2)


C_REF = 1e3  # N s/m: the scale on which friction's equivalent damping is compared while iterating

# compressions (left, right) -> chambers 1..4: annulus fills (−), bore empties (+)
S_CHAMBERS = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])


@dataclass(frozen=True)
class TopMount:
    """Rubber top mount per strut: complex stiffness k (1 + jη) + s c."""

    stiffness: float
    damping: float = 0.0
    loss_factor: float = 0.0

    def dynamic_stiffness(self, s: np.ndarray) -> np.ndarray:
        return self.stiffness * (1.0 + 1j * self.loss_factor) + s * self.damping


@dataclass(frozen=True)
class HalfCar:
    """The linear frequency-domain model of one rig setup."""

    mech: Mechanics
    hyd: HydraulicSystem | None
    top_mount: TopMount | None = None
    valve_law: tuple[float, float] | None = None  # (knee_flow, slope_ratio) of valve_nonlinearity
    friction_force: float = 0.0  # coulomb_friction per strut, N
    label: dict = field(default_factory=dict)

    # --- matrices of the paper ---------------------------------------------------------------
    @property
    def E(self) -> np.ndarray:
        b = self.mech.half_track
        return np.array([[1.0, 0.0, -1.0, -b], [0.0, 1.0, -1.0, b]])

    @property
    def A(self) -> np.ndarray:
        """Chamber area matrix A = diag(A1..A4)."""
        return np.diag(self.hyd.areas) if self.hyd is not None else np.zeros((4, 4))

    @property
    def D2(self) -> np.ndarray:
        """q = A D2 ẏ."""
        return S_CHAMBERS @ self.E

    @property
    def D1(self) -> np.ndarray:
        """Generalised hydraulic force D1 A p, with D1 = −D2ᵀ (power balance)."""
        return -self.D2.T

    def hydraulic_damping(self, s: np.ndarray) -> np.ndarray:
        """C'(s) = −D1 A Z(s) A D2 (n, 4, 4), force per velocity (without top mounts)."""
        Z = self.hyd.impedance(s)
        return congruence(Z, -(self.D1 @ self.A).T, self.A @ self.D2)

    def strut_stiffness(self, s: np.ndarray) -> np.ndarray:
        """K_c(s) = s Sᵀ A Z(s) A S (n, 2, 2): the cylinders' dynamic stiffness on their compressions."""
        s = np.asarray(s, dtype=complex)
        if self.hyd is None:
            return np.zeros(s.shape + (2, 2), dtype=complex)
        Z = self.hyd.impedance(s)
        return s[:, None, None] * congruence(Z, self.A @ S_CHAMBERS)

    def dynamic_stiffness(self, s: np.ndarray, strut_damping: np.ndarray | None = None) -> np.ndarray:
        """B(s) = s² M + s C + K + (hydraulic struts, through the top mounts if any), (n, 4, 4).

        `strut_damping` (n, 2) adds per-frequency viscous coefficients across each strut (the
        describing function of dry friction)."""
        return self._assemble(s, strut_damping)[0]

    def _assemble(self, s: np.ndarray, strut_damping: np.ndarray | None = None):
        """B(s) and the map P(s) (n, 2, 4) from y to the cylinder compressions."""
        s = np.asarray(s, dtype=complex).reshape(-1)
        m = self.mech
        E = self.E
        B = s[:, None, None] ** 2 * m.M + s[:, None, None] * m.C + m.K
        if strut_damping is not None:
            cd = np.zeros(s.shape + (2, 2), dtype=complex)
            cd[:, 0, 0], cd[:, 1, 1] = strut_damping[:, 0], strut_damping[:, 1]
            B = B + s[:, None, None] * congruence(cd, E)
        P = np.broadcast_to(E, s.shape + E.shape)
        if self.hyd is None:
            return B, P
        Kc = self.strut_stiffness(s)
        if self.top_mount is None:
            return B + congruence(Kc, E), P
        # extended coordinates: cylinders between wheels and mount nodes z, mounts between z and body
        km = self.top_mount.dynamic_stiffness(s)[:, None, None] * np.eye(2)
        W = E + np.array([[0, 0, 1.0, m.half_track], [0, 0, 1.0, -m.half_track]])  # wheels only
        Bdy = W - E  # body points: y_v ± bθ
        # c = W y − z,   mount deflection = z − Bdy y
        L_yy = congruence(Kc, W) + congruence(km, Bdy)
        eye = np.eye(2)
        L_yz = -congruence(Kc, W, eye) - congruence(km, Bdy, eye)
        L_zz = Kc + km
        z_of_y = -np.linalg.solve(L_zz, np.swapaxes(L_yz, 1, 2))  # z = z_of_y · y
        red = L_yy + L_yz @ z_of_y
        return B + red, W[None] - z_of_y

    # --- responses ---------------------------------------------------------------------------
    def road_frf(self, omega: np.ndarray) -> np.ndarray:
        """H(jω) = B⁻¹ F̄ (n, 4, 2): displacements per unit road input [ξ_l, ξ_r] (Eq. 5)."""
        s = 1j * np.asarray(omega, dtype=float)
        return np.linalg.solve(self.dynamic_stiffness(s), self.mech.road_forcing(s))

    def transmissibility(self, omega: np.ndarray, amplitude: float | None = None) -> Transmissibility:
        """Right wheel, bounce (m/m) and roll (rad/m) per unit left-wheel displacement, complex.

        With `amplitude` (the left wheel's displacement amplitude, m) the amplitude-dependent elements
        enter as describing functions solved to a fixed point (`response`); without it the model is
        the paper's linear one."""
        return self.response(omega, amplitude).transmissibility

    def _solve_driven(self, s: np.ndarray, strut_damping=None):
        B, P = self._assemble(s, strut_damping)
        Yr = np.linalg.solve(B[:, 1:, 1:], -B[:, 1:, 0:1])[:, :, 0]
        return np.column_stack([np.ones(s.shape[0], dtype=complex), Yr]), P

    def response(self, omega: np.ndarray, amplitude: float | None = None, tol: float = 1e-6,
                 max_iter: int = 400, relax: float = 0.5, start: dict | None = None) -> Response:
        r"""The driven response, with the describing functions iterated to a fixed point.

        At the drive amplitude X every frequency's element amplitudes follow from the response:
        cylinder compressions ĉ = |P y| X, chamber flows q = A S s c, valve flows and accumulator
        flows through each circuit, strut compressions δ̂ = |E y| X.  They set the gas-law,
        valve and friction describing functions (`hiscli.model.describing`), which are updated with
        relaxation until the largest relative change is below `tol` at every frequency.  `start` (the
        `info` of a response of a nearby model on the same axis) warm-starts the iteration.
        """
        from hiscli.model.describing import EPS_MAX, coulomb_df, gas_law_df, valve_df

        omega = np.asarray(omega, dtype=float).reshape(-1)
        s = 1j * omega
        y, P = self._solve_driven(s)
        info = {"iterations": 0, "converged": np.ones(omega.shape, bool), "amplitude_m": amplitude}
        if amplitude is None or self.hyd is None and self.friction_force == 0:
            return Response(omega, y, self, info)
        hyd = self.hyd
        n = omega.size
        names = ("A", "B")
        valve = {f"{c}.{side}": np.ones(n) for c in names for side in ("left", "right")}
        gas = {c: np.ones(n) for c in names}
        fric = np.zeros((n, 2))
        if start is not None and start.get("gas_scale") and len(start["gas_scale"]["A"]) == n:
            # warm start only the elements this model has (a linear valve keeps its scale of 1)
            gas = {k: v.copy() for k, v in start["gas_scale"].items()}
            if self.valve_law is not None:
                valve = {k: v.copy() for k, v in start["valve_scale"].items()}
            if self.friction_force:
                fric = start["strut_damping"].copy()
        model = self
        if hyd is not None:
            model = replace(self, hyd=replace(hyd, valve_scale=dict(valve), gas_scale=dict(gas)))
        w = np.full(n, relax)  # per-frequency relaxation, halved where the iteration oscillates
        prev = np.full(n, np.inf)
        for it in range(1, max_iter + 1):
            y, P = model._solve_driven(s, fric if self.friction_force else None)
            new_valve, new_gas, eps_max = {}, {}, 0.0
            if hyd is not None:
                c = np.einsum("nij,nj->ni", P, y) * amplitude  # cylinder compressions (complex, m)
                q = (hyd.areas[None, :] * (c @ S_CHAMBERS.T)) * s[:, None]  # chamber outflows
                for name in names:
                    a, b = hyd.chambers(name)
                    flows = model.hyd.circuit_flows(s, name, q[:, a], q[:, b])
                    if self.valve_law is not None:
                        knee, ratio = self.valve_law
                        for side in ("left", "right"):
                            q_valve = np.abs(flows[f"{side}_valve"])
                            new_valve[f"{name}.{side}"] = valve_df(q_valve, knee, ratio)
                    e = np.abs(flows["accumulator"] / s) / hyd.accumulator.mean_volume
                    eps_max = max(eps_max, float(e.max()))
                    new_gas[name] = gas_law_df(e, hyd.accumulator.polytropic_index)
            new_fric = fric
            if self.friction_force:
                delta = np.abs(np.einsum("ij,nj->ni", self.E, y)) * amplitude
                new_fric = coulomb_df(self.friction_force, omega[:, None], delta)
            change = np.zeros(n)
            for d_old, d_new in ((valve, new_valve), (gas, new_gas)):
                for k, v in d_new.items():
                    change = np.maximum(change, np.abs(v - d_old[k]) / np.abs(d_old[k]))
            if self.friction_force:  # compared as φ = c/(c + c_ref) ∈ [0, 1): a stuck strut is φ → 1
                phi_old, phi_new = fric / (fric + C_REF), new_fric / (new_fric + C_REF)
                change = np.maximum(change, np.max(np.abs(phi_new - phi_old), axis=1))
            w = np.where(change > prev, np.maximum(0.5 * w, 0.02), np.minimum(1.25 * w, relax))
            prev = change
            for d_old, d_new in ((valve, new_valve), (gas, new_gas)):
                for k, v in d_new.items():
                    d_old[k] = d_old[k] + w * (v - d_old[k])
            if self.friction_force:
                phi = np.minimum(phi_old + w[:, None] * (phi_new - phi_old), 1.0 - 1e-12)
                fric = C_REF * phi / (1.0 - phi)
            if hyd is not None:
                model = replace(self, hyd=replace(hyd, valve_scale=dict(valve), gas_scale=dict(gas)))
            info.update(iterations=it, converged=change < tol)
            if np.all(change < tol):
                break
        y, P = model._solve_driven(s, fric if self.friction_force else None)
        info.update(valve_scale=valve, gas_scale=gas, strut_damping=fric, max_gas_swing=eps_max,
                    gas_swing_valid=eps_max < EPS_MAX)
        return Response(omega, y, model, info)

    def modes(self, **kw: Any) -> ModalResult:
        """Complex modes: roots of det B(s) = 0 (see `hiscli.model.modes`)."""
        from hiscli.model.modes import solve_modes

        return solve_modes(self, **kw)


@dataclass
class Response:
    """The driven response y (n, 4) per unit left-wheel displacement, with the model it was solved on."""

    omega: np.ndarray
    y: np.ndarray
    model: HalfCar
    info: dict

    @property
    def transmissibility(self) -> Transmissibility:
        return Transmissibility(omega=self.omega, wheel_right=self.y[:, 1], bounce=self.y[:, 2],
                                roll=self.y[:, 3], label=dict(self.model.label), info=self.info)


@dataclass
class Transmissibility:
    """Complex transmissibilities relative to the driven left wheel over ω (rad/s)."""

    omega: np.ndarray
    wheel_right: np.ndarray
    bounce: np.ndarray
    roll: np.ndarray
    label: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)

    CHANNELS = ("wheel_right", "bounce", "roll")

    @property
    def frequency_hz(self) -> np.ndarray:
        from hiscli.units import rad_to_hz

        return rad_to_hz(self.omega)

    def magnitudes(self) -> np.ndarray:
        """(n, 3) |T| for right wheel, bounce, roll."""
        return np.abs(np.column_stack([self.wheel_right, self.bounce, self.roll]))

    def table(self) -> pd.DataFrame:
        """A DataFrame with the contract's columns (magnitudes) plus phases in degrees."""
        import pandas as pd

        df = pd.DataFrame({"frequency_Hz": self.frequency_hz})
        for ch in self.CHANNELS:
            df[ch] = np.abs(getattr(self, ch))
        for ch in self.CHANNELS:
            df[f"{ch}_phase_deg"] = np.degrees(np.angle(getattr(self, ch)))
        return df

    def plot(self, axes: Sequence[Axes] | np.ndarray | None = None, **kw: Any) -> Figure:
        from hiscli.report.figures import plot_transmissibility

        return plot_transmissibility([self], axes=axes, **kw)
