r"""Hydraulic two-ports over a Laplace axis, and the circuit impedance matrix.

Convention (his-physics.md §1).  The state at a port is x = [p, q], with q positive from port A to
port B, and an element maps x_B = T(s) x_A.  Passive reciprocal elements have det T = 1.  A chain
A→B cascades as T = T_n ··· T_1; here `a ** b` means "a, then b downstream" (as in scikit-rf).

Elements come from a `Medium`: a fluid bound to a Laplace axis s (complex array, s = jω on the
frequency axis).  Every T is an array of shape (n, 2, 2), so everything is vectorised over s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import special


def _mul2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a @ b for stacks of 2×2 matrices, written out (much faster than a batched matmul)."""
    shape = a.shape if a.shape == b.shape else np.broadcast_shapes(a.shape, b.shape)
    out = np.empty(shape, dtype=a.dtype if a.dtype == b.dtype else np.result_type(a, b))
    a00, a01, a10, a11 = a[..., 0, 0], a[..., 0, 1], a[..., 1, 0], a[..., 1, 1]
    b00, b01, b10, b11 = b[..., 0, 0], b[..., 0, 1], b[..., 1, 0], b[..., 1, 1]
    out[..., 0, 0] = a00 * b00 + a01 * b10
    out[..., 0, 1] = a00 * b01 + a01 * b11
    out[..., 1, 0] = a10 * b00 + a11 * b10
    out[..., 1, 1] = a10 * b01 + a11 * b11
    return out


@dataclass(frozen=True)
class TwoPort:
    """A transmission matrix T(s) of shape (n, 2, 2): x_B = T x_A, x = [p, q]."""

    T: np.ndarray
    name: str = ""

    def __pow__(self, other: TwoPort) -> TwoPort:
        """Cascade: `self` (upstream) then `other` (downstream): T = T_other · T_self."""
        if not isinstance(other, TwoPort):
            return NotImplemented
        if other.T.shape != self.T.shape:
            raise ValueError(f"cannot cascade {self.name or 'two-port'} {self.T.shape} with {other.T.shape}")
        return TwoPort(_mul2(other.T, self.T), f"{self.name}**{other.name}".strip("*"))

    @property
    def det(self) -> np.ndarray:
        T = self.T
        return T[:, 0, 0] * T[:, 1, 1] - T[:, 0, 1] * T[:, 1, 0]

    @property
    def inv(self) -> TwoPort:
        """Inverse transfer: x_A = T⁻¹ x_B (same flow direction)."""
        T = self.T
        out = np.empty_like(T)
        out[:, 0, 0], out[:, 1, 1] = T[:, 1, 1], T[:, 0, 0]
        out[:, 0, 1], out[:, 1, 0] = -T[:, 0, 1], -T[:, 1, 0]
        return TwoPort(out / self.det[:, None, None], f"inv({self.name})")

    @property
    def reversed(self) -> TwoPort:
        """The same element seen from the other end: T_rev = P T⁻¹ P, P = diag(1, −1),
        i.e. [[T22, T12], [T21, T11]] / det T."""
        T = self.T
        out = np.empty_like(T)
        out[:, 0, 0], out[:, 1, 1] = T[:, 1, 1], T[:, 0, 0]
        out[:, 0, 1], out[:, 1, 0] = T[:, 0, 1], T[:, 1, 0]
        return TwoPort(out / self.det[:, None, None], f"rev({self.name})")

    def input_impedance(self, z_load: np.ndarray | None) -> np.ndarray:
        """Z_in = p_A/q_A with p_B = Z_L q_B at port B; Z_L = None is a closed end (q_B = 0).

        Z_in = (Z_L T22 − T12)/(T11 − Z_L T21); closed end: −T22/T21.
        """
        T = self.T
        if z_load is None:
            return -T[:, 1, 1] / T[:, 1, 0]
        return (z_load * T[:, 1, 1] - T[:, 0, 1]) / (T[:, 0, 0] - z_load * T[:, 1, 0])

    @staticmethod
    def identity(n: int) -> TwoPort:
        return TwoPort(np.broadcast_to(np.eye(2, dtype=complex), (n, 2, 2)).copy(), "I")


