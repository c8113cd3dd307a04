r"""The integrated half-car + HIS in the frequency domain (the paper's Eqs. 1–5).

    B(s) Y(s) = F̄(s) ξ(s),   B(s) = s² M + s (C + C'(s)) + K,   C'(s) = −D1 A Z(s) A D2.

The cylinders act on their compressions c = E y (E = [[1, 0, −1, −b], [0, 1, −1, b]]); the chamber
flows are q = A S ċ with S mapping compressions to chambers 1–4 (annulus −, bore +).  The hydraulic
dynamic stiffness on c is K_c(s) = s Sᵀ A Z(s) A S, so D2 = S E and C'(s) = Eᵀ Sᵀ A Z A S E.

Effects (hiscli.effects) enter through the elements' hook points (hiscli.effects.base.FDElement):
- a series strut mount puts a node between each rod and the body (massless, or the mount hardware's mass
  m: Λ_zz gains s² m); the node is condensed out at every frequency: Λ_red = Λ_yy − Λ_yz Λ_zz⁻¹ Λ_zy;
- a mechanics hook changes M, C, K (damping in the springs);
- a chamber admittance Y(s) (flows f = Y p leaving the chambers besides the circuits, p = Z (q − f))
  replaces the chamber impedance by Z' = (I + Z Y)⁻¹ Z;
- describing functions of the cylinder valves (k_v multipliers) and of the struts (equivalent viscous
  dampers) are iterated to a fixed point with the gas law's (`response`).

The rig drives the left wheel by displacement, so its transmissibilities solve the remaining three
rows with y_wl prescribed: Y_r = −B_rr⁻¹ B_r,wl U.  Each circuit's pressure follows from the same
response through the hydraulic impedances (`Response.pressures`): the junction (accumulator port)
pressure p_J = [T_a]₀ [p_a; q_a] (gauge, dynamic part, Pa per m of left-wheel displacement).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from hiscli.config.setup import S_CHAMBERS
from hiscli.frf import FRF
from hiscli.model.mechanics import Mechanics
from hiscli.model.system import HydraulicSystem

if TYPE_CHECKING:
    from collections.abc import Callable

    from hiscli.effects.base import FDElement
    from hiscli.model.modes import ModalResult


def congruence(X: np.ndarray, P: np.ndarray, Q: np.ndarray | None = None) -> np.ndarray:
    """Pᵀ X Q for a stack X (n, k, k) and constant P (k, i), Q (k, j), as two BLAS products."""
    Q = P if Q is None else Q
    n, k, _ = X.shape
    XQ = (X.reshape(n * k, k) @ Q).reshape(n, k, Q.shape[1])  # X Q
    return (np.swapaxes(XQ, 1, 2).reshape(-1, k) @ P).reshape(n, Q.shape[1], P.shape[1]).swapaxes(1, 2)


C_REF = 1e3  # N s/m: the scale on which friction's equivalent damping is compared while iterating



@dataclass(frozen=True)
class HalfCar:
    """The linear frequency-domain model of one rig setup."""

    mech: Mechanics
    hyd: HydraulicSystem | None
    elements: tuple[FDElement, ...] = ()  # the effects' frequency-domain elements
    label: dict = field(default_factory=dict)

    # --- the effects' hooks ------------------------------------------------------------------
    def _hooks(self, kind: str) -> list:
        return [getattr(e, kind) for e in self.elements if getattr(e, kind) is not None]

    @property
    def has_valve_df(self) -> bool:
        return bool(self._hooks("valve_df"))

    @property
    def has_strut_df(self) -> bool:
        return bool(self._hooks("strut_df"))

    def mount_stiffness(self, s: np.ndarray) -> np.ndarray | None:
        """Dynamic stiffness (n,) of what sits in series between each rod and the body (None: nothing);
        several mounts combine in series."""
        ks = [f(s) for f in self._hooks("strut_mount")]
        if not ks:
            return None
        return ks[0] if len(ks) == 1 else 1.0 / sum(1.0 / k for k in ks)

    @property
    def mount_mass(self) -> float:
        """kg at each node between a mount and its rod (the mount hardware; 0: massless)."""
        return float(sum(e.mount_mass for e in self.elements if e.mount_mass is not None))

    def chamber_admittance(self, s: np.ndarray) -> np.ndarray | None:
        """Y(s) (n, 4, 4) of the effects' flows between/out of chambers (None: none)."""
        ys = [f(s, self.hyd) for f in self._hooks("chamber_admittance")]
        return sum(ys) if ys else None

    def chamber_impedance(self, s: np.ndarray) -> np.ndarray:
        """Z'(s) (n, 4, 4): chamber pressures from piston outflows, with the chamber admittances."""
        Z = self.hyd.impedance(s)
        Y = self.chamber_admittance(s)
        if Y is None:
            return Z
        return np.linalg.solve(np.eye(4) + Z @ Y, Z)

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
        Z = self.chamber_impedance(s)
        return congruence(Z, -(self.D1 @ self.A).T, self.A @ self.D2)

    def strut_stiffness(self, s: np.ndarray) -> np.ndarray:
        """K_c(s) = s Sᵀ A Z(s) A S (n, 2, 2): the cylinders' dynamic stiffness on their compressions."""
        s = np.asarray(s, dtype=complex)
        if self.hyd is None:
            return np.zeros(s.shape + (2, 2), dtype=complex)
        Z = self.chamber_impedance(s)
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
        k_mount = self.mount_stiffness(s)
        if k_mount is None:
            return B + congruence(Kc, E), P
        # extended coordinates: cylinders between wheels and mount nodes z, mounts between z and body
        km = np.broadcast_to(k_mount, s.shape)[:, None, None] * np.eye(2)
        W = E + np.array([[0, 0, 1.0, m.half_track], [0, 0, 1.0, -m.half_track]])  # wheels only
        Bdy = W - E  # body points: y_v ± bθ
        # c = W y − z,   mount deflection = z − Bdy y
        L_yy = congruence(Kc, W) + congruence(km, Bdy)
        eye = np.eye(2)
        L_yz = -congruence(Kc, W, eye) - congruence(km, Bdy, eye)
        L_zz = Kc + km
        if self.mount_mass:  # the mount hardware between rubber and rod: s² m at each node
            L_zz = L_zz + (self.mount_mass * s[:, None, None] ** 2) * eye
        z_of_y = -np.linalg.solve(L_zz, np.swapaxes(L_yz, 1, 2))  # z = z_of_y · y
        red = L_yy + L_yz @ z_of_y
        return B + red, W[None] - z_of_y

    # --- responses ---------------------------------------------------------------------------
    def road_frf(self, omega: np.ndarray) -> np.ndarray:
        """H(jω) = B⁻¹ F̄ (n, 4, 2): displacements per unit road input [ξ_l, ξ_r] (Eq. 5)."""
        s = 1j * np.asarray(omega, dtype=float)
        return np.linalg.solve(self.dynamic_stiffness(s), self.mech.road_forcing(s))

    def transmissibility(self, omega: np.ndarray, amplitude: float | None = None) -> Transmissibility:
        """Right wheel, bounce (m/m) and roll (rad/m) per unit left-wheel displacement, complex, and each
        circuit's junction pressure (Pa/m; `Response.pressures`).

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
        flows through each circuit, strut compressions δ̂ = |E y| X.  They set the describing functions
        (`_describing_functions`: the gas law's, `hiscli.model.describing`, and the effects' `valve_df`
        and `strut_df` hooks), which are updated with relaxation until the largest relative change is
        below `tol` at every frequency.  `start` (the `info` of a response of a nearby model on the same
        axis) warm-starts the iteration.  Once converged, the response returned is the one the last
        targets came from (its describing functions within `tol` of them), not solved again.
        """
        from hiscli.model.describing import EPS_MAX

        omega = np.asarray(omega, dtype=float).reshape(-1)
        s = 1j * omega
        y, P = self._solve_driven(s)
        info = {"iterations": 0, "converged": np.ones(omega.shape, bool), "amplitude_m": amplitude}
        if amplitude is None or self.hyd is None and not self.has_strut_df:
            return Response(omega, y, self, info, P)
        gas, valve, strut = self._describing_functions(omega.size, start)
        dfs = [df for df in (valve, gas, strut) if df.active]
        model = self._with_scales(valve, gas)
        Y = self.chamber_admittance(s) if self.hyd is not None else None
        w = np.full(omega.size, relax)  # per-frequency relaxation, halved where the iteration oscillates
        prev = np.full(omega.size, np.inf)
        for it in range(1, max_iter + 1):
            y, P = model._solve_driven(s, strut.damping)
            step = _Step(self, model, s, omega, y, P, amplitude, Y)
            targets = [df.target(step) for df in dfs]
            change = np.zeros(omega.size)
            for df, new in zip(dfs, targets, strict=True):
                change = np.maximum(change, df.change(new))
            info.update(iterations=it, converged=change < tol)
            if np.all(change < tol):
                break  # y is the response at these describing functions, each within tol of its target
            w = np.where(change > prev, np.maximum(0.5 * w, 0.02), np.minimum(1.25 * w, relax))
            prev = change
            for df, new in zip(dfs, targets, strict=True):
                df.relax(new, w)
            model = self._with_scales(valve, gas)
        else:  # not converged: the response at the last relaxed describing functions
            y, P = model._solve_driven(s, strut.damping)
        info.update(valve_scale=valve.values, gas_scale=gas.values, strut_damping=strut.c,
                    max_gas_swing=gas.eps_max, gas_swing_valid=gas.eps_max < EPS_MAX)
        return Response(omega, y, model, info, P)

    def _describing_functions(self, n: int, start: dict | None):
        """The gas law's (per circuit), the valves' (per branch) and the struts' describing functions, at
        their linear values or warm-started from `start`."""
        hyd = self.hyd is not None
        gas = _GasScales({c: np.ones(n) for c in CIRCUIT_NAMES}, active=hyd)
        valve = _ValveScales({f"{c}.{side}": np.ones(n) for c in CIRCUIT_NAMES for side in SIDES},
                             active=hyd and self.has_valve_df, fns=self._hooks("valve_df"))
        strut = _StrutDamping(np.zeros((n, 2)), active=self.has_strut_df, fns=self._hooks("strut_df"))
        if start is not None and start.get("gas_scale") and len(start["gas_scale"]["A"]) == n:
            # warm start only the elements this model has (a linear valve keeps its scale of 1)
            gas.values = {k: v.copy() for k, v in start["gas_scale"].items()}
            if self.has_valve_df:
                valve.values = {k: v.copy() for k, v in start["valve_scale"].items()}
            if strut.active:
                strut.c = start["strut_damping"].copy()
        return gas, valve, strut

    def _with_scales(self, valve: _ValveScales, gas: _GasScales) -> HalfCar:
        if self.hyd is None:
            return self
        # linear valves carry no scale: their branches are the cached linear ones (`_unit_branch`)
        hyd = replace(self.hyd, valve_scale=dict(valve.values) if valve.active else {},
                      gas_scale=dict(gas.values))
        return replace(self, hyd=hyd)

    def modes(self, **kw: Any) -> ModalResult:
        """Complex modes: roots of det B(s) = 0 (see `hiscli.model.modes`)."""
        from hiscli.model.modes import solve_modes

        return solve_modes(self, **kw)


