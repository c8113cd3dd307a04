r"""The two-circuit HIS: circuits assembled from a config into the 4×4 chamber impedance Z(s).

Each circuit runs chamber (left cylinder) → its branch → three-way junction ← other branch ← chamber
(right cylinder), with the accumulator on the junction's third port.  A branch is an ordered list of
components from its chamber to the junction; each chamber end first sees its own compressibility.

    T_circuit = T_left ** T_junction ** rev(T_right)      (chamber a → chamber b)
    [p_a; p_b] = Z_circuit [q_a; q_b]                       (q out of the chambers)

The circuits' chambers depend on the arrangement (rig of record, chambers 1–4 = indices 0–3):
anti-oppositional A = {1, 4}, B = {2, 3}; anti-synchronous A = {1, 3}, B = {2, 4} (the table:
`hiscli.config.setup.ARRANGEMENTS`; the line and valve specs are its plain data too).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from hiscli.config.setup import ARRANGEMENTS, LineSpec, ValveSpec
from hiscli.model.hydraulics import (
    FluidProps,
    Medium,
    TwoPort,
    _mul2,
    accumulator_impedance,
    circuit_impedance,
)

__all__ = ["ARRANGEMENTS", "AccumulatorSpec", "HydraulicSystem", "LineSpec", "ValveSpec"]


@dataclass(frozen=True)
class AccumulatorSpec:
    gas_volume: float  # V_0 at precharge
    precharge_abs: float
    mean_pressure_abs: float
    polytropic_index: float
    valve_loss: float = 0.0
    index_law: Callable[[np.ndarray], np.ndarray] | None = None  # s -> effective index (heat transfer)

    @property
    def mean_volume(self) -> float:
        """Isothermal charging: V_m = V_0 p_0 / p_m (absolute pressures)."""
        return self.gas_volume * self.precharge_abs / self.mean_pressure_abs

    @property
    def index_at_rest(self) -> float:
        """The quasi-static index n(0): 1 where heat flows within a slow cycle (an index law), else n."""
        if self.index_law is None:
            return self.polytropic_index
        return float(np.real(self.index_law(np.zeros(1, complex)))[0])

    def index(self, s: np.ndarray) -> np.ndarray | float:
        """Effective polytropic index: the constant n, or an effect's law n(s) (heat transfer)."""
        return self.polytropic_index if self.index_law is None else self.index_law(s)

    def impedance(self, s: np.ndarray, gas_scale: np.ndarray | float = 1.0) -> np.ndarray:
        """Port impedance; `gas_scale` multiplies the gas stiffness (a describing function)."""
        return accumulator_impedance(s, self.mean_volume, self.mean_pressure_abs,
                                     self.index(s) * gas_scale, self.valve_loss)


def _groups(specs: tuple) -> list[tuple]:
    """A branch's specs as valves and runs of consecutive lines (a run's product is cached)."""
    out: list[tuple] = []
    for spec in specs:
        if isinstance(spec, ValveSpec) or not out or isinstance(out[-1][0], ValveSpec):
            out.append((spec,))
        else:
            out[-1] = out[-1] + (spec,)
    return out


@lru_cache(maxsize=512)
def _line_run(fluid: FluidProps, s_key: bytes, run: tuple, model: str, segments: int,
              friction: str | None) -> TwoPort:
    """The transfer matrix of consecutive lines on the axis s (bytes of a complex array), cached: the
    lines do not depend on the describing functions, which the model iterates over the same axis."""
    medium = Medium(fluid, np.frombuffer(s_key, dtype=complex))
    out = None
    for spec in run:
        el = medium.line(spec.bore, spec.length, model, spec.bulk_modulus, segments, spec.name, friction)
        out = el if out is None else out ** el
    out.T.setflags(write=False)
    return out


@lru_cache(maxsize=512)
def _branch_parts(fluid: FluidProps, s_key: bytes, specs: tuple, volume: float, model: str, segments: int,
                  friction: str | None) -> tuple[tuple, tuple]:
    """A branch (chamber, then `specs` to the junction) as the constant products between its valves:
    (P_0, P_1, …, P_m) and the valves' loss coefficients (k_1, …, k_m), so that the branch's transfer is
    T = P_m V(k_m) ··· P_1 V(k_1) P_0, V(k) = [[1, −k], [0, 1]] (None: nothing between two valves).
    Cached: only the valves' describing functions change while the model iterates on one axis."""
    medium = Medium(fluid, np.frombuffer(s_key, dtype=complex))
    parts, valves = [], []
    cur = medium.chamber(volume).T
    for group in _groups(specs):
        if isinstance(group[0], ValveSpec):
            parts.append(cur)
            valves.append(group[0].loss_coefficient)
            cur = None
        else:
            T = _line_run(fluid, s_key, group, model, segments, friction).T
            cur = T if cur is None else _mul2(T, cur)
    parts.append(cur)
    for P in parts:
        if P is not None:
            P.setflags(write=False)
    return tuple(parts), tuple(valves)