def series(z: np.ndarray, name: str = "series") -> TwoPort:
    """Series impedance z: p_B = p_A − z q_A, q_B = q_A."""
    z = np.asarray(z, dtype=complex)
    T = np.zeros(z.shape + (2, 2), dtype=complex)
    T[..., 0, 0] = T[..., 1, 1] = 1.0
    T[..., 0, 1] = -z
    return TwoPort(T, name)


def shunt(y: np.ndarray, name: str = "shunt") -> TwoPort:
    """Shunt admittance y to a node: p_B = p_A, q_B = q_A − y p_A."""
    y = np.asarray(y, dtype=complex)
    T = np.zeros(y.shape + (2, 2), dtype=complex)
    T[..., 0, 0] = T[..., 1, 1] = 1.0
    T[..., 1, 0] = -y
    return TwoPort(T, name)


def transmission_line(gamma: np.ndarray, zc: np.ndarray, name: str = "line") -> TwoPort:
    """Uniform line of propagation operator Γ = l√(Z'Y') and characteristic impedance Z_c = √(Z'/Y').

    T = [[cosh Γ, −Z_c sinh Γ], [−sinh Γ / Z_c, cosh Γ]]   (det T = 1)
    """
    ch, sh = np.cosh(gamma), np.sinh(gamma)
    T = np.empty(gamma.shape + (2, 2), dtype=complex)
    T[..., 0, 0] = T[..., 1, 1] = ch
    T[..., 0, 1] = -zc * sh
    T[..., 1, 0] = -sh / zc
    return TwoPort(T, name)


def bessel_friction_factor(s: np.ndarray, radius: float, nu: float) -> np.ndarray:
    r"""Laminar frequency-dependent friction factor N(s) of a rigid circular pipe.

    N(s) = −J0(κ)/J2(κ) = [1 − 2 J1(κ)/(κ J0(κ))]⁻¹,  κ = j r √(s/ν).

    The ratio is taken of exponentially scaled Bessel functions (`scipy.special.jve`), so it stays
    finite at high Womersley numbers r√(ω/ν) where J0 and J2 themselves overflow.
    Limits: N → 8ν/(r² s) as s → 0 (Poiseuille), N → 1 as |s| → ∞ (pure inertance).
    """
    kappa = 1j * radius * np.sqrt(np.asarray(s, dtype=complex) / nu)
    return -special.jve(0, kappa) / special.jve(2, kappa)


@dataclass(frozen=True)
class FluidProps:
    density: float
    viscosity: float
    bulk_modulus: float

    @property
    def nu(self) -> float:
        return self.viscosity / self.density


