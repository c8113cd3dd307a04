r"""The half-car + HIS in the frequency domain (the paper's Eqs. 1–5): a preset of the general model.

    B(s) Y(s) = F̄(s) ξ(s),   B(s) = s² M + s (C + C'(s)) + K,   C'(s) = −D1 A Z(s) A D2.

The cylinders act on their compressions c = E y (E = [[1, 0, −1, −b], [0, 1, −1, b]]); the chamber
flows are q = A S ċ with S mapping compressions to chambers 1–4 (annulus −, bore +).  The hydraulic
dynamic stiffness on c is K_c(s) = s Sᵀ A Z(s) A S, so D2 = S E and C'(s) = Eᵀ Sᵀ A Z A S E.

`HalfCar` holds the setup (`mech`, the two-circuit `hyd`, the effects' `elements`) and computes nothing of
its own: `HalfCar.vehicle` is the same half-car as a `hiscli.model.vehicle.Vehicle` (two stations at
y = ±b, chambers 1–4, circuits A and B on the arrangement's chambers), and B(s), the transmissibilities,
the circuit pressures and the describing-function response are that model's
(`hiscli.model.vehicle_effects`: the effects' hooks per strut and per circuit — series mounts with their
mass, chamber admittances, the valves', struts' and gas law's describing functions), read in the order
y = [y_wl, y_wr, y_v, θ] (`ORDER`).  The effects' `mechanics` and `hydraulics` hooks act on `mech` and
`hyd` before (`hiscli.model.build`).

The rig drives the left wheel by displacement, so its transmissibilities solve the remaining three
rows with y_wl prescribed: Y_r = −B_rr⁻¹ B_r,wl U.  Each circuit's pressure follows from the same
response (`Response.pressures`): the junction (accumulator port) pressure (gauge, dynamic part, Pa per m
of left-wheel displacement).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property, lru_cache, partial
from typing import TYPE_CHECKING, Any

import numpy as np

from hiscli.config.setup import S_CHAMBERS
from hiscli.frf import FRF
from hiscli.model.hydraulics import FluidProps
from hiscli.model.mechanics import Mechanics
from hiscli.model.system import HydraulicSystem

if TYPE_CHECKING:
    from collections.abc import Callable

    from hiscli.effects.base import FDElement
    from hiscli.model.modes import ModalResult
    from hiscli.model.vehicle import Vehicle


ORDER = (2, 3, 0, 1)  # y = [y_wl, y_wr, y_v, θ] in the Vehicle's dof (bounce, roll, wheel_left, wheel_right)
BACK = list(np.argsort(ORDER))  # the Vehicle's dof in y
CHAMBERS = ("left.annulus", "left.bore", "right.annulus", "right.bore")  # chambers 1–4


@dataclass(frozen=True)
class HalfCar:
    """The linear frequency-domain model of one rig setup: a preset of the general model (`vehicle`)."""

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
        from hiscli.model.vehicle_effects import series_mount

        mount = series_mount(self._hooks("strut_mount"))
        return None if mount is None else mount(s)

    @property
    def mount_mass(self) -> float:
        """kg at each node between a mount and its rod (the mount hardware; 0: massless)."""
        return float(sum(e.mount_mass for e in self.elements if e.mount_mass is not None))

    def chamber_admittance(self, s: np.ndarray) -> np.ndarray | None:
        """Y(s) (n, 4, 4) of the effects' flows between/out of chambers (None: none)."""
        ys = [f(s, self.hyd) for f in self._hooks("chamber_admittance")]
        return sum(ys) if ys else None

    # --- the general model ---------------------------------------------------------------------
    @cached_property
    def vehicle(self) -> Vehicle:
        """This half-car as a `Vehicle`: stations left and right at y = ±b, chambers 1–4, circuits A and B
        on the arrangement's chambers, the effects' hooks per strut and per circuit.  Its dof are
        (bounce, roll, wheel_left, wheel_right) (`ORDER`).  A stack of draws (`hiscli.study.stack`, M, C, K
        along the axis) keeps its mechanics in `mech`: the Vehicle then holds the struts only."""
        return _as_vehicle(self)

    def chamber_impedance(self, s: np.ndarray) -> np.ndarray:
        """Z'(s) (n, 4, 4): chamber pressures from piston outflows, with the chamber admittances."""
        from hiscli.model.vehicle_effects import chamber_impedance

        return chamber_impedance(self.vehicle, np.asarray(s, dtype=complex).reshape(-1))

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
        from hiscli.model.vehicle_effects import congruence

        G = self.A @ self.D2
        return congruence(self.chamber_impedance(s), G)

    def strut_stiffness(self, s: np.ndarray) -> np.ndarray:
        """K_c(s) = s Sᵀ A Z(s) A S (n, 2, 2): the cylinders' dynamic stiffness on their compressions."""
        from hiscli.model.vehicle_effects import congruence

        s = np.asarray(s, dtype=complex).reshape(-1)
        if self.hyd is None:
            return np.zeros(s.shape + (2, 2), dtype=complex)
        return s[:, None, None] * congruence(self.chamber_impedance(s), self.vehicle.S)

    def dynamic_stiffness(self, s: np.ndarray, strut_damping: np.ndarray | None = None) -> np.ndarray:
        """B(s) = s² M + s C + K + (hydraulic struts, through the top mounts if any), (n, 4, 4).

        `strut_damping` (n, 2) adds per-frequency viscous coefficients across each strut (the
        describing function of dry friction)."""
        return self._assemble(s, strut_damping)[0]

    def _assemble(self, s: np.ndarray, strut_damping: np.ndarray | None = None):
        """B(s) and the map P(s) (n, 2, 4) from y to the cylinder compressions: the mechanics of `mech` and
        the general model's (`Vehicle.assemble` in y's order; a stack's mechanics from `mech`)."""
        s = np.asarray(s, dtype=complex).reshape(-1)
        m = self.mech
        if m.M.ndim == 2:
            return self.vehicle.assemble(s, strut_damping, ORDER)
        H, P = self.vehicle.assemble(s, strut_damping, ORDER, mechanics=False)
        return s[:, None, None] ** 2 * m.M + s[:, None, None] * m.C + m.K + H, P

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

    def _solve_driven(self, s: np.ndarray):
        B, P = self._assemble(s)
        Yr = np.linalg.solve(B[:, 1:, 1:], -B[:, 1:, 0:1])[:, :, 0]
        return np.column_stack([np.ones(s.shape[0], dtype=complex), Yr]), P

    def response(self, omega: np.ndarray, amplitude: float | None = None, tol: float = 1e-6,
                 max_iter: int = 400, relax: float = 0.5, start: dict | None = None) -> Response:
        r"""The driven response (the left wheel by displacement), with the describing functions iterated to
        a fixed point: the general model's (`hiscli.model.vehicle_effects.response`, its docstring), the
        gas law's per circuit, the valves' per branch ('A.left', …) and the struts' per side.  `start`
        (the `info` of a response of a nearby model on the same axis) warm-starts the iteration."""
        from hiscli.model.vehicle_effects import response

        omega = np.asarray(omega, dtype=float).reshape(-1)
        v = self.vehicle
        if amplitude is None or self.hyd is None and not self.has_strut_df:
            y, P = self._solve_driven(1j * omega)
            info = {"iterations": 0, "converged": np.ones(omega.shape, bool), "amplitude_m": amplitude}
            return Response(omega, y, self, info, P, v)
        y, model, info, P = response(v, omega, v.wheel_index("left"), amplitude, tol, max_iter, relax, start)
        return Response(omega, y[:, list(ORDER)], self, info, P[:, :, list(ORDER)], model)

    def modes(self, **kw: Any) -> ModalResult:
        """Complex modes: roots of det B(s) = 0 (see `hiscli.model.modes`)."""
        from hiscli.model.modes import solve_modes

        return solve_modes(self, **kw)


