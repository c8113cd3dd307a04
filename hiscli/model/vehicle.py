r"""Any HIS vehicle in the frequency domain: wheel stations, a rigid body, and circuits of any topology.

Coordinates (SI, up positive; x forward, y left, z up, all relative to the body's c.g.):

    y = [z, φ, (θ), z_w1 ... z_wn]      `Vehicle.dof` = ("bounce", "roll", ["pitch",] "wheel_<station>"...)

z is the c.g.'s vertical displacement, φ the roll angle about x (φ > 0 lifts the left side, y > 0),
θ the pitch angle about y (θ > 0 lowers the front, x > 0); without a pitch inertia there is no θ (the
body is guided in pitch, as on the roll rig).  The body point above station i moves by

    z_b,i = z + y_i φ − x_i θ = P_i · y        (`Vehicle.body_point(station)` = P_i),

and the suspension compression is δ_i = z_wi − z_b,i = E_i · y.  Each tyre (k_t,i, c_t,i) joins its wheel
to the road displacement ξ_i below it; the spring and damper (k_s,i, c_s,i) act on δ_i.

    M = diag(m_body, I_xx, [I_yy], m_u1 ... m_un)
    K = Σ_i k_s,i E_iᵀ E_i + k_t,i e_wiᵀ e_wi,   C likewise with c_s, c_t
    F̄(s) = Σ_i (k_t,i + s c_t,i) e_wi e_iᵀ         (generalised force per unit road displacement ξ)

Struts (rig of record, mechanics.py): barrel on the wheel, rod to the body; compression pushes oil out of
the bore (q = A_p δ̇) and draws it into the annulus (q = −A_a δ̇).  Over all chambers, q = A D2 ẏ with
rows D2 = ±E_i (+ bore, − annulus).  The chamber pressures p = Z(s) q give the generalised force
D1 A p with D1 = −D2ᵀ (power balance (D1 A p)ᵀ ẏ = −pᵀ q), so

    B(s) = s² M + s (C + C'(s)) + K,   C'(s) = −D1 A Z(s) A D2 = Σ_circuits G_cᵀ Z_c(s) G_c,

with G_c = (A D2) restricted to circuit c's chambers.  A chamber in no circuit is vented (p = 0).

Circuit impedance Z_c(s) (n_c × n_c).  Branch k runs from its chamber (compressibility shunt V/β first)
through its elements (valves Δp = k_v q, lines as `line_model`, `hydraulics.Medium`) to the junction:
its transfer T_k = [[a_k, b_k], [c_k, d_k]] maps [p_k, q_k] (chamber pressure, piston outflow) to
[p_j, q_e,k] (junction pressure, flow into the junction).  All branch ends share p_j and their flows sum
into the accumulator, p_j = Z_a Σ_k q_e,k with Z_a = k_v,acc + n p_m/(s V_m) (`accumulator_impedance`,
V_m = V_0 p_0/p_m absolute).  Eliminating q_e,k = (det_k q_k + c_k p_j)/a_k:

    p_j = Σ_l (det_l/a_l) q_l / Y,   Y = 1/Z_a − Σ_k c_k/a_k,   p_k = (p_j − b_k q_k)/a_k,
    Z_c,kl = det_l/(a_k a_l Y) − δ_kl b_k/a_k          (symmetric: det = 1 for passive elements).

For two branches this is the half-car's Z = −(1/T21)[[T22, 1], [1, T11]] of T = T_1 · T_j · rev(T_2).
Z_c is rank one plus diagonal, so G_cᵀ Z_c G_c = u wᵀ/Y − Σ_k (b_k/a_k) g_k g_kᵀ with u = G_cᵀ(1/a),
w = G_cᵀ(det/a): B(s) is one BLAS product over the frequency axis plus one rank-one term per circuit.

Lumped parameters for a time-domain check (`lumped_circuits`, line_model "rl" only): each branch is a
series resistance R_k = Σ k_v + Σ 128 μ l/(π d⁴) and inertance L_k = Σ ρ l/(π d²/4) behind its chamber
compliance V_k/β; each junction holds the accumulator compliance C_a = V_m/(n p_m) behind k_v,acc.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import cached_property, lru_cache

import numpy as np

from hiscli.config.schema import Hose, Pipe, Valve
from hiscli.model.hydraulics import FluidProps
from hiscli.model.system import AccumulatorSpec, LineSpec, ValveSpec, _recurs, branch_parts, branch_transfer
from hiscli.units import gauge_to_absolute

G0 = 9.80665  # m/s², standard gravity


@dataclass(frozen=True)
class CircuitModel:
    """One circuit: its chambers (indices into `Vehicle.chambers`), each branch's element specs (chamber
    to junction) and the junction's accumulator."""

    name: str
    chambers: tuple[int, ...]
    branches: tuple[tuple, ...]
    accumulator: AccumulatorSpec
    branch_names: tuple[str, ...] = ()  # each branch's name in `Vehicle.valve_scale` (default: its index)

    def branch_key(self, k: int) -> str:
        """`<circuit>.<branch>`: the key of branch k's valve describing function."""
        return self.keys[k]

    @cached_property
    def keys(self) -> tuple[str, ...]:
        """Every branch's `branch_key`."""
        return tuple(f"{self.name}.{self.branch_names[k] if self.branch_names else k}"
                     for k in range(len(self.chambers)))


