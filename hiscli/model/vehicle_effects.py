r"""The effects on any `Vehicle`: struts behind mounts, chamber admittances, the circuits' inner flows, and
the describing functions iterated to a fixed point.  The half-car (`HalfCar`) is one such vehicle.

Struts (hooks per station, `Vehicle.strut_mount`, `Vehicle.mount_mass`).  The cylinders' dynamic stiffness
on their compressions c is K_c(s) = s Sᵀ Z′(s) S (q = S ċ).  Where a mount k_m,i(s) sits in series between a
strut's rod and the body, a node z_i (mass m_i, the mount hardware) lies between them: the cylinder acts on
c_i = W_i y − z_i (wheel minus node), the mount on z_i − P_i y (node minus body point).  With Ŵ = E + R P_m
(R selects the mounted stations, P_m their body points) and y, z the coordinates,

    Λ_yy = Ŵᵀ K_c Ŵ + P_mᵀ K_m P_m,   Λ_yz = −Ŵᵀ K_c R − P_mᵀ K_m,   Λ_zz = Rᵀ K_c R + K_m + s² m,

and the node is condensed out at every frequency: Λ_red = Λ_yy − Λ_yz Λ_zz⁻¹ Λ_zy; the compressions are
c = (Ŵ − R z_of_y) y with z_of_y = −Λ_zz⁻¹ Λ_zy.

Chamber admittances (`Vehicle.chamber_admittance`): flows f = Y p leaving the chambers besides the
circuits, p = Z (q − f), so Z′ = (I + Z Y)⁻¹ Z with Z the circuits' block-diagonal impedance.

Inner flows (`circuit_flows`), for the chamber outflows q into a circuit: the junction pressure
p_J = Σ_l (det_l/a_l) q_l / Y (`Vehicle._factors`), the accumulator's inflow q_acc = p_J / Z_a, and each
branch's valve flow, the flow leaving its chamber and the lines before its first valve.

Describing functions (`response`).  At the drive amplitude X the element amplitudes follow from the
response y: strut compressions ĉ = |P y| X, chamber outflows q = S s c (less what the chamber admittances
take, q − Y Z′ q), the valve and accumulator flows of each circuit, suspension deflections |E y| X.  They
set the gas law's stiffening r(ε) per circuit (ε = |q_acc/s|/V̄, `hiscli.model.describing`, about the
mean gas volume V̄ that the cycle's mean pressure rise sets through the static stiffness:
`mean_gas_volumes`), the
valves' k_eq/k_v per branch (`Vehicle.valve_df`) and the struts' equivalent damping (`Vehicle.strut_df`),
updated until the largest relative change is below `tol` at every frequency.  Per frequency the DFs x
(n, m: the multipliers, and φ = c/(c + c_ref) for the struts) and their residuals g = F(x) − x take the
relaxed step x + w g, Anderson-mixed over the last few steps (`_anderson`): a secant solve of F(x) = x
that a warm start carries on to the nearby model's solve.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from hiscli.model.vehicle import CircuitModel, Vehicle

C_REF = 1e3  # N s/m: the scale on which friction's equivalent damping is compared while iterating
ANDERSON_DEPTH = 3  # iterations each frequency's Anderson mixing looks back on (`fixed_point`; 0: plain)
# the mixed iteration stops at this fraction of `tol`: a plain step's geometric overshoot leaves its error
# well below tol, a mixed one's need not, and the finite differences of a fit difference those errors
MIXED_MARGIN = 0.1


def congruence(X: np.ndarray, P: np.ndarray, Q: np.ndarray | None = None) -> np.ndarray:
    """Pᵀ X Q for a stack X (n, k, k) and constant P (k, i), Q (k, j), as two BLAS products."""
    Q = P if Q is None else Q
    n, k, _ = X.shape
    XQ = (X.reshape(n * k, k) @ Q).reshape(n, k, Q.shape[1])  # X Q
    return (np.swapaxes(XQ, 1, 2).reshape(-1, k) @ P).reshape(n, Q.shape[1], P.shape[1]).swapaxes(1, 2)


def chamber_impedance(v: Vehicle, s: np.ndarray) -> np.ndarray:
    """Z′(s) (n, nchamber, nchamber): chamber pressures from piston outflows, with the chamber admittances."""
    nch = len(v.chambers)
    Z = np.zeros((s.size, nch * nch), dtype=complex)
    Z[:, [k * nch + m for c in v.circuits for k in c.chambers for m in c.chambers]] = v._impedances(s)
    Z = Z.reshape(s.size, nch, nch)
    if v.chamber_admittance is None:
        return Z
    return np.linalg.solve(np.eye(nch) + Z @ v.chamber_admittance(s, v), Z)


def _mounts(v: Vehicle, order: tuple[int, ...] | None = None) -> tuple:
    """The mounted stations' constants, the dof in `order`: their indices, the selector R (None: every
    station), body points P_m, Ŵ = E + R P_m, vec P_iᵀ P_i per mounted station, the mount masses (kg)."""
    key = ("mounts", order)
    if key not in v._cache:
        idx = [i for i, k in enumerate(v.strut_mount) if k is not None]
        every = idx == list(range(len(v.stations)))
        R = None if every else np.eye(len(v.stations))[:, idx]
        Pm = v._ordered("P", order)[idx]
        W = v._ordered("E", order) + (Pm if every else R @ Pm)
        pp = (Pm[:, :, None] * Pm[:, None, :]).reshape(len(idx), -1)
        mass = np.zeros(len(idx)) if v.mount_mass is None else np.asarray(v.mount_mass, dtype=float)[idx]
        v._cache[key] = (idx, R, Pm, W, pp, mass)
    return v._cache[key]


def strut_terms(v: Vehicle, s: np.ndarray, order: tuple[int, ...] | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """The hydraulic struts' part of B(s) (n, ndof, ndof), through the mounts if any, and the map
    (n, nstation, ndof) from y to the strut compressions (module docstring), the dof in `order`."""
    Kc = s[:, None, None] * congruence(chamber_impedance(v, s), v.S)
    if all(k is None for k in v.strut_mount):
        E = v._ordered("E", order)
        return congruence(Kc, E), np.broadcast_to(E, s.shape + E.shape)
    idx, R, Pm, W, pp, mass = _mounts(v, order)
    mounts = {id(v.strut_mount[i]): v.strut_mount[i] for i in idx}
    if len(mounts) == 1:  # one mount at every strut: evaluated once
        km = np.broadcast_to(np.broadcast_to(v.strut_mount[idx[0]](s), s.shape)[:, None], (s.size, len(idx)))
    else:
        k_of = {key: np.broadcast_to(f(s), s.shape) for key, f in mounts.items()}
        km = np.stack([k_of[id(v.strut_mount[i])] for i in idx], axis=1)  # (n, nm)
    nd, nm = W.shape[1], len(idx)
    L_yy = congruence(Kc, W) + (km @ pp).reshape(s.size, nd, nd)
    KcR = Kc if R is None else Kc[:, :, idx]
    L_yz = -np.swapaxes(KcR, 1, 2).reshape(-1, Kc.shape[1]) @ W  # −(Ŵᵀ K_c R)ᵀ, rows per node
    L_zy = L_yz.reshape(s.size, nm, nd) - km[:, :, None] * Pm[None]  # Λ_zy = −Rᵀ K_c Ŵ − K_m P_m
    L_zz = (KcR if R is None else KcR[:, idx]).copy()
    k = np.arange(nm)
    L_zz[:, k, k] += km + (s**2)[:, None] * mass
    z_of_y = -np.linalg.solve(L_zz, L_zy)
    H = L_yy + np.swapaxes(L_zy, 1, 2) @ z_of_y
    return H, W[None] - (z_of_y if R is None else R @ z_of_y)


def circuit_flows(v: Vehicle, s: np.ndarray, circuit: CircuitModel, q: np.ndarray) -> dict:
    """Flows inside one circuit for chamber outflows q (n, n_c): the junction pressure, the accumulator's
    inflow and each branch's valve flow (n, n_c; 0 for a branch without valves)."""
    ia, b, det, Y, Za = v._factors(s, circuit, {})
    p_j = np.sum(det * ia * q, axis=1) / Y
    rows = v.valve_rows(s, circuit)
    if rows is None:
        valves = np.zeros_like(q)
    else:  # chamber to the first valve: the valve's flow is the flow leaving it
        p = ia * (p_j[:, None] - b * q)  # chamber pressures p_k = (p_J − b_k q_k)/a_k
        valves = rows[:, :, 0] * p + rows[:, :, 1] * q
    return {"junction_pressure": p_j, "accumulator": p_j / Za, "valves": valves}