def _admittance(car: HalfCar, s: np.ndarray, v: Vehicle) -> np.ndarray | None:
    """The half-car's chamber admittances as the Vehicle's hook Y(s, v) (chambers 1–4 are the Vehicle's)."""
    return car.chamber_admittance(s)


def _as_vehicle(car: HalfCar) -> Vehicle:
    """`HalfCar.vehicle` (its docstring)."""
    from hiscli.model.vehicle import CircuitModel, Vehicle

    m, h = car.mech, car.hyd
    b = m.half_track
    kt, ct = np.asarray(m.tyre_stiffness, float), np.asarray(m.tyre_damping, float)
    if m.M.ndim == 2:  # the rates back from the matrices: K = Σ k e eᵀ, so K_ii = k_s,i + k_t,i at each wheel
        body, inertia = m.M[2, 2], m.M[3, 3]
        ks, cs = np.diagonal(m.K)[:2] - kt, np.diagonal(m.C)[:2] - ct
        mu = np.diagonal(m.M)[:2]
    else:  # a stack's mechanics stay in `mech`
        body, inertia, mu, ks, cs = 0.0, 0.0, np.zeros(2), np.zeros(2), np.zeros(2)
    hyd: dict = {}
    if h is not None:
        circuits = tuple(CircuitModel(name, h.chambers(name), h.circuits[name], h.accumulator_of(name),
                                      branch_names=("left", "right")) for name in ("A", "B"))
        mounted = bool(car._hooks("strut_mount"))
        hyd = dict(chambers=CHAMBERS, chamber_station=np.array([0, 0, 1, 1]),
                   chamber_sign=np.array([-1.0, 1.0, -1.0, 1.0]), chamber_area=np.asarray(h.areas, float),
                   chamber_volume=np.asarray(h.chamber_volumes, float), circuits=circuits,
                   line_model=h.line_model, segments=h.segments, line_friction=h.line_friction,
                   strut_mount=(car.mount_stiffness,) * 2 if mounted else (),
                   mount_mass=np.full(2, car.mount_mass),
                   chamber_admittance=partial(_admittance, car) if car._hooks("chamber_admittance") else None,
                   valve_scale=dict(h.valve_scale), gas_scale=dict(h.gas_scale))
    fluid = h.fluid if h is not None else FluidProps(0.0, 0.0, 1.0)
    v = Vehicle(name="half-car", stations=("left", "right"), x=np.zeros(2), y=np.array([b, -b]),
                body_mass=body, roll_inertia=inertia, pitch_inertia=None, unsprung_mass=mu,
                tyre_stiffness=kt, tyre_damping=ct, spring_stiffness=ks, spring_damping=cs, fluid=fluid,
                valve_df=tuple(car._hooks("valve_df")), strut_df=tuple(car._hooks("strut_df")), **hyd)
    if m.M.ndim == 2:  # its matrices are the half-car's (equal to rounding to its own Σ k e eᵀ)
        ix = np.ix_(BACK, BACK)
        v.__dict__.update(M=m.M[ix], C=m.C[ix], K=m.K[ix])
    geometry = _geometry(b, np.asarray(v.chamber_area, float).tobytes())
    if not geometry:  # the first half-car of this track and these areas: its geometry, for the next ones
        geometry.update({k: getattr(v, k) for k in GEOMETRY})
        for x in geometry.values():
            if isinstance(x, np.ndarray):
                x.setflags(write=False)
    v.__dict__.update(geometry)
    return v