@dataclass(frozen=True)
class LumpedBranch:
    chamber: str
    resistance: float  # Pa s/m³
    inertance: float  # Pa s²/m³ (kg/m⁴)
    compliance: float  # m³/Pa, the chamber's V/β


@dataclass(frozen=True)
class LumpedCircuit:
    name: str
    G: np.ndarray  # (n_branches, ndof): piston outflows q = G ẏ
    branches: tuple[LumpedBranch, ...]
    accumulator_compliance: float  # C_a = V_m/(n p_m), m³/Pa
    accumulator_resistance: float  # k_v,acc, Pa s/m³


@dataclass(frozen=True)
class Vehicle:
    """The linear frequency-domain model of one vehicle (all SI; see the module docstring).

    Build it with `vehicle_from_config`.  Station arrays (x, y, masses, rates) follow `stations`.

    - `dof`, `stations`, `x`, `y` (m from the c.g.), `tyre_stiffness`, `tyre_damping`, `static_tyre_load`
    - `M`, `C`, `K` (mechanical), `G` (chamber outflows per DOF velocity), `D1`, `D2`
    - `dynamic_stiffness(s)` (n, ndof, ndof), `road_forcing(s)` and `receptance(s)` (n, ndof, nstation),
      `frf(omega)`, `hydraulic_damping(s)`, `circuit_impedance(s, circuit)`, `static_stiffness()`
    - `body_point(station)` (ndof,), `wheel_index(station)`, `conventional()`, `modes()`,
      `lumped_circuits()` (rl lines)
    """

    name: str
    stations: tuple[str, ...]
    x: np.ndarray  # station positions relative to the c.g., m (forward)
    y: np.ndarray  # (left)
    body_mass: float
    roll_inertia: float
    pitch_inertia: float | None
    unsprung_mass: np.ndarray
    tyre_stiffness: np.ndarray
    tyre_damping: np.ndarray
    spring_stiffness: np.ndarray
    spring_damping: np.ndarray
    fluid: FluidProps
    chambers: tuple[str, ...] = ()  # "<station>.bore" / "<station>.annulus" of every strut
    chamber_station: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    chamber_sign: np.ndarray = field(default_factory=lambda: np.zeros(0))  # +1 bore, −1 annulus
    chamber_area: np.ndarray = field(default_factory=lambda: np.zeros(0))
    chamber_volume: np.ndarray = field(default_factory=lambda: np.zeros(0))
    circuits: tuple[CircuitModel, ...] = ()
    line_model: str = "lumped"
    segments: int = 1
    line_friction: str | None = None  # None: the line model's own friction law
    # the effects' hooks (`hiscli.effects.base.FDElement`, applied by `vehicle_effects.with_elements`):
    # per station, a mount's dynamic stiffness k_m(s) (n,) in series between its strut's rod and the body
    # (None: rigid) and the mount hardware's mass at the node between them (kg)
    strut_mount: tuple = ()
    mount_mass: np.ndarray | None = None
    # Y(s) (n, nchamber, nchamber): flows f = Y p out of the chambers besides the circuits (a leak, a bypass)
    chamber_admittance: Callable | None = None
    # describing functions over the axis: k_eq/k_v per branch (`CircuitModel.branch_key`) and the gas
    # stiffness multiplier per circuit (by name)
    valve_scale: dict = field(default_factory=dict)
    gas_scale: dict = field(default_factory=dict)
    # amplitude-dependent elements iterated by `vehicle_effects.response`: the valves' k_eq/k_v at flow
    # amplitude |q| (their product) and the struts' equivalent viscous damping c(ω, |δ|) (their sum)
    valve_df: tuple = ()
    strut_df: tuple = ()
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    # --- geometry and mechanics --------------------------------------------------------------
    @property
    def has_pitch(self) -> bool:
        return self.pitch_inertia is not None

    @property
    def n_body(self) -> int:
        return 3 if self.has_pitch else 2

    @cached_property
    def dof(self) -> tuple[str, ...]:
        body = ("bounce", "roll", "pitch") if self.has_pitch else ("bounce", "roll")
        return body + tuple(f"wheel_{s}" for s in self.stations)

    @property
    def with_his(self) -> bool:
        return bool(self.circuits)

    def station_index(self, station: str) -> int:
        return self.stations.index(station)

    def wheel_index(self, station: str) -> int:
        """The DOF index of a station's wheel."""
        return self.n_body + self.station_index(station)

    @cached_property
    def P(self) -> np.ndarray:
        """(nstation, ndof): body-point displacements z_b,i = z + y_i φ − x_i θ."""
        P = np.zeros((len(self.stations), len(self.dof)))
        P[:, 0] = 1.0
        P[:, 1] = self.y
        if self.has_pitch:
            P[:, 2] = -self.x
        return P

    def body_point(self, station: str) -> np.ndarray:
        """Row vector (ndof,) mapping y to the body's vertical displacement above `station`."""
        return self.P[self.station_index(station)].copy()

    @cached_property
    def W(self) -> np.ndarray:
        """(nstation, ndof): the wheel displacements (unit rows e_wi)."""
        W = np.zeros((len(self.stations), len(self.dof)))
        W[np.arange(len(self.stations)), self.n_body + np.arange(len(self.stations))] = 1.0
        return W

    @cached_property
    def E(self) -> np.ndarray:
        """(nstation, ndof): suspension compressions δ_i = z_wi − z_b,i."""
        return self.W - self.P

    def _assemble(self, susp: np.ndarray, tyre: np.ndarray) -> np.ndarray:
        return self.E.T @ (susp[:, None] * self.E) + self.W.T @ (tyre[:, None] * self.W)

    @cached_property
    def M(self) -> np.ndarray:
        body = [self.body_mass, self.roll_inertia] + ([self.pitch_inertia] if self.has_pitch else [])
        return np.diag(np.concatenate([body, self.unsprung_mass])).astype(float)

    @cached_property
    def K(self) -> np.ndarray:
        """Mechanical stiffness (springs and tyres)."""
        return self._assemble(self.spring_stiffness, self.tyre_stiffness)

    @cached_property
    def C(self) -> np.ndarray:
        """Mechanical damping (dampers and tyres)."""
        return self._assemble(self.spring_damping, self.tyre_damping)

    @cached_property
    def static_tyre_load(self) -> np.ndarray:
        """(nstation,) static tyre loads, N (compression positive): K y = −g m with the mechanical K.

        The mean circuit pressures are taken as part of the preload that sets the ride height, so the
        load split is the springs' and tyres'; the loads sum to the total weight."""
        f = -G0 * np.concatenate([[self.body_mass], np.zeros(self.n_body - 1), self.unsprung_mass])
        y = np.linalg.solve(self.K, f)
        return -self.tyre_stiffness * (self.W @ y)

    def conventional(self) -> Vehicle:
        """The same car without the HIS: no circuits (all chambers vented), masses as the config says."""
        return replace(self, circuits=())

    # --- hydraulics --------------------------------------------------------------------------
    @cached_property
    def G(self) -> np.ndarray:
        """(nchamber, ndof): piston outflows q = A D2 ẏ, rows ±A E_i (+ bore, − annulus)."""
        if not self.chambers:
            return np.zeros((0, len(self.dof)))
        return (self.chamber_sign * self.chamber_area)[:, None] * self.E[self.chamber_station]

    @cached_property
    def D2(self) -> np.ndarray:
        """(nchamber, ndof): q = A D2 ẏ."""
        return self.chamber_sign[:, None] * self.E[self.chamber_station]

    @cached_property
    def D1(self) -> np.ndarray:
        return -self.D2.T

    def _factors(self, s: np.ndarray, circuit: CircuitModel, cache: dict):
        """(1/a, b, det) per branch (n, n_c), Y and Z_a (n,): Z_kl = (1/a_k)(det_l/a_l)/Y − δ_kl b_k/a_k, with
        [[a, b], [c, d]] each branch's transfer from its chamber to the junction (`system.branch_transfer`,
        its valves at their describing functions) and Z_a the accumulator's (its gas at its own); kept per
        instance and axis (the instance's describing functions are fixed) and shared by circuits built alike
        (same branches, chamber volumes, accumulator and describing functions); `cache` shares branches."""
        key = ("factors", self._alike(circuit), s.shape, s.tobytes())
        store = self._cache if _recurs(s) else cache  # a modal search's trial s: this call's only
        if key not in store:
            value = self._factors_of(s, circuit, cache)
            if store is cache:
                cache[key] = value
            else:
                self._keep(key, value)
        return store[key]

    def _alike(self, c: CircuitModel) -> tuple:
        """What a circuit's factors depend on: circuits with the same key have the same factors."""
        key = ("alike", c.name)
        if key not in self._cache:  # the part the describing functions leave alone
            self._cache[key] = (c.branches, tuple(float(self.chamber_volume[k]) for k in c.chambers),
                                id(c.accumulator))
        return (self._cache[key], id(self.gas_scale.get(c.name)),
                tuple(id(self.valve_scale.get(k)) for k in c.keys))

    def valve_rows(self, s: np.ndarray, c: CircuitModel) -> np.ndarray | None:
        """(n, n_c, 2): for each branch, the flow leaving its chamber and the lines before its first valve
        per [chamber pressure, piston outflow] (0 for a branch without valves), None if no branch has one;
        the describing functions leave it alone."""
        key = ("valves", c.name, s.shape, s.tobytes())
        if key not in self._cache:
            rows = np.zeros((s.size, len(c.chambers), 2), dtype=complex)
            for k, (ch, specs) in enumerate(zip(c.chambers, c.branches, strict=True)):
                parts, kv = branch_parts(self.fluid, s, specs, float(self.chamber_volume[ch]),
                                         self.line_model, self.segments, self.line_friction)
                if kv:
                    rows[:, k] = parts[0][:, 1, :]
            self._keep(key, rows if rows.any() else None)
        return self._cache[key]

    def _keep(self, key, value) -> None:
        """Keep `value` of an axis (key[0] "factors", "Z", "valves"), at most 64 of them (a study's axes)."""
        if len(self._cache) > 64:
            for k in [k for k in self._cache if k[0] in ("factors", "Z", "valves")]:
                del self._cache[k]
        self._cache[key] = value

    def _factors_of(self, s: np.ndarray, circuit: CircuitModel, cache: dict):
        cols = []
        for k, (ch, specs) in enumerate(zip(circuit.chambers, circuit.branches, strict=True)):
            scale = self.valve_scale.get(circuit.branch_key(k))
            key = (specs, float(self.chamber_volume[ch]))
            if scale is not None or key not in cache:
                T = branch_transfer(self.fluid, s, specs, key[1], self.line_model, self.segments,
                                    self.line_friction, scale)
                if scale is not None:
                    cols.append(T)
                    continue
                cache[key] = T
            cols.append(cache[key])
        T = np.stack(cols, axis=1)
        a, b, c, d = T[..., 0, 0], T[..., 0, 1], T[..., 1, 0], T[..., 1, 1]
        Za = circuit.accumulator.impedance(s, self.gas_scale.get(circuit.name, 1.0))
        Y = 1.0 / Za - np.sum(c / a, axis=1)
        return 1.0 / a, b, a * d - b * c, Y, Za

    def circuit_impedance(self, s: np.ndarray, circuit: CircuitModel) -> np.ndarray:
        """Z_c(s) (n, n_c, n_c): chamber pressures from piston outflows (module docstring)."""
        s = np.asarray(s, dtype=complex).reshape(-1)
        ia, b, det, Y, _ = self._factors(s, circuit, {})
        Z = (ia / Y[:, None])[:, :, None] * (det * ia)[:, None, :]
        k = np.arange(len(circuit.chambers))
        Z[:, k, k] -= b * ia
        return Z

    def _impedances(self, s: np.ndarray) -> np.ndarray:
        """(n, npair): every circuit's Z_c(s) flattened, in the order of `_stack`'s chamber pairs; kept per
        instance on an axis that recurs (an instance's describing functions are fixed)."""
        key = ("Z", s.shape, s.tobytes()) if _recurs(s) else None
        if key is not None and key in self._cache:
            return self._cache[key]
        cache: dict = {}
        done: dict = {}  # circuits built alike share their Z
        out = []
        for c in self.circuits:
            factors = self._factors(s, c, cache)
            if id(factors) not in done:
                ia, b, det, Y, _ = factors
                Z = ((ia / Y[:, None])[:, :, None] * (det * ia)[:, None, :]).reshape(s.size, -1)
                Z[:, ::len(c.chambers) + 1] -= b * ia  # the diagonal
                done[id(factors)] = Z
            out.append(done[id(factors)])
        out = np.concatenate(out, axis=1)
        if key is not None:
            self._keep(key, out)
        return out

    def _stack(self, order: tuple[int, ...] | None = None) -> np.ndarray:
        """(3 + npair + nstation, ndof²): rows vec M, vec C, vec K, then vec g_k g_lᵀ for each pair (k, l) of
        chambers of one circuit (g_k = row k of G), then vec E_iᵀ E_i per station; the dof in `order` (None:
        `dof`'s order); complex (complex @ complex runs in BLAS); cached per order.

        With it B(s) = [s², s, 1, s vec Z_c(s)..., s c_i...] @ `_stack`: C'(s) = Σ_c G_cᵀ Z_c G_c =
        Σ_c Σ_kl Z_c,kl g_k g_lᵀ, and the struts' viscous damping Σ_i c_i E_iᵀ E_i."""
        key = ("stack", order)
        if key not in self._cache:
            pairs = np.array(self._pairs, dtype=int).reshape(-1, 2)
            idx = tuple(range(len(self.dof))) if order is None else tuple(order)
            mats = np.stack([self.M, self.C, self.K]).astype(float)
            self._cache[key] = _stack_of(mats.tobytes(), np.asarray(self.G, float).tobytes(),
                                         np.asarray(self.E, float).tobytes(), pairs.tobytes(), idx)
        return self._cache[key]

    def hydraulic_damping(self, s: np.ndarray) -> np.ndarray:
        """C'(s) = −D1 A Z(s) A D2 = Σ_c G_cᵀ Z_c G_c, (n, ndof, ndof), force per velocity."""
        s = np.asarray(s, dtype=complex).reshape(-1)
        nd = len(self.dof)
        if not self.circuits:
            return np.zeros((s.size, nd, nd), dtype=complex)
        coef = self._coefficients(s)
        out = (coef @ self._stack()[3:3 + coef.shape[1]]).reshape(s.size, nd, nd)
        return out if not self._rank_one else out + self._rank_terms(s, None, 1.0)

    @cached_property
    def _rank_one(self) -> bool:
        """Circuits of many branches: C'(s) as each circuit's rank-one term u wᵀ/Y (`_rank_terms`) plus the
        diagonal Σ_k e_k g_k g_kᵀ, e_k = −b_k/a_k, cheaper than all n_c² pairs when Σ n_c² > 2 nchamber."""
        n = [len(c.chambers) for c in self.circuits]
        return sum(k * k for k in n) > 2 * sum(n)

    @cached_property
    def _pairs(self) -> tuple[tuple[int, int], ...]:
        """The chamber pairs (k, l) of `_stack`'s hydraulic rows: every pair of a circuit, or (k, k) alone
        (`_rank_one`)."""
        if self._rank_one:
            return tuple((k, k) for c in self.circuits for k in c.chambers)
        return tuple((k, m) for c in self.circuits for k in c.chambers for m in c.chambers)

    def _coefficients(self, s: np.ndarray) -> np.ndarray:
        """(n, npair): the coefficients of `_stack`'s hydraulic rows, Z_c,kl (or −b_k/a_k, `_rank_one`)."""
        if not self._rank_one:
            return self._impedances(s)
        cache: dict = {}
        return np.concatenate([-(f[1] * f[0]) for f in (self._factors(s, c, cache) for c in self.circuits)],
                              axis=1)

    def _rank_terms(self, s: np.ndarray, order: tuple[int, ...] | None, scale) -> np.ndarray:
        """Σ_c scale u_c w_cᵀ / Y_c (n, ndof, ndof), u_c = G_cᵀ(1/a), w_c = G_cᵀ(det/a); dof in `order`."""
        G, cache = self._ordered("G", order), {}
        U, W = [], []
        for c in self.circuits:
            ia, _, det, Y, _ = self._factors(s, c, cache)
            Gc = G[list(c.chambers)]
            U.append((scale / Y)[:, None] * (ia @ Gc))
            W.append((det * ia) @ Gc)
        return np.stack(U, axis=2) @ np.stack(W, axis=1)

    @property
    def hooked(self) -> bool:
        """Struts behind mounts or chamber admittances: B(s) by `vehicle_effects.strut_terms`."""
        return self.chamber_admittance is not None or any(k is not None for k in self.strut_mount)

    @cached_property
    def S(self) -> np.ndarray:
        """(nchamber, nstation): piston outflows per strut compression rate, q = S ċ (G = S E)."""
        S = np.zeros((len(self.chambers), len(self.stations)))
        S[np.arange(len(self.chambers)), self.chamber_station] = self.chamber_sign * self.chamber_area
        return S

    def dynamic_stiffness(self, s: np.ndarray, strut_damping: np.ndarray | None = None) -> np.ndarray:
        """B(s) = s² M + s (C + C'(s)) + K, (n, ndof, ndof), for complex s (s = jω on the frequency axis).

        One BLAS product over the frequency axis (`_stack`); struts behind mounts or with chamber admittances
        through `vehicle_effects.strut_terms`.  `strut_damping` (n, nstation) adds viscous coefficients
        across each strut, s Σ_i c_i E_iᵀ E_i (the describing function of dry friction)."""
        return self.assemble(s, strut_damping)[0]

    def assemble(self, s: np.ndarray, strut_damping: np.ndarray | None = None,
                 order: tuple[int, ...] | None = None, mechanics: bool = True):
        """B(s) (`dynamic_stiffness`) and the map (n, nstation, ndof) from y to the strut compressions, the
        dof in `order` (None: `dof`'s); without `mechanics`, only the struts' part s C'(s) + s Σ c_i E_iᵀ E_i
        (for mechanics held elsewhere, e.g. a stack of draws)."""
        s = np.asarray(s, dtype=complex).reshape(-1)
        nd, ns = len(self.dof), len(self.stations)
        stack, E = self._stack(order), self._ordered("E", order)
        npair = stack.shape[0] - 3 - ns
        hyd = bool(self.circuits) and not self.hooked
        lo = 0 if mechanics else 3
        hi = 3 + (npair if hyd or strut_damping is not None else 0) + (ns if strut_damping is not None else 0)
        X = np.zeros((s.size, hi - lo), dtype=complex)
        if mechanics:
            X[:, 0], X[:, 1], X[:, 2] = s * s, s, 1.0
        if hyd:
            X[:, 3 - lo:3 - lo + npair] = s[:, None] * self._coefficients(s)
        if strut_damping is not None:
            X[:, 3 - lo + npair:] = s[:, None] * strut_damping
        B = (X @ stack[lo:hi]).reshape(s.size, nd, nd)
        if hyd and self._rank_one:
            B += self._rank_terms(s, order, s)
        P = np.broadcast_to(E, s.shape + E.shape)
        if self.circuits and self.hooked:
            from hiscli.model.vehicle_effects import strut_terms

            H, P = strut_terms(self, s, order)
            B = B + H
        return B, P

    def _ordered(self, name: str, order: tuple[int, ...] | None) -> np.ndarray:
        """The matrix `name` (E, P, W: (nstation, ndof); G) with its dof in `order`, cached."""
        key = (name, order)
        if key not in self._cache:
            X = getattr(self, name)
            self._cache[key] = X if order is None else X[:, list(order)]
        return self._cache[key]

    def road_forcing(self, s: np.ndarray) -> np.ndarray:
        """F̄(s) (n, ndof, nstation): generalised force per unit road displacement at each station."""
        s = np.asarray(s, dtype=complex).reshape(-1)
        kt = self.tyre_stiffness[None, :] + s[:, None] * self.tyre_damping[None, :]
        F = np.zeros((s.size, len(self.dof), len(self.stations)), dtype=complex)
        i = np.arange(len(self.stations))
        F[:, self.n_body + i, i] = kt
        return F

    def receptance(self, s: np.ndarray) -> np.ndarray:
        """H(s) = B⁻¹ F̄ (n, ndof, nstation): displacements per unit road displacement at each station."""
        return np.linalg.solve(self.dynamic_stiffness(s), self.road_forcing(s))

    def frf(self, omega: np.ndarray) -> np.ndarray:
        """H(jω) over ω (rad/s)."""
        return self.receptance(1j * np.asarray(omega, dtype=float))

    def static_stiffness(self, omega_qs: float = 1e-4) -> np.ndarray:
        """The quasi-static stiffness Re B(jω) + ω² M at ω → 0 (ω = `omega_qs`, rad/s), (ndof, ndof):
        K plus, for each circuit, its accumulator's (and compressible volumes') g gᵀ / C_total."""
        B = self.dynamic_stiffness(np.array([1j * omega_qs]))[0]
        return B.real + omega_qs**2 * self.M

    def lumped_circuits(self) -> tuple[LumpedCircuit, ...]:
        """The circuits as lumped R, L, C (line_model "rl": incompressible lines), for time-domain checks."""
        if self.line_model != "rl":
            raise ValueError("lumped circuits need line_model 'rl' (incompressible lines)")
        rho, mu, beta = self.fluid.density, self.fluid.viscosity, self.fluid.bulk_modulus
        out = []
        for c in self.circuits:
            branches = []
            for ch, specs in zip(c.chambers, c.branches, strict=True):
                R = L = 0.0
                for sp in specs:
                    if isinstance(sp, ValveSpec):
                        R += sp.loss_coefficient
                    else:
                        R += 128.0 * mu * sp.length / (np.pi * sp.bore**4)
                        L += rho * sp.length / (np.pi * sp.bore**2 / 4.0)
                branches.append(LumpedBranch(self.chambers[ch], R, L, float(self.chamber_volume[ch]) / beta))
            acc = c.accumulator
            out.append(LumpedCircuit(c.name, self.G[list(c.chambers)], tuple(branches),
                                     acc.mean_volume / (acc.polytropic_index * acc.mean_pressure_abs),
                                     acc.valve_loss))
        return tuple(out)

    def modes(self, **kw):
        """Complex modes, classified (`hiscli.model.vehicle_modes.solve_modes`)."""
        from hiscli.model.vehicle_modes import solve_modes

        return solve_modes(self, **kw)