# --- describing functions iterated by `HalfCar.response` ------------------------------------------------

CIRCUIT_NAMES = ("A", "B")
SIDES = ("left", "right")


@dataclass
class _Step:
    """One iteration's response and the element amplitudes it implies (computed once, when asked)."""

    car: HalfCar  # the model without describing functions (its hydraulics and admittances)
    model: HalfCar  # the model at the current describing functions
    s: np.ndarray
    omega: np.ndarray
    y: np.ndarray
    P: np.ndarray
    amplitude: float
    Y: np.ndarray | None  # the chamber admittances (n, 4, 4), if any
    _flows: dict = field(default_factory=dict)

    def chamber_flows(self) -> np.ndarray:
        """Chamber outflows into the circuits q = A S s ĉ (n, 4), less what the chamber admittances take."""
        hyd, s = self.car.hyd, self.s
        c = np.einsum("nij,nj->ni", self.P, self.y) * self.amplitude  # cylinder compressions (complex, m)
        q = (hyd.areas[None, :] * (c @ S_CHAMBERS.T)) * s[:, None]
        if self.Y is not None:  # what the chamber admittances take leaves the circuits: q − Y p
            p_ch = np.einsum("nij,nj->ni", self.model.chamber_impedance(s), q)
            q = q - np.einsum("nij,nj->ni", self.Y, p_ch)
        return q

    def flows(self, circuit: str) -> dict:
        """`HydraulicSystem.circuit_flows` of one circuit at this step's chamber flows."""
        if circuit not in self._flows:
            if "q" not in self._flows:
                self._flows["q"] = self.chamber_flows()
            q = self._flows["q"]
            a, b = self.car.hyd.chambers(circuit)
            self._flows[circuit] = self.model.hyd.circuit_flows(self.s, circuit, q[:, a], q[:, b])
        return self._flows[circuit]