@dataclass(frozen=True)
class Medium:
    """A fluid on a Laplace axis: the factory of hydraulic elements (like scikit-rf's Media)."""

    fluid: FluidProps
    s: np.ndarray

    @classmethod
    def on_omega(cls, fluid: FluidProps, omega: np.ndarray) -> Medium:
        """Medium on the frequency axis s = jω (ω in rad/s)."""
        return cls(fluid, 1j * np.asarray(omega, dtype=float))

    @property
    def n(self) -> int:
        return self.s.shape[0]

    # --- lines -------------------------------------------------------------------------------
    def line(self, bore: float, length: float, model: str = "distributed",
             bulk_modulus: float | None = None, segments: int = 1, name: str = "line",
             friction: str | None = None) -> TwoPort:
        r"""A circular line of the given bore and length.

        Series impedance per metre Z'(s) and shunt admittance per metre Y'(s) = sA/β_e, with
        laminar friction either frequency dependent (Bessel), Z' = (ρ s/A) N(s), or linear,
        Z' = R' + sρ/A with R' = 128μ/(πd⁴) (his-physics.md §1.1).  Models:

        - ``distributed``: the exact uniform line with Bessel friction (cosh/sinh of Γ = l√(Z'Y'));
        - ``linear_friction``: the exact uniform line with linear friction;
        - ``lumped``: `segments` π-sections (shunt C/2, series Z' l/N, shunt C/2) with Bessel friction,
          i.e. R(ω) and L(ω) of the laminar line lumped; valid for f ≪ c/(4l);
        - ``rl``: incompressible series R + sL with R = R'l, L = ρl/A (the rig-of-record model).

        `friction` ("bessel" | "linear") overrides the friction law of the model.
        """
        beta = self.fluid.bulk_modulus if bulk_modulus is None else bulk_modulus
        rho, mu = self.fluid.density, self.fluid.viscosity
        r = bore / 2.0
        area = np.pi * r * r
        s = self.s
        if model not in ("distributed", "linear_friction", "lumped", "rl"):
            raise ValueError(f"unknown line model {model!r}")
        if friction is None:
            friction = "linear" if model in ("linear_friction", "rl") else "bessel"
        if friction == "bessel":
            zp = rho * s / area * bessel_friction_factor(s, r, self.fluid.nu)
        else:
            zp = 8.0 * mu / (np.pi * r**4) + s * rho / area  # R' = 128 μ/(π d⁴)
        yp = s * area / beta
        if model in ("distributed", "linear_friction"):
            gamma = length * np.sqrt(zp * yp)
            zc = zp * length / gamma
            return transmission_line(gamma, zc, name)
        seg_len = length / segments
        z = series(zp * seg_len)
        if model == "lumped":
            half = shunt(yp * seg_len / 2.0)
            section = half ** z ** half
        else:
            section = z
        out = section
        for _ in range(segments - 1):
            out = out ** section
        return TwoPort(out.T, name)

    # --- lumped elements -----------------------------------------------------------------------
    def valve(self, loss_coefficient: float | np.ndarray, name: str = "valve") -> TwoPort:
        """Linear damper valve, Δp = k_v q: T = [[1, −k_v], [0, 1]] (Eq. 7).

        k_v may be an array over the axis (an equivalent linear coefficient per frequency)."""
        k = np.broadcast_to(np.asarray(loss_coefficient, dtype=complex), (self.n,))
        return series(k, name)

    def chamber(self, volume: float, bulk_modulus: float | None = None, name: str = "chamber") -> TwoPort:
        """Cylinder-chamber compressibility, a shunt capacitance C = V/β: T = [[1, 0], [−sC, 1]]."""
        beta = self.fluid.bulk_modulus if bulk_modulus is None else bulk_modulus
        return shunt(self.s * volume / beta, name)

    def junction(self, branch_impedance: np.ndarray, name: str = "junction") -> TwoPort:
        """Three-way junction whose third port sees Z_in: T = [[1, 0], [−1/Z_in, 1]]."""
        return shunt(1.0 / branch_impedance, name)


def accumulator_impedance(s: np.ndarray, mean_volume: float, mean_pressure_abs: float,
                          polytropic_index: complex | np.ndarray, valve_loss: float = 0.0) -> np.ndarray:
    r"""Gas-charged accumulator seen from its port, linearised about the mean state.

    Z_a = k_v,acc + n p_m / (s V_m)   (p_m absolute; C_a = V_m/(n p_m)).
    `polytropic_index` may be complex and frequency dependent (thermal effects).
    """
    return valve_loss + polytropic_index * mean_pressure_abs / (s * mean_volume)


def circuit_impedance(transfer: TwoPort) -> np.ndarray:
    r"""The 2×2 impedance matrix of a circuit from its end-to-end transfer T (chamber a → chamber b).

    With q_a, q_b the flows out of chambers a and b into the circuit,
    [p_a; p_b] = Z [q_a; q_b],  Z = −(1/T21) [[T22, 1], [det T, T11]];
    Z is symmetric when det T = 1 (reciprocity).
    """
    T = transfer.T
    t21 = T[:, 1, 0]
    Z = np.empty_like(T)
    Z[:, 0, 0] = -T[:, 1, 1] / t21
    Z[:, 0, 1] = -1.0 / t21
    Z[:, 1, 0] = -transfer.det / t21
    Z[:, 1, 1] = -T[:, 0, 0] / t21
    return Z