@lru_cache(maxsize=256)
def _stack_of(mats: bytes, G: bytes, E: bytes, pairs: bytes, idx: tuple[int, ...]) -> np.ndarray:
    """`Vehicle._stack` from its matrices' bytes (M, C, K stacked; G; E; the chamber pairs (k, l)), the dof
    in the order `idx`; shared by the models alike in them (a fit's, a diagnosis' evaluations), read-only."""
    nd = len(idx)
    ix = np.asarray(idx)
    M = np.frombuffer(mats).reshape(3, nd, nd)[:, ix][:, :, ix].reshape(3, -1)
    G = np.frombuffer(G).reshape(-1, nd)[:, ix]
    E = np.frombuffer(E).reshape(-1, nd)[:, ix]
    kl = np.frombuffer(pairs, dtype=int).reshape(-1, 2)
    gg = (G[kl[:, 0], :, None] * G[kl[:, 1], None, :]).reshape(len(kl), nd * nd)
    ee = (E[:, :, None] * E[:, None, :]).reshape(len(E), -1)
    out = np.vstack([M, gg, ee]).astype(complex)
    out.setflags(write=False)
    return out


def _element_spec(name: str, comp) -> ValveSpec | LineSpec:
    if isinstance(comp, Valve):
        return ValveSpec(name, comp.loss_coefficient)
    if isinstance(comp, Pipe | Hose):
        return LineSpec(name, comp.bore, comp.length, comp.bulk_modulus)
    raise TypeError(name)