@dataclass
class _Scales:
    """Multipliers per key over the axis, compared relatively and relaxed key by key."""

    values: dict[str, np.ndarray]
    active: bool = True

    def change(self, new: dict) -> np.ndarray:
        out = np.zeros(next(iter(self.values.values())).shape)
        for k, v in new.items():
            out = np.maximum(out, np.abs(v - self.values[k]) / np.abs(self.values[k]))
        return out

    def relax(self, new: dict, w: np.ndarray) -> None:
        for k, v in new.items():
            self.values[k] = self.values[k] + w * (v - self.values[k])


@dataclass
class _GasScales(_Scales):
    """The gas law's stiffening r(ε) per circuit at the accumulator's volume swing ε = |q_acc/s|/V_m."""

    eps_max: float = 0.0

    def target(self, step: _Step) -> dict:
        from hiscli.model.describing import gas_law_df

        out, self.eps_max = {}, 0.0
        for name in CIRCUIT_NAMES:
            acc = step.car.hyd.accumulator_of(name)
            e = np.abs(step.flows(name)["accumulator"] / step.s) / acc.mean_volume
            self.eps_max = max(self.eps_max, float(e.max()))
            out[name] = gas_law_df(e, acc.polytropic_index)
        return out


@dataclass
class _ValveScales(_Scales):
    """k_eq/k_v per branch: the effects' `valve_df` hooks at each valve's flow amplitude (product of all)."""

    fns: list = field(default_factory=list)

    def target(self, step: _Step) -> dict:
        out = {}
        for name in CIRCUIT_NAMES:
            flows = step.flows(name)
            for side in SIDES:
                dfs = [f(np.abs(flows[f"{side}_valve"])) for f in self.fns]
                out[f"{name}.{side}"] = dfs[0] if len(dfs) == 1 else np.prod(dfs, axis=0)
        return out