GEOMETRY = ("dof", "P", "W", "E", "S", "G")  # the Vehicle's, alike for every half-car of one track and areas


@lru_cache(maxsize=64)
def _geometry(half_track: float, areas: bytes) -> dict:
    """The half-car Vehicle's geometry (`GEOMETRY`) for one half track and chamber areas (filled once)."""
    return {}


@dataclass
class Response:
    """The driven response y (n, 4) per unit left-wheel displacement, with the half-car it was solved on,
    the map P (n, 2, 4) from y to the cylinder compressions and the general model at the describing
    functions (`vehicle`)."""

    omega: np.ndarray
    y: np.ndarray
    model: HalfCar
    info: dict
    P: np.ndarray | None = None
    vehicle: Vehicle | None = None

    def pressures(self) -> dict[str, np.ndarray]:
        r"""Each circuit's junction pressure per unit left-wheel displacement (Pa/m, complex, over ω).

        The pressure at the circuit's three-way junction, the accumulator's port: gauge, its dynamic part
        (the perturbation about the mean p_m), from the response y through the general model's circuits
        (`hiscli.model.vehicle_effects.junction_pressures`: chamber outflows q = S s c less what the
        chamber admittances take, then p_J = Σ_l (det_l/a_l) q_l / Y, = Z_acc q_acc).  Empty without
        hydraulics."""
        from hiscli.model.vehicle_effects import junction_pressures

        if self.model.hyd is None:
            return {}
        v = self.vehicle if self.vehicle is not None else self.model.vehicle
        return junction_pressures(v, self.omega, self.y[:, BACK], self.P[:, :, BACK])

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