# --- describing functions ---------------------------------------------------------------------------------

def solve_driven(v: Vehicle, s: np.ndarray, driven: int, strut_damping: np.ndarray | None = None):
    """y (n, ndof) per unit displacement of DOF `driven`, the others solved, Y_r = −B_rr⁻¹ B_r,d; and the
    compressions' map."""
    B, P = v.assemble(s, strut_damping)
    rest = [i for i in range(B.shape[1]) if i != driven]
    y = np.empty((s.size, B.shape[1]), dtype=complex)
    y[:, driven] = 1.0
    y[:, rest] = np.linalg.solve(B[:, rest][:, :, rest], -B[:, rest, driven:driven + 1])[:, :, 0]
    return y, P


@dataclass
class Step:
    """One iteration's response and the element amplitudes it implies (computed once, when asked); `held`:
    the dof a drive holds (their mean displacement 0)."""

    car: Vehicle  # the model without describing functions
    model: Vehicle  # the model at the current describing functions
    s: np.ndarray
    omega: np.ndarray
    y: np.ndarray
    P: np.ndarray
    amplitude: float
    held: tuple = ()
    _flows: dict = field(default_factory=dict)

    def chamber_flows(self) -> np.ndarray:
        """Chamber outflows into the circuits q = S s ĉ (n, nchamber), less what the admittances take."""
        c = np.einsum("nij,nj->ni", self.P, self.y) * self.amplitude  # strut compressions (complex, m)
        q = (c @ self.car.S.T) * self.s[:, None]
        if self.car.chamber_admittance is not None:
            p = np.einsum("nij,nj->ni", chamber_impedance(self.model, self.s), q)
            q = q - np.einsum("nij,nj->ni", self.car.chamber_admittance(self.s, self.car), p)
        return q

    def flows(self, k: int) -> dict:
        """`circuit_flows` of circuit k at this step's chamber flows."""
        if k not in self._flows:
            if "q" not in self._flows:
                self._flows["q"] = self.chamber_flows()
            c = self.model.circuits[k]
            self._flows[k] = circuit_flows(self.model, self.s, c, self._flows["q"][:, list(c.chambers)])
        return self._flows[k]


