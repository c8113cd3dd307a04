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

from dataclasses import dataclass, field

import numpy as np

from hiscli.model.mechanics import Mechanics
from hiscli.model.system import HydraulicSystem


def congruence(X: np.ndarray, P: np.ndarray, Q: np.ndarray | None = None) -> np.ndarray:
    """Pᵀ X Q for a stack X (n, k, k) and constant P (k, i), Q (k, j), as two BLAS products."""
    Q = P if Q is None else Q
    n, k, _ = X.shape
    XQ = (X.reshape(n * k, k) @ Q).reshape(n, k, Q.shape[1])  # X Q
    return (np.swapaxes(XQ, 1, 2).reshape(-1, k) @ P).reshape(n, Q.shape[1], P.shape[1]).swapaxes(1, 2)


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

    def dynamic_stiffness(self, s: np.ndarray) -> np.ndarray:
        """B(s) = s² M + s C + K + (hydraulic struts, through the top mounts if any), (n, 4, 4)."""
        s = np.asarray(s, dtype=complex).reshape(-1)
        m = self.mech
        B = s[:, None, None] ** 2 * m.M + s[:, None, None] * m.C + m.K
        if self.hyd is None:
            return B
        Kc = self.strut_stiffness(s)
        E = self.E
        if self.top_mount is None:
            return B + congruence(Kc, E)
        # extended coordinates: cylinders between wheels and mount nodes z, mounts between z and body
        km = self.top_mount.dynamic_stiffness(s)[:, None, None] * np.eye(2)
        W = E + np.array([[0, 0, 1.0, m.half_track], [0, 0, 1.0, -m.half_track]])  # wheels only
        Bdy = W - E  # body points: y_v ± bθ
        # c = W y − z,   mount deflection = z − Bdy y
        L_yy = congruence(Kc, W) + congruence(km, Bdy)
        eye = np.eye(2)
        L_yz = -congruence(Kc, W, eye) - congruence(km, Bdy, eye)
        L_zz = Kc + km
        red = L_yy - L_yz @ np.linalg.solve(L_zz, np.swapaxes(L_yz, 1, 2))
        return B + red

    # --- responses ---------------------------------------------------------------------------
    def road_frf(self, omega: np.ndarray) -> np.ndarray:
        """H(jω) = B⁻¹ F̄ (n, 4, 2): displacements per unit road input [ξ_l, ξ_r] (Eq. 5)."""
        s = 1j * np.asarray(omega, dtype=float)
        return np.linalg.solve(self.dynamic_stiffness(s), self.mech.road_forcing(s))

    def transmissibility(self, omega: np.ndarray) -> Transmissibility:
        """Right wheel, bounce (m/m) and roll (rad/m) per unit left-wheel displacement, complex."""
        omega = np.asarray(omega, dtype=float).reshape(-1)
        B = self.dynamic_stiffness(1j * omega)
        rhs = -B[:, 1:, 0:1]
        Y = np.linalg.solve(B[:, 1:, 1:], rhs)[:, :, 0]
        return Transmissibility(omega=omega, wheel_right=Y[:, 0], bounce=Y[:, 1], roll=Y[:, 2],
                                label=dict(self.label))

    def modes(self, **kw):
        """Complex modes: roots of det B(s) = 0 (see `hiscli.model.modes`)."""
        from hiscli.model.modes import solve_modes

        return solve_modes(self, **kw)


@dataclass
class Transmissibility:
    """Complex transmissibilities relative to the driven left wheel over ω (rad/s)."""

    omega: np.ndarray
    wheel_right: np.ndarray
    bounce: np.ndarray
    roll: np.ndarray
    label: dict = field(default_factory=dict)

    CHANNELS = ("wheel_right", "bounce", "roll")

    @property
    def frequency_hz(self) -> np.ndarray:
        from hiscli.units import rad_to_hz

        return rad_to_hz(self.omega)

    def magnitudes(self) -> np.ndarray:
        """(n, 3) |T| for right wheel, bounce, roll."""
        return np.abs(np.column_stack([self.wheel_right, self.bounce, self.roll]))

    def table(self):
        """A DataFrame with the contract's columns (magnitudes) plus phases in degrees."""
        import pandas as pd

        df = pd.DataFrame({"frequency_Hz": self.frequency_hz})
        for ch in self.CHANNELS:
            df[ch] = np.abs(getattr(self, ch))
        for ch in self.CHANNELS:
            df[f"{ch}_phase_deg"] = np.degrees(np.angle(getattr(self, ch)))
        return df

    def plot(self, axes=None, **kw):
        from hiscli.report.figures import plot_transmissibility

        return plot_transmissibility([self], axes=axes, **kw)