@dataclass
class _StrutDamping:
    """Equivalent viscous damping (n, 2) across the struts: the sum of the effects' `strut_df` hooks at the
    strut compression amplitudes |E y| X.  Compared and relaxed as φ = c/(c + c_ref) ∈ [0, 1), so that a
    stuck strut is φ → 1."""

    c: np.ndarray
    active: bool = True
    fns: list = field(default_factory=list)

    @property
    def damping(self) -> np.ndarray | None:
        return self.c if self.active else None

    def target(self, step: _Step) -> np.ndarray:
        delta = np.abs(np.einsum("ij,nj->ni", step.car.E, step.y)) * step.amplitude
        return sum(f(step.omega[:, None], delta) for f in self.fns)

    def change(self, new: np.ndarray) -> np.ndarray:
        return np.max(np.abs(new / (new + C_REF) - self.c / (self.c + C_REF)), axis=1)

    def relax(self, new: np.ndarray, w: np.ndarray) -> None:
        phi_old, phi_new = self.c / (self.c + C_REF), new / (new + C_REF)
        phi = np.minimum(phi_old + w[:, None] * (phi_new - phi_old), 1.0 - 1e-12)
        self.c = C_REF * phi / (1.0 - phi)


@dataclass
class Response:
    """The driven response y (n, 4) per unit left-wheel displacement, with the model it was solved on and
    the map P (n, 2, 4) from y to the cylinder compressions."""

    omega: np.ndarray
    y: np.ndarray
    model: HalfCar
    info: dict
    P: np.ndarray | None = None

    def pressures(self) -> dict[str, np.ndarray]:
        r"""Each circuit's junction pressure per unit left-wheel displacement (Pa/m, complex, over ω).

        The pressure at the circuit's three-way junction, the accumulator's port: gauge, its dynamic part
        (the perturbation about the mean p_m).  From the response y: the cylinder compressions c = P y,
        the chamber outflows q = A S s c less what the chamber admittances take (q − Y p, p = Z′ q), the
        circuit's chamber pressures [p_a; p_b] = Z_c [q_a; q_b], and the left branch's transfer T_a
        (chamber a → junction, valves at their describing functions) walked to the junction,

            p_J = T_a,11 p_a + T_a,12 q_a        ( = Z_acc q_acc, q_acc the junction's net inflow).

        Empty without hydraulics."""
        if self.model.hyd is None:
            return {}
        s = 1j * self.omega
        step = _Step(self.model, self.model, s, self.omega, self.y, self.P, 1.0,
                     self.model.chamber_admittance(s))
        return {c: step.flows(c)["junction_pressure"] for c in CIRCUIT_NAMES}

    @property
    def transmissibility(self) -> Transmissibility:
        """The transmissibilities; the circuit pressures computed when first asked for."""
        return Transmissibility(omega=self.omega, wheel_right=self.y[:, 1], bounce=self.y[:, 2],
                                roll=self.y[:, 3], label=dict(self.model.label), info=self.info,
                                pressures=self.pressures if self.P is not None else None)


@dataclass
class Transmissibility(FRF):
    """The model's FRF (`hiscli.frf.FRF`): complex transmissibilities relative to the driven left wheel
    over ω (rad/s), the model's label and iteration info, and each circuit's junction pressure."""

    omega: np.ndarray
    wheel_right: np.ndarray
    bounce: np.ndarray
    roll: np.ndarray
    label: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    # each circuit's junction pressure, Pa/m (`Response.pressures`): {"A": …, "B": …}, or what gives it
    pressures: dict | Callable[[], dict] | None = field(default=None, repr=False, compare=False)

    def pressure_of(self, name: str) -> np.ndarray | None:
        if callable(self.pressures):
            self.pressures = self.pressures()
        return (self.pressures or {}).get(name.removeprefix("pressure_"))

    def __getstate__(self) -> dict:
        self.pressure_of("pressure_A")  # a pickle holds the values, not the response they come from
        return self.__dict__.copy()

    @property
    def frequency_hz(self) -> np.ndarray:
        from hiscli.units import rad_to_hz

        return rad_to_hz(self.omega)