@dataclass
class _Scales:
    """Multipliers per key over the axis, compared relatively and iterated as one array (`coords`, `set`)."""

    values: dict[str, np.ndarray]
    active: bool = True

    def change(self, new: dict) -> np.ndarray:
        out = np.zeros(next(iter(self.values.values())).shape)
        for k, val in new.items():
            out = np.maximum(out, np.abs(val - self.values[k]) / np.abs(self.values[k]))
        return out

    def coords(self, new: dict | None = None) -> np.ndarray:
        """The iterated coordinates (n, nkey): the multipliers themselves (`new`'s, else the current)."""
        d = self.values if new is None else new
        return np.stack([d[k] for k in self.values], axis=1)

    def set(self, x: np.ndarray) -> None:
        self.values = {k: x[:, i].copy() for i, k in enumerate(self.values)}

    @staticmethod
    def valid(x: np.ndarray) -> np.ndarray:
        return np.all(x > 0.0, axis=1)


@dataclass
class _GasScales(_Scales):
    """The gas spring's first-harmonic stiffness per circuit over the linear n p_m/V_m: r(ε̄)(V_m/V̄)^(n₀+1),
    at the accumulator's volume swing ε̄ = |q_acc/s|/V̄ about its mean gas volume V̄ (`mean_gas_volumes`);
    n₀ is the gas index at rest (the quasi-static process: 1 where heat flows, n where none does)."""

    eps_max: float = 0.0
    mean_pressure: dict = field(default_factory=dict)  # circuit -> the gas's mean pressure rise (Pa, per ω)

    def target(self, step: Step) -> dict:
        from hiscli.model.describing import gas_law_df, gas_law_mean

        circuits = step.car.circuits
        eps = {c.name: np.abs(step.flows(k)["accumulator"] / step.s) / c.accumulator.mean_volume
               for k, c in enumerate(circuits)}
        ratio = mean_gas_volumes(step, eps)
        out, self.mean_pressure, self.eps_max = {}, {}, 0.0
        for c in circuits:
            acc, e, x = c.accumulator, eps[c.name] * ratio[c.name], ratio[c.name]
            n, n0 = acc.polytropic_index, acc.index_at_rest
            out[c.name] = gas_law_df(e, n) * x ** (n0 + 1.0)
            self.mean_pressure[c.name] = acc.mean_pressure_abs * (x**n0 * gas_law_mean(e, n) - 1.0)
            self.eps_max = max(self.eps_max, float(e.max()))
        return out