def vehicle_from_config(cfg, with_his: bool = True) -> Vehicle:
    """The Vehicle of a validated `hiscli.config.topology.VehicleConfig` (with_his=False: `conventional`)."""
    from hiscli.config.topology import CHAMBER_ROLES

    names = tuple(cfg.stations)
    st = [cfg.stations[n] for n in names]
    cg = cfg.body.cg
    chambers, ch_station, ch_sign, ch_area, ch_volume = [], [], [], [], []
    for i, (n, s) in enumerate(zip(names, st, strict=True)):
        if s.strut is None:
            continue
        cyl = cfg.cylinders[s.strut.cylinder]
        a_p = np.pi * cyl.bore**2 / 4.0
        a_a = np.pi * (cyl.bore**2 - cyl.rod**2) / 4.0
        for role, area, sign in zip(CHAMBER_ROLES, (a_p, a_a), (1.0, -1.0), strict=True):
            chambers.append(f"{n}.{role}")
            ch_station.append(i)
            ch_sign.append(sign)
            ch_area.append(area)
            ch_volume.append(cyl.dead_volume + area * cyl.stroke / 2.0)
    circuits = []
    if with_his:
        for cname, c in cfg.circuits.items():
            acc = c.accumulator
            valve_loss = cfg.components[acc.valve].loss_coefficient if acc.valve else 0.0
            spec = AccumulatorSpec(gas_volume=acc.gas_volume, precharge_abs=gauge_to_absolute(acc.precharge),
                                   mean_pressure_abs=gauge_to_absolute(c.mean_pressure),
                                   polytropic_index=acc.polytropic_index, valve_loss=valve_loss)
            circuits.append(CircuitModel(
                name=cname, chambers=tuple(chambers.index(b.chamber) for b in c.branches),
                branches=tuple(tuple(_element_spec(e, cfg.components[e]) for e in b.elements)
                               for b in c.branches),
                accumulator=spec))
    f = cfg.fluid
    return Vehicle(
        name=cfg.name, stations=names,
        x=np.array([s.x - cg.x for s in st]), y=np.array([s.y - cg.y for s in st]),
        body_mass=cfg.body.mass, roll_inertia=cfg.body.roll_inertia, pitch_inertia=cfg.body.pitch_inertia,
        unsprung_mass=np.array([s.unsprung_mass for s in st]),
        tyre_stiffness=np.array([s.tyre.stiffness for s in st]),
        tyre_damping=np.array([s.tyre.damping for s in st]),
        spring_stiffness=np.array([s.spring.stiffness for s in st]),
        spring_damping=np.array([s.spring.damping for s in st]),
        fluid=FluidProps(f.density, f.viscosity, f.bulk_modulus),
        chambers=tuple(chambers), chamber_station=np.array(ch_station, dtype=int),
        chamber_sign=np.array(ch_sign, dtype=float), chamber_area=np.array(ch_area, dtype=float),
        chamber_volume=np.array(ch_volume, dtype=float), circuits=tuple(circuits),
        line_model=cfg.line_model, segments=cfg.lumped_segments,
    )
