"""The reduced Lur'e system of the virtual rig (`RigSystem`): Ẋ = A x + B_u u + F φ(J x + J_u u + j0), its
right-hand side for a batch of runs, its observed accelerations and pressures, and its linearisation.  It is
assembled by `hiscli.rig.assembly.build_system`; the equations are in `hiscli.rig.equations`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from hiscli.rig.physical import RigOptions, Setup

if TYPE_CHECKING:
    from collections.abc import Callable

_STATE_SCALE = {"pos": 1e-3, "vel": 1e-2, "P": 1e4, "Q": 1e-4, "gas_temp": 1e-2, "Qb": 1e-6, "Ub": 1e-8}

@dataclass
class RigSystem:
    """Ẋ = A x + B_u u + F φ(J x + J_u u + j0) (+ per-batch mount damping, + pulse forcing).

    x: (batch, n) states named `state_names`; u: (batch, 3 n_p) = [positions, velocities, accelerations] of
    the prescribed coordinates.  `blocks` evaluate φ from a: each is (fn, arg slice, phi slice).
    """

    setup: Setup
    options: RigOptions
    state_names: list[str]
    prescribed: list[str]
    A: np.ndarray
    Bu: np.ndarray
    F: np.ndarray
    J: np.ndarray
    Ju: np.ndarray
    j0: np.ndarray
    blocks: list
    A1: np.ndarray  # per-run mount damping: Ẋ += c_b (A1 x + B1 u)
    B1: np.ndarray
    force_map: np.ndarray  # (n, 4): generalised forces on y -> Ẋ
    out_x: np.ndarray  # (n, 4) maps Ẋ to ÿ = [ÿ_wl, ÿ_wr, ÿ_v, θ̈]
    out_u: np.ndarray  # (3 n_p, 4) maps u to the prescribed accelerations
    gas_args: slice | None  # where w = V/V_m sits in a (for the observed gas pressure)
    inflow: tuple[np.ndarray, np.ndarray] | None = None  # (2, n), (2, 3 n_p): each accumulator's net inflow
    mount_damping: float = 0.0  # N s/m per strut in A (k η/ω_ref included when ω_ref is fixed)
    info: dict = field(default_factory=dict)

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def phi(self, a: np.ndarray) -> np.ndarray:
        out = np.empty(a.shape[:-1] + (self.F.shape[1],))
        for fn, sa, sp in self.blocks:
            out[..., sp] = fn(a[..., sa])
        return out

    def make_rhs(self, drive: Callable[[float], np.ndarray | None] | None = None,
                 pulses: Callable[[float], np.ndarray] | None = None,
                 mount_damping_extra: np.ndarray | None = None) -> Callable[[float, np.ndarray], np.ndarray]:
        """f(t, x) -> Ẋ for a batch, with optional `drive(t) -> u`, `pulses(t) -> (batch, 4)` forces.

        `mount_damping_extra` (batch,) adds c_b per run (a loss factor at each run's own frequency).
        """
        AT, BuT, FT, JT, JuT = (m.T.copy() for m in (self.A, self.Bu, self.F, self.J, self.Ju))
        j0, GT, phi = self.j0, self.force_map.T.copy(), self.phi
        has_nl = self.F.shape[1] > 0
        if mount_damping_extra is not None:  # per-run matrices (batch, n, n)
            cb = np.asarray(mount_damping_extra, dtype=float)[:, None, None]
            AT, BuT = AT[None] + cb * self.A1.T[None], BuT[None] + cb * self.B1.T[None]

        def mat(x, M):
            return np.matmul(x[:, None, :], M)[:, 0, :] if M.ndim == 3 else x @ M

        def f(t: float, x: np.ndarray) -> np.ndarray:
            dx = mat(x, AT)
            u = drive(t) if drive is not None else None
            if u is not None:
                dx += mat(u, BuT)
            if has_nl:
                a = x @ JT + j0
                if u is not None:
                    a += u @ JuT
                dx += phi(a) @ FT
            if pulses is not None:
                dx += pulses(t) @ GT
            return dx

        return f

    def accelerations(self, dx: np.ndarray, u: np.ndarray | None) -> np.ndarray:
        """ÿ = [ÿ_wl, ÿ_wr, ÿ_v, θ̈] (batch, 4) from Ẋ and the prescribed accelerations."""
        acc = dx @ self.out_x
        if u is not None:
            acc += u @ self.out_u
        return acc

    def gas_pressure(self, x: np.ndarray, u: np.ndarray | None) -> np.ndarray | None:
        """Gas pressure perturbation p_gas − p_m per circuit (batch, 2), or None without hydraulics."""
        if self.gas_args is None:
            return None
        a = x @ self.J[self.gas_args].T + self.j0[self.gas_args]
        if u is not None:
            a += u @ self.Ju[self.gas_args].T
        w = a[:, :2]
        setup = self.setup
        if setup.thermal_time_constant is None:
            return setup.mean_pressure_abs * (w ** (-setup.polytropic_index) - 1.0)
        return setup.mean_pressure_abs * ((1.0 + a[:, 2:4]) / w - 1.0)

    def circuit_pressure(self, x: np.ndarray, u: np.ndarray | None) -> np.ndarray | None:
        """Each circuit's junction (accumulator port) pressure perturbation (batch, 2), or None without
        hydraulics: Δp_J,c = p_gas,c − p_m + k_v,acc ṅ_c, ṅ_c the net inflow into circuit c's accumulator."""
        gas = self.gas_pressure(x, u)
        if gas is None or not self.setup.accumulator_valve_loss:
            return gas
        n_dot = x @ self.inflow[0].T
        if u is not None:
            n_dot += u @ self.inflow[1].T
        return gas + self.setup.accumulator_valve_loss * n_dot

    def jacobian(self, mount_damping_extra: float = 0.0) -> np.ndarray:
        """∂Ẋ/∂x at equilibrium (u = 0), by central differences over a batch of perturbed states."""
        n = self.n_states
        scale = np.array([_STATE_SCALE[name.split(":")[0]] for name in self.state_names])
        eps = 1e-6 * scale
        f = self.make_rhs(mount_damping_extra=np.full(2 * n, mount_damping_extra)
                          if mount_damping_extra else None)
        X = np.vstack([np.diag(eps), -np.diag(eps)])
        d = f(0.0, X)
        return ((d[:n] - d[n:]) / (2.0 * eps[:, None])).T

    def max_stable_rate(self, mount_damping_extra: float = 0.0) -> float:
        """Spectral radius of the linearisation, max |λ| (1/s): sets the explicit step."""
        return float(np.max(np.abs(np.linalg.eigvals(self.jacobian(mount_damping_extra)))))