def _recurs(s: np.ndarray) -> bool:
    """Worth caching: a frequency axis jω of some length, which a model's iterations and fits revisit (a
    modal search's trial s, complex and few, never recur)."""
    return s.size >= 16 and not s.real.any()


@lru_cache(maxsize=512)
def _unit_branch(fluid: FluidProps, s_key: bytes, specs: tuple, volume: float, model: str, segments: int,
                 friction: str | None) -> np.ndarray:
    """The whole branch with its valves linear (scale 1): T = P_m V(k_m) ··· P_1 V(k_1) P_0, read-only and
    cached (a model without valve describing functions recomputes nothing while it iterates)."""
    parts, valves = _branch_parts(fluid, s_key, specs, volume, model, segments, friction)
    X = _with_valves(parts, valves, 1.0, len(s_key) // np.dtype(complex).itemsize)
    X.setflags(write=False)
    return X


def _with_valves(parts: tuple, valves: tuple, scale, n: int) -> np.ndarray:
    """P_m V(k_m·scale) ··· P_1 V(k_1·scale) P_0 (a copy of P_0 when there is no valve)."""
    X = parts[0]
    for k, P in zip(valves, parts[1:], strict=True):
        X = _after_valve(X, np.broadcast_to(np.asarray(k * scale, dtype=complex), (n,)))
        if P is not None:
            X = _mul2(P, X)
    return X if valves else X.copy()


def _after_valve(X: np.ndarray, k: np.ndarray) -> np.ndarray:
    """V(k) X for a series valve V(k) = [[1, −k], [0, 1]], written out."""
    out = X.copy()
    out[:, 0, 0] = X[:, 0, 0] - k * X[:, 1, 0]
    out[:, 0, 1] = X[:, 0, 1] - k * X[:, 1, 1]
    return out


def branch_parts(fluid: FluidProps, s: np.ndarray, specs: tuple, volume: float, model: str, segments: int,
                 friction: str | None) -> tuple[tuple, tuple]:
    """`_branch_parts` on the axis s, cached where the axis recurs (`_recurs`)."""
    s = np.ascontiguousarray(s, dtype=complex)
    build = _branch_parts if _recurs(s) else _branch_parts.__wrapped__
    return build(fluid, s.tobytes(), specs, volume, model, segments, friction)


def branch_transfer(fluid: FluidProps, s: np.ndarray, specs: tuple, volume: float, model: str, segments: int,
                    friction: str | None, scale: np.ndarray | None = None) -> np.ndarray:
    """T (n, 2, 2) of a branch from its chamber (compliance V/β) through `specs` to the junction, its valves'
    loss coefficients times `scale` (a describing function over the axis; None: linear, the cached branch
    where the axis recurs).  The one branch of both models (`HydraulicSystem`, `hiscli.model.vehicle`)."""
    s = np.ascontiguousarray(s, dtype=complex)
    if scale is None and _recurs(s):
        return _unit_branch(fluid, s.tobytes(), specs, volume, model, segments, friction)
    parts, valves = branch_parts(fluid, s, specs, volume, model, segments, friction)
    return _with_valves(parts, valves, 1.0 if scale is None else scale, s.shape[0])


@dataclass(frozen=True)
class HydraulicSystem:
    """Everything the frequency-domain hydraulics need, in SI."""

    fluid: FluidProps
    areas: np.ndarray  # chamber piston areas, chambers 1–4
    chamber_volumes: np.ndarray  # mean chamber volumes (0: incompressible chamber)
    arrangement: str
    circuits: dict[str, tuple[tuple, tuple]]  # name -> (left branch specs, right branch specs)
    accumulator: AccumulatorSpec
    line_model: str = "lumped"
    segments: int = 1
    line_friction: str | None = None  # None: the line model's own friction law
    # describing functions over the axis: k_v multipliers per branch ('A.left', ...) for nonlinear
    # valves, and gas-stiffness multipliers per circuit ('A', 'B') for the nonlinear gas law
    valve_scale: dict[str, np.ndarray] = field(default_factory=dict)
    gas_scale: dict[str, np.ndarray] = field(default_factory=dict)
    # a circuit's own accumulator gas volume V_0 (circuits absent here: the shared accumulator's)
    circuit_gas_volume: dict[str, float] = field(default_factory=dict)
    # circuit transfers on an axis, per instance (an instance's describing functions are fixed)
    _transfers: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def chambers(self, circuit: str) -> tuple[int, int]:
        return ARRANGEMENTS[self.arrangement][circuit]

    def accumulator_of(self, circuit: str) -> AccumulatorSpec:
        """The circuit's accumulator: the shared one, with the circuit's own gas volume where it has one."""
        v0 = self.circuit_gas_volume.get(circuit)
        return self.accumulator if v0 is None else replace(self.accumulator, gas_volume=v0)

    def _parts(self, s: np.ndarray, specs: tuple, chamber: int) -> tuple[tuple, tuple]:
        return branch_parts(self.fluid, s, specs, float(self.chamber_volumes[chamber]), self.line_model,
                            self.segments, self.line_friction)

    def _branch(self, medium: Medium, specs: tuple, chamber: int, circuit: str, side: str) -> TwoPort:
        """The branch's transfer (`branch_transfer`), its valves at their scales."""
        return TwoPort(branch_transfer(self.fluid, medium.s, specs, float(self.chamber_volumes[chamber]),
                                       self.line_model, self.segments, self.line_friction,
                                       self.valve_scale.get(f"{circuit}.{side}")), f"branch {circuit}.{side}")

    def circuit_transfer(self, s: np.ndarray, circuit: str) -> TwoPort:
        """End-to-end transfer matrix of one circuit, chamber a (left) → chamber b (right)."""
        s = np.ascontiguousarray(s, dtype=complex)
        key = (circuit, s.shape, s.tobytes())
        if key not in self._transfers:
            if len(self._transfers) > 64:  # e.g. a modal search on many complex s: keep it bounded
                self._transfers.clear()
            self._transfers[key] = self._circuit_transfer(s, circuit)
        return self._transfers[key]

    def _circuit_transfer(self, s: np.ndarray, circuit: str) -> TwoPort:
        medium = Medium(self.fluid, s)
        left_specs, right_specs = self.circuits[circuit]
        a, b = self.chambers(circuit)
        left = self._branch(medium, left_specs, a, circuit, "left")
        right = self._branch(medium, right_specs, b, circuit, "right")
        self._transfers[("branches", circuit, s.shape, s.tobytes())] = (left.T, right.T)
        # the junction, a shunt 1/Z_acc, written out: J L = [[l00, l01], [l10 − y l00, l11 − y l01]]
        y = 1.0 / self.accumulator_of(circuit).impedance(medium.s, self.gas_scale.get(circuit, 1.0))
        JL = left.T.copy()
        JL[:, 1, 0] = left.T[:, 1, 0] - y * left.T[:, 0, 0]
        JL[:, 1, 1] = left.T[:, 1, 1] - y * left.T[:, 0, 1]
        return TwoPort(JL) ** right.reversed

    def circuit_flows(self, s: np.ndarray, circuit: str, q_a: np.ndarray, q_b: np.ndarray) -> dict:
        """Flows inside one circuit for chamber outflows q_a, q_b (complex amplitudes over s).

        Returns the flow through each branch's valve (`left_valve`, `right_valve`), the flow into the
        accumulator (`accumulator`) and the junction pressure (`junction_pressure`).  The chamber
        pressures come from Z; each branch is then walked element by element from its chamber.
        """
        s = np.ascontiguousarray(s, dtype=complex)
        Zc = self.circuit_impedance(s, circuit)
        branches = self._transfers[("branches", circuit, s.shape, s.tobytes())]
        p_a = Zc[:, 0, 0] * q_a + Zc[:, 0, 1] * q_b
        p_b = Zc[:, 1, 0] * q_a + Zc[:, 1, 1] * q_b
        out = {}
        a, b = self.chambers(circuit)
        q_junction = []
        for side, specs, ch, p, q, T in (("left", self.circuits[circuit][0], a, p_a, q_a, branches[0]),
                                         ("right", self.circuits[circuit][1], b, p_b, q_b, branches[1])):
            parts, valves = self._parts(s, specs, ch)
            P0 = parts[0]  # chamber to the first valve: the valve's flow is the flow leaving it
            out[f"{side}_valve"] = P0[:, 1, 0] * p + P0[:, 1, 1] * q if valves else np.zeros_like(q)
            q_junction.append(T[:, 1, 0] * p + T[:, 1, 1] * q)  # the whole branch, to the junction
            out["junction_pressure"] = T[:, 0, 0] * p + T[:, 0, 1] * q
        out["accumulator"] = q_junction[0] + q_junction[1]
        return out

    def circuit_impedance(self, s: np.ndarray, circuit: str) -> np.ndarray:
        """Z (n, 2, 2) of one circuit: `hiscli.model.hydraulics.circuit_impedance` of its transfer (cached
        with it)."""
        s = np.ascontiguousarray(s, dtype=complex)
        key = ("Z", circuit, s.shape, s.tobytes())
        if key not in self._transfers:
            self._transfers[key] = circuit_impedance(self.circuit_transfer(s, circuit))
        return self._transfers[key]

    def impedance(self, s: np.ndarray) -> np.ndarray:
        """Z(s) (n, 4, 4): chamber pressures from chamber outflows, p = Z q."""
        s = np.asarray(s, dtype=complex)
        Z = np.zeros(s.shape + (4, 4), dtype=complex)
        done: dict = {}
        for name in ("A", "B"):
            a, b = self.chambers(name)
            # circuits built alike (same branches, chamber volumes and valve laws) are computed once
            key = (self.circuits[name], self.chamber_volumes[a], self.chamber_volumes[b],
                   id(self.valve_scale.get(f"{name}.left")), id(self.valve_scale.get(f"{name}.right")),
                   id(self.gas_scale.get(name)), self.circuit_gas_volume.get(name))
            if key not in done:
                done[key] = self.circuit_impedance(s, name)
            Z[:, [a, a, b, b], [a, b, a, b]] = done[key].reshape(-1, 4)
        return Z