def mean_gas_volumes(step: Step, eps: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    r"""V_m/V̄ per circuit and frequency: the mean gas volume that the oscillation itself sets.

    The gas pressure p = p_m (V_m/V)^n averages above p_m over a cycle at a fixed mean volume, by m(ε)
    (`describing.gas_law_mean`).  The rise
    δp_c = p_m,abs (m(ε_c) − 1) acts on every chamber of circuit c, a mean force −Gᵀ δp on the mechanics,
    and the static stiffness (springs, tyres, the gas springs: B(0), the drive held at its mean) moves
    them by ȳ = −B(0)⁻¹ Gᵀ δp, which takes V̄_c = V_m − Σ_{i∈c} (G ȳ)_i of gas volume.  Unequal circuits
    rise unequally: a mean roll that an equal-circuit first-harmonic model has not got (circuit A at 181
    cm³ against B's 241: its model error at 25 bar χ²/n 10.6 → 0.85 against the rig)."""
    from hiscli.model.describing import gas_law_mean

    car = step.car
    dp = np.zeros((step.s.size, len(car.chambers)))
    for c in car.circuits:
        acc = c.accumulator
        rise = acc.mean_pressure_abs * (gas_law_mean(eps[c.name], acc.polytropic_index) - 1.0)
        dp[:, list(c.chambers)] = rise[:, None]
    free, B0 = _static(car, step.held)
    y = np.zeros((step.s.size, len(car.dof)))
    y[:, free] = np.linalg.solve(B0, -(dp @ car.G)[:, free].T).T
    q = y @ car.G.T  # the chambers' mean outflows: liquid into the accumulators
    vm = {c.name: c.accumulator.mean_volume for c in car.circuits}
    return {c.name: vm[c.name] / (vm[c.name] - q[:, list(c.chambers)].sum(axis=1)) for c in car.circuits}


def _static(car: Vehicle, held: tuple) -> tuple[list[int], np.ndarray]:
    """The free dof (all but `held`, the driven ones) and B(0) on them (`Vehicle.static_stiffness`), cached
    on the model."""
    key = ("static", held)
    if key not in car._cache:
        free = [i for i in range(len(car.dof)) if i not in held]
        car._cache[key] = (free, car.static_stiffness()[np.ix_(free, free)])
    return car._cache[key]


@dataclass
class _ValveScales(_Scales):
    """k_eq/k_v per branch: the `valve_df` hooks at each branch's valve flow amplitude (product of all)."""

    fns: tuple = ()

    def target(self, step: Step) -> dict:
        circuits = step.car.circuits
        valves = np.concatenate([np.abs(step.flows(k)["valves"]) for k in range(len(circuits))], axis=1)
        dfs = [f(valves.T.reshape(-1)).reshape(valves.shape[1], -1) for f in self.fns]  # every branch at once
        df = dfs[0] if len(dfs) == 1 else np.prod(dfs, axis=0)
        return dict(zip([c.branch_key(j) for c in circuits for j in range(len(c.chambers))], df, strict=True))


@dataclass
class _StrutDamping:
    """Equivalent viscous damping (n, nstation) across the struts: the sum of the `strut_df` hooks at the
    suspension deflection amplitudes |E y| X.  Compared and relaxed as φ = c/(c + c_ref) ∈ [0, 1), so that
    a stuck strut is φ → 1."""

    c: np.ndarray
    active: bool = True
    fns: tuple = ()

    @property
    def damping(self) -> np.ndarray | None:
        return self.c if self.active else None

    def target(self, step: Step) -> np.ndarray:
        delta = np.abs(np.einsum("ij,nj->ni", step.car.E, step.y)) * step.amplitude
        return sum(f(step.omega[:, None], delta) for f in self.fns)

    def change(self, new: np.ndarray) -> np.ndarray:
        return np.max(np.abs(new / (new + C_REF) - self.c / (self.c + C_REF)), axis=1)

    def coords(self, new: np.ndarray | None = None) -> np.ndarray:
        c = self.c if new is None else new
        return c / (c + C_REF)

    def set(self, phi: np.ndarray) -> None:
        phi = np.minimum(phi, 1.0 - 1e-12)
        self.c = C_REF * phi / (1.0 - phi)

    @staticmethod
    def valid(phi: np.ndarray) -> np.ndarray:
        return np.all(phi >= 0.0, axis=1)


def _describing_functions(v: Vehicle, n: int, start: dict | None):
    """The gas law's (per circuit), the valves' (per branch) and the struts' describing functions, at their
    linear values or warm-started from `start` (the `info` of a response of a nearby model, same axis)."""
    hyd = bool(v.circuits)
    gas = _GasScales({c.name: np.ones(n) for c in v.circuits}, active=hyd)
    valve = _ValveScales({c.branch_key(k): np.ones(n) for c in v.circuits for k in range(len(c.chambers))},
                         active=hyd and bool(v.valve_df), fns=v.valve_df)
    strut = _StrutDamping(np.zeros((n, len(v.stations))), active=bool(v.strut_df), fns=v.strut_df)
    warm = start is not None and start.get("gas_scale") and start["gas_scale"].keys() == gas.values.keys()
    if warm and all(len(x) == n for x in start["gas_scale"].values()):
        # warm start only the elements this model has (a linear valve keeps its scale of 1)
        gas.values = {k: x.copy() for k, x in start["gas_scale"].items()}
        if valve.active:
            valve.values = {k: x.copy() for k, x in start["valve_scale"].items()}
        if strut.active:
            strut.c = start["strut_damping"].copy()
    return gas, valve, strut


def _with_scales(v: Vehicle, valve: _ValveScales, gas: _GasScales) -> Vehicle:
    if not v.circuits:
        return v
    # linear valves carry no scale: their branches are the cached linear ones (`system.branch_transfer`)
    out = replace(v, valve_scale=dict(valve.values) if valve.active else {}, gas_scale=dict(gas.values))
    # what the describing functions leave alone: B's constant matrices, the geometry
    kept = ("stack", "E", "P", "G", "alike", "valves", "mounts")
    out._cache.update({k: x for k, x in v._cache.items() if k[0] in kept})
    out.__dict__.update({k: v.__dict__[k] for k in ("dof", "P", "W", "E", "S", "G", "M", "C", "K")
                         if k in v.__dict__})
    return out


def response(v: Vehicle, omega: np.ndarray, driven: int, amplitude: float | None = None, tol: float = 1e-6,
             max_iter: int = 400, relax: float = 0.5, start: dict | None = None):
    """(y (n, ndof) per unit displacement of DOF `driven`, the model it was solved on, info, the compressions'
    map), with the describing functions at the drive amplitude iterated to a fixed point (module
    docstring).  Once converged, the response returned is the one the last targets came from (its
    describing functions within `tol` of them), not solved again."""
    omega = np.asarray(omega, dtype=float).reshape(-1)
    s = 1j * omega
    return fixed_point(v, omega, lambda model, damping: solve_driven(model, s, driven, damping), amplitude,
                       tol=tol, max_iter=max_iter, relax=relax, start=start, held=(driven,))


def road_response(v: Vehicle, omega: np.ndarray, gains: np.ndarray, amplitude: float | None = None,
                  **kw):
    """`response` for posts moving as gains (n, n_station) × a reference displacement r (a four-post rig's
    drive pattern): B(s) y = F̄(s) g r, y per unit r (n, ndof)."""
    omega = np.asarray(omega, dtype=float).reshape(-1)
    s = 1j * omega
    f = np.einsum("nds,ns->nd", v.road_forcing(s), np.broadcast_to(gains, (omega.size, len(v.stations))))

    def solve(model: Vehicle, damping):
        B, P = model.assemble(s, damping)
        return np.linalg.solve(B, f[:, :, None])[:, :, 0], P

    return fixed_point(v, omega, solve, amplitude, **kw)


def fixed_point(v: Vehicle, omega: np.ndarray, solve, amplitude: float | None, tol: float = 1e-6,
                max_iter: int = 400, relax: float = 0.5, start: dict | None = None, depth: int | None = None,
                held: tuple = ()):
    """The describing functions' fixed point: y = solve(model at the DFs, strut damping), each DF's target
    from y, until every change is below `tol`.  Each step x⁺ = x + w g (g = target − x, w per frequency,
    halved where the change grows) is Anderson-mixed per frequency over the last `depth` iterations
    (`_anderson`; 0: the plain relaxation), except where the change grew, is already below `tol`, or the
    mixed step leaves the DFs' domain; mixed, it stops at `MIXED_MARGIN` tol.  `held`: the dof a drive holds
    (their mean 0 in the gas springs' static balance, `mean_gas_volumes`).  Returns (y, model, info, P)."""
    from hiscli.model.describing import EPS_MAX

    info = {"iterations": 0, "converged": np.ones(omega.shape, bool), "amplitude_m": amplitude}
    if amplitude is None or not v.circuits and not v.strut_df:
        y, P = solve(v, None)  # linear: no amplitudes to iterate
        return y, v, info, P
    s = 1j * omega
    gas, valve, strut = _describing_functions(v, omega.size, start)
    dfs = [df for df in (valve, gas, strut) if df.active]
    model = _with_scales(v, valve, gas)
    w = np.full(omega.size, relax)  # per-frequency relaxation, halved where the iteration oscillates
    prev = np.full(omega.size, np.inf)
    depth = ANDERSON_DEPTH if depth is None else depth
    layout = tuple((type(df).__name__, df.coords().shape) for df in dfs)  # what a secant's rows are
    cuts = np.cumsum([shape[1] for _, shape in layout])[:-1]  # each DF's columns of x
    history = _secant_of(start, layout, depth)
    tol = tol * MIXED_MARGIN if depth else tol
    for it in range(1, max_iter + 1):
        y, P = solve(model, strut.damping)
        step = Step(v, model, s, omega, y, P, amplitude, held)
        targets = [df.target(step) for df in dfs]
        change = np.zeros(omega.size)
        for df, new in zip(dfs, targets, strict=True):
            change = np.maximum(change, df.change(new))
        info.update(iterations=it, converged=change < tol)
        if np.all(change < tol):
            break  # y is the response at these describing functions, each within tol of its target
        grew = change > prev
        w = np.where(grew, np.maximum(0.5 * w, 0.02), np.minimum(1.25 * w, relax))
        x = np.concatenate([df.coords() for df in dfs], axis=1)
        g = np.concatenate([df.coords(new) for df, new in zip(dfs, targets, strict=True)], axis=1) - x
        x_new = x + w[:, None] * g
        if depth:
            mixed, history = _anderson(x, g, w, x_new, history, depth, grew)
            valid = [df.valid(m) for df, m in zip(dfs, np.split(mixed, cuts, axis=1), strict=True)]
            ok = ~grew & (change >= tol) & np.all(valid, axis=0)
            x_new = np.where(ok[:, None], mixed, x_new)
        prev = change
        for df, xi in zip(dfs, np.split(x_new, cuts, axis=1), strict=True):
            df.set(xi)
        model = _with_scales(v, valve, gas)
    else:  # not converged: the response at the last relaxed describing functions
        y, P = solve(model, strut.damping)
    info.update(valve_scale=valve.values, gas_scale=gas.values, strut_damping=strut.c,
                max_gas_swing=gas.eps_max, gas_swing_valid=gas.eps_max < EPS_MAX,
                mean_pressure_rise=gas.mean_pressure)
    if history and history[2] is not None:
        info["secant"] = (layout, *history[2:])
    return y, model, info, P


def _secant_of(start: dict | None, layout: tuple, depth: int) -> tuple:
    """The mixing's history to begin with: the differences (ΔX, ΔG) a warm start's solve ended with (a
    nearby model's secant of F − I, its first step then mixed too), if its DFs are laid out alike."""
    sec = (start or {}).get("secant")
    if not depth or sec is None or sec[0] != layout:
        return ()
    return None, None, sec[1][:, :, -depth:].copy(), sec[2][:, :, -depth:].copy()


def _anderson(x: np.ndarray, g: np.ndarray, w: np.ndarray, step: np.ndarray, history: tuple, depth: int,
              reset: np.ndarray):
    r"""Anderson mixing per frequency of the iterates x (n, m) and their residuals g = F(x) − x:

        x⁺ = x + w g − (ΔX + w ΔG) γ,   (ΔGᵀ ΔG + λ I) γ = ΔGᵀ g   (per frequency, least squares),

    `step` the relaxed x + w g (the caller's), ΔX, ΔG (n, m, p) the differences of the last p ≤ `depth`
    iterates and residuals (the secant of F − I over the steps taken; for a linear F it ends within m + 1
    steps), λ = 1e-12 tr(ΔGᵀ ΔG) a ridge that keeps γ smooth where the differences are nearly dependent.
    Frequencies in `reset` forget their history.  `history` is (x, g, ΔX, ΔG) of the last call (() at
    first; x, g None: only a warm start's ΔX, ΔG); returns (x⁺, the new one)."""
    if not history:
        return step, (x, g, None, None)
    x0, g0, dX, dG = history

    def append(D, d):
        return d[:, :, None] if D is None else np.concatenate([D, d[:, :, None]], axis=2)[:, :, -depth:]

    if x0 is not None:  # else a warm start's differences, of a nearby model
        dX, dG = append(dX, x - x0), append(dG, g - g0)
    if reset.any():
        dX[reset], dG[reset] = 0.0, 0.0
    dGt = np.swapaxes(dG, 1, 2)
    A = dGt @ dG
    p = np.arange(A.shape[1])
    A[:, p, p] += 1e-12 * np.trace(A, axis1=1, axis2=2)[:, None] + 1e-300
    gamma = np.linalg.solve(A, dGt @ g[:, :, None])
    return step - ((dX + w[:, None, None] * dG) @ gamma)[:, :, 0], (x, g, dX, dG)


def junction_pressures(model: Vehicle, omega: np.ndarray, y: np.ndarray, P: np.ndarray) -> dict:
    """Each circuit's junction pressure per unit displacement of the response y (Pa/m, complex, over ω)."""
    s = 1j * np.asarray(omega, dtype=float)
    step = Step(model, model, s, omega, y, P, 1.0)
    return {c.name: step.flows(k)["junction_pressure"] for k, c in enumerate(model.circuits)}


# --- the effects' elements on a vehicle -------------------------------------------------------------------

def series_mount(fns) -> Callable[[np.ndarray], np.ndarray] | None:
    """The mounts k_m(s) of `fns` in series, 1/k = Σ 1/k_j (None: no mount)."""
    fns = tuple(fns)
    if not fns:
        return None
    if len(fns) == 1:
        return fns[0]
    return lambda s: 1.0 / sum(1.0 / f(s) for f in fns)


def with_elements(v: Vehicle, elements) -> Vehicle:
    """`v` with the effects' frequency-domain elements (`hiscli.effects.base.FDElement`) on its hooks: each
    element's `vehicle` change (the static ones: damping in the springs, bulk moduli, the gas process), then
    its mounts (in series) at every strut, their hardware mass at each node, its chamber admittance
    Y(s, v) (n, nchamber, nchamber), and its valve and strut describing functions."""

    def hooks(kind: str) -> list:
        return [getattr(e, kind) for e in elements if getattr(e, kind) is not None]

    for change in hooks("vehicle"):
        v = change(v)
    mount = series_mount(hooks("strut_mount"))
    struts = set(np.asarray(v.chamber_station).tolist())
    ys = hooks("chamber_admittance")
    admittance = (lambda s, car: sum(f(s, car) for f in ys)) if ys else v.chamber_admittance
    return replace(v, strut_mount=tuple(mount if i in struts else None for i in range(len(v.stations)))
                   if mount is not None else v.strut_mount,
                   mount_mass=np.full(len(v.stations), float(sum(hooks("mount_mass")))),
                   chamber_admittance=admittance, valve_df=v.valve_df + tuple(hooks("valve_df")),
                   strut_df=v.strut_df + tuple(hooks("strut_df")))
