r"""Nonlinear time-domain equations of the virtual four-post rig, for any vehicle topology, batched over runs.

Everything is about the static equilibrium (the weight, the springs' preload and the mean pressures' forces
cancel), SI, up positive.  Only the config is shared with the frequency-domain model (`hiscli.model`);
nothing here imports it.

Coordinates: c = [z, φ, (θ), z_w1 … z_wn] (c.g. bounce, roll about x with φ > 0 lifting the left side y > 0,
pitch about y with θ > 0 lowering the front x > 0, when the body has a pitch inertia; wheel displacements).
The body point above station i moves by z_b,i = z + y_i φ − x_i θ, the suspension (strut) compression is
δ_i = z_wi − z_b,i = e_iᵀ c.  Each post moves the tyre's road end by ξ_i = g_i r(t) (the drive pattern g
times the reference displacement r).

Mechanics

    M c̈ = −K c − C ċ + Σ_i e_wi (k_t,i ξ_i + c_t,i ξ̇_i) − Σ_k g_kᵀ p_k − Σ_i e_i f_i(δ̇_i) + f_push(t),
    M = diag(m_b, I_xx, [I_yy], m_u,i),  K = Σ k_s,i e_i e_iᵀ + k_t,i e_wi e_wiᵀ,  C likewise with c_s, c_t,

f_i the strut's dry friction (an effect's law: F tanh(δ̇/v_ε)), f_push a hand push at a body point.

Struts: barrel on the wheel, rod to the body; compression pushes oil out of the bore and draws it into the
annulus: the piston outflow of chamber k (station i, area A_k, sign s_k = +1 bore, −1 annulus) is
q_k = g_k ċ with g_k = s_k A_k e_iᵀ, and its pressure perturbation p_k acts on the mechanics as −g_kᵀ p_k
(power −p_k q_k).  A chamber in no circuit is vented (p = 0).

Hydraulics (line_model "rl": lines are series resistance + inertance; hose walls add no compliance).  Branch
k of circuit c runs from its chamber (compliance C_k = V_k/β) through its valves (Δp = k_v Q, or an effect's
law) and lines (R_k = Σ 128 μ l/(π d⁴), L_k = Σ ρ l/A) to the circuit's junction, which carries the
accumulator behind its valve k_v,acc:

    C_k ṗ_k = q_k − Q_k                                   (compressible chamber, C_k > 0: states p_k, Q_k)
    L_k Q̇_k = p_k − (r k_v,k + R_k) Q_k − Δv(Q_k) − p_J,c
    p_J,c = Δp_gas,c + k_v,acc,c Σ_{l∈c} Q_l,             Δp_gas,c = p_m,c ((V_m,c/V_c)^{n_c} − 1)
    V_c = V_m,c − Σ_{l∈c} (g_l c − C_l p_l)               (the oil that has entered the accumulator)

p_m, V_m absolute mean pressure and gas volume (V_m = V_0 p_0/p_m, isothermal charging), n the polytropic
index (gas_polytropic: its n), Δv the valves' excess over r k_v Q (valve_nonlinearity).  An incompressible
chamber (C_k = 0: no dead volume nor stroke) has Q_k = q_k and p_k = p_J,c + (r k_v + R_k) q_k + L_k q̇_k +
Δv(q_k): its inertance is an added mass g_kᵀ L_k g_k and its resistance a damping g_kᵀ R g_k.  A
compressible chamber needs inertance in its branch (a line), else its flow would be algebraic.

Effects (vehicle forms, every strut or circuit alike): coulomb_friction (f_i, and its viscous part across
the struts), structural_damping (added to c_s, c_t), valve_nonlinearity (Δv on every branch's valves),
gas_polytropic (n; with τ a gas temperature ϑ_c per circuit, ϑ̇ = −(n − 1)(1 + ϑ) V̇/V − (n/τ) ϑ and
p_gas = p_m (V_m/V)(1 + ϑ), the effect's own law), top_mount_compliance: a rod-end node z_i per station
(mass m_mount, the half-car rig's fallback when it has none at all) with the cylinder on the strut
compression δ_i = z_wi − z_i (chamber flows, friction) and the mount k_m, c_m (+ η k_m/ω_ref) on
z_i − z_b,i; the coil spring and damper stay on z_wi − z_b,i.  fluid_compliance (β_e): each branch's node
moves to the middle of its lines with C_k = (chamber + line volume)/β_e, the valves and half the lines
(L/2, R/2) on the chamber's side in series with the piston flow (an added mass and damping, as an
incompressible chamber's), the other half between the node and the junction (the half-car rig's T-section).

Form: the descriptor system M_X Ẋ = A_X X + B_X u + Γ φ(J X + j0) + G_f f_push over X = [c, ċ, p, Q, (ϑ)]
(p, Q of the compressible branches) and u = [r, ṙ, r̈] is solved for Ẋ once, at build time:
Ẋ = A X + B_u u + F φ(J X + j0) + force_map f_push, the Lur'e form of the half-car rig (`hiscli.rig.system`),
integrated by the same batched RK4/ETDRK4 (`hiscli.rig.stepping.plan_steps`).  Nonlinear blocks: the gas
law on w_c = V_c/V_m,c, the valves' excess on the branch flows, the struts' friction on δ̇.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hiscli.errors import InputError
from hiscli.rig.assembly import _Descriptor, _friction, _gas_law
from hiscli.rig.physical import RigOptions
from hiscli.rig.post.setup import PostSetup
from hiscli.rig.system import RigSystem


@dataclass
class Kinematics:
    """Over the coordinates (`PostSetup.coords`): P (nst, nc) body points, Wm wheels, E = Wm − P suspension
    deflections (springs, dampers), S strut (cylinder) compressions (E, or wheel − rod node with mounts),
    H mount deflections (node − body point; None without mounts), G (nchamber, nc) piston outflows."""

    P: np.ndarray
    Wm: np.ndarray
    E: np.ndarray
    S: np.ndarray
    H: np.ndarray | None
    G: np.ndarray


def kinematics(setup: PostSetup) -> Kinematics:
    n, nb, nc = len(setup.stations), setup.n_body, len(setup.coords)
    P = np.zeros((n, nc))
    P[:, 0], P[:, 1] = 1.0, setup.y
    if setup.has_pitch:
        P[:, 2] = -setup.x
    Wm = np.zeros_like(P)
    Wm[np.arange(n), nb + np.arange(n)] = 1.0
    E = Wm - P
    S, H = E, None
    if setup.mounted:
        Zn = np.zeros_like(P)
        Zn[np.arange(n), nb + n + np.arange(n)] = 1.0
        S, H = Wm - Zn, Zn - P
    G = (setup.chamber_sign * setup.chamber_area)[:, None] * S[setup.chamber_station]
    return Kinematics(P, Wm, E, S, H, G)


def mount_damping(setup: PostSetup, mount_loss_omega: float | None) -> float:
    """The mounts' viscous damping in A, N s/m: c_m (+ η k_m/ω_ref when ω_ref is given); 0 without mounts."""
    if not setup.mounted:
        return 0.0
    k_m, c_m, eta = setup.law.mount
    return c_m + (eta * k_m / mount_loss_omega if eta > 0 and mount_loss_omega else 0.0)


def mechanical_matrices(
    setup: PostSetup, kin: Kinematics, opts: RigOptions, mount_loss_omega: float | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M, K, C of the body, wheels, springs, dampers and tyres, the effects' viscous strut damping and the
    mounts (k_m, c_m (+ η k_m/ω_ref when `mount_loss_omega` is given) across H; node mass m_mount)."""
    E, Wm, Sx = kin.E, kin.Wm, kin.S[setup.strut_station]
    body = [setup.body_mass, setup.roll_inertia] + ([setup.pitch_inertia] if setup.has_pitch else [])
    nodes = [opts.mount_node_mass + setup.law.mount_mass] * len(setup.stations) if setup.mounted else []
    M = np.diag(np.concatenate([body, setup.unsprung_mass, nodes]))
    K = E.T @ (setup.spring_stiffness[:, None] * E) + Wm.T @ (setup.tyre_stiffness[:, None] * Wm)
    C = E.T @ (setup.spring_damping[:, None] * E) + Wm.T @ (setup.tyre_damping[:, None] * Wm)
    C = C + setup.law.strut_damping * Sx.T @ Sx
    if setup.mounted:
        K = K + setup.law.mount[0] * kin.H.T @ kin.H
        C = C + mount_damping(setup, mount_loss_omega) * kin.H.T @ kin.H
    return M, K, C


@dataclass
class PostSystem(RigSystem):
    """The post rig's Lur'e system: `RigSystem`'s right-hand side, linearisation and step planning, with the
    vehicle's observers (states [c, ċ, p, Q, (ϑ)]; `gas_args` where the gas block's arguments sit)."""

    kin: Kinematics | None = None
    branch_index: dict | None = None  # circuit c -> [(chamber, state index of Q or None)]

    def gas_pressure(self, x: np.ndarray, u: np.ndarray | None) -> np.ndarray | None:
        """Δp_gas,c = p_gas,c − p_m,c per circuit (batch, ncircuit)."""
        if self.gas_args is None:
            return None
        a = x @ self.J[self.gas_args].T + self.j0[self.gas_args]
        pm = np.array([c.mean_pressure_abs for c in self.setup.circuits])
        if self.setup.law.gas_thermal_time_constant is not None:  # a = [w, ϑ]
            nc = pm.size
            return pm * ((1.0 + a[:, nc:]) / a[:, :nc] - 1.0)
        n = np.array([c.polytropic_index for c in self.setup.circuits])
        return pm * (a ** (-n) - 1.0)

    def circuit_pressure(self, x: np.ndarray, u: np.ndarray | None) -> np.ndarray | None:
        """Each junction's pressure perturbation p_J,c (batch, ncircuit)."""
        gas = self.gas_pressure(x, u)
        if gas is None:
            return None
        k_acc = np.array([c.accumulator_valve_loss for c in self.setup.circuits])
        return gas + (x @ self.inflow[0].T) * k_acc


def build_post_system(
    setup: PostSetup, options: RigOptions | None = None, mount_loss_omega: float | None = None
) -> PostSystem:
    """Assemble the descriptor equations of `setup` (module docstring) and solve them for Ẋ.

    `mount_loss_omega` (rad/s) turns a mount loss factor η into the viscous η k/ω_ref; with None it is
    supplied per run through `make_rhs(mount_damping_extra=...)` (A1: the mount deflections' damping)."""
    opts = options or RigOptions()
    kin = kinematics(setup)
    nd = len(setup.coords)
    M, K, C = mechanical_matrices(setup, kin, opts, mount_loss_omega)
    comp = [b for c in setup.circuits for b in c.branches if b.compliance > 0]
    for b in comp:
        if b.sides()[1][0] <= 0:
            raise InputError(f"circuits: {setup.chambers[b.chamber]}", "a compressible chamber (dead volume "
                             "or stroke) needs a line (inertance) in its branch on the post rig")
    thermal = bool(setup.circuits) and setup.law.gas_thermal_time_constant is not None
    n = 2 * nd + 2 * len(comp) + (len(setup.circuits) if thermal else 0)
    v = slice(nd, 2 * nd)
    d = _Descriptor(MX=np.eye(n), AX=np.zeros((n, n)))
    d.AX[:nd, v] = np.eye(nd)
    Mv, Cv, N_all, inflow, branch_index = _branch_rows(setup, kin, d, M.copy(), C.copy(), nd, len(comp))
    info: dict = {}
    if setup.mounted:  # a node with no mass at all (compressible chambers): the half-car rig's fallback
        zi = np.arange(nd - len(setup.stations), nd)
        if np.linalg.eigvalsh(Mv[np.ix_(zi, zi)]).min() < 1e-6:
            Mv[zi, zi] += opts.mount_node_mass_fallback
            info["mount_node_mass_added"] = opts.mount_node_mass_fallback
    d.MX[v, v] = Mv
    d.AX[v, :nd] = -K
    d.AX[v, v] += -Cv
    gas_args = _gas_block(setup, d, N_all, inflow, nd, n) if setup.circuits else None
    _valve_block(setup, d, kin, branch_index, nd, n)
    _friction_block(setup, opts, d, kin, nd, n)
    J, j0, GX, blocks = d.nonlinear()
    Minv = np.linalg.inv(d.MX)
    n_out = len(setup.dof)  # forces on and accelerations of the body and wheels (not the nodes)
    Gy = np.zeros((n, n_out))
    Gy[nd : nd + n_out] = np.eye(n_out)
    A1X = np.zeros((n, n))
    if setup.mounted:
        A1X[v, v] = -kin.H.T @ kin.H
    names = ([f"pos:{q}" for q in setup.coords] + [f"vel:{q}" for q in setup.coords]
             + [f"{w}:{setup.chambers[b.chamber]}" for w in ("P", "Q") for b in comp]
             + ([f"gas_temp:{c.name}" for c in setup.circuits] if thermal else []))
    return PostSystem(
        setup=setup, options=opts, state_names=names, prescribed=[], A=Minv @ d.AX, Bu=np.zeros((n, 3)),
        F=Minv @ GX, J=J, Ju=np.zeros((J.shape[0], 3)), j0=j0, blocks=blocks, A1=Minv @ A1X,
        B1=np.zeros((n, 3)), force_map=Minv @ Gy, out_x=Gy.copy(), out_u=np.zeros((3, n_out)),
        gas_args=gas_args, inflow=(inflow, np.zeros((len(setup.circuits), 3))), kin=kin,
        branch_index=branch_index, mount_damping=mount_damping(setup, mount_loss_omega),
        info={**info, "descriptor": (d.MX, d.AX, GX)},
    )


def _branch_rows(setup: PostSetup, kin: Kinematics, d: _Descriptor, Mv, Cv, nd: int, nq: int):
    """Every branch into the descriptor: its chamber's side on the pistons (added mass L_a g gᵀ, damping
    R_a g gᵀ), its node (C ṗ = q − Q, L_b Q̇ = p − R_b Q − p_J) and the junction's valve k_v,acc.  Returns
    the mechanics' M, C, the rows of each accumulator's volume U_c = N X and inflow ṅ_c, and per circuit
    [(chamber, index of Q or None)]."""
    n, v, iP, iQ = d.MX.shape[0], slice(nd, 2 * nd), 2 * nd, 2 * nd + nq
    r = setup.law.valve_slope if setup.law.valve_excess is not None else 1.0
    N_all = np.zeros((len(setup.circuits), n))
    inflow = np.zeros((len(setup.circuits), n))
    branch_index: dict = {}
    k = 0
    for ci, c in enumerate(setup.circuits):
        branch_index[c.name] = []
        for b in c.branches:
            g = kin.G[b.chamber]
            N_all[ci, :nd] += g
            (La, Ra, va), (Lb, Rb, vb) = b.sides()
            Mv += La * np.outer(g, g)  # the chamber's side: in series with the piston flow q = g ċ
            Cv += (Ra + (r * b.valve_loss if va else 0.0)) * np.outer(g, g)
            if b.compliance > 0:
                p_i, q_i = iP + k, iQ + k
                d.MX[p_i, p_i], d.MX[q_i, q_i] = b.compliance, Lb
                d.AX[v, p_i] = -g  # the node pressure on the pistons
                d.AX[p_i, v], d.AX[p_i, q_i] = g, -1.0
                d.AX[q_i, p_i], d.AX[q_i, q_i] = 1.0, -(Rb + (r * b.valve_loss if vb else 0.0))
                N_all[ci, p_i] = -b.compliance
                inflow[ci, q_i] = 1.0
                branch_index[c.name].append((b.chamber, q_i))
                k += 1
            else:
                inflow[ci, v] += g
                branch_index[c.name].append((b.chamber, None))
        # the junction pressure acts where the flows enter (−g_kᵀ on ċ, −1 on Q rows): p_J,c ∋ k_acc ṅ_c
        d.AX -= c.accumulator_valve_loss * np.outer(inflow[ci], inflow[ci])
    return Mv, Cv, N_all, inflow, branch_index


def with_drive(system: PostSystem, patterns: np.ndarray) -> PostSystem:
    """The system driven by the posts, ξ_i = g_i r, for one or more drive patterns g (P, nstation) batched
    together: u = [r, ṙ, r̈, then per pattern p: r_p, ṙ_p] (a run of pattern p has r_p = r, the others 0), the
    forcing Σ_p Σ_i e_wi g_p,i (k_t,i r_p + c_t,i ṙ_p).  `drive_inputs` maps u = [r, ṙ, r̈] to these."""
    from dataclasses import replace

    s, kin = system.setup, system.kin
    g = np.atleast_2d(np.asarray(patterns, dtype=float))
    nd, n = len(s.coords), system.n_states
    BX = np.zeros((n, 3 + 2 * g.shape[0]))
    for p, gp in enumerate(g):
        BX[nd : 2 * nd, 3 + 2 * p] = kin.Wm.T @ (s.tyre_stiffness * gp)
        BX[nd : 2 * nd, 4 + 2 * p] = kin.Wm.T @ (s.tyre_damping * gp)
    m = BX.shape[1]
    Minv = np.linalg.inv(system.info["descriptor"][0])
    return replace(
        system,
        Bu=Minv @ BX,
        Ju=np.zeros((system.J.shape[0], m)),
        B1=np.zeros((n, m)),
        out_u=np.zeros((m, len(s.dof))),
        inflow=(system.inflow[0], np.zeros((system.inflow[0].shape[0], m))),
        info={**system.info, "patterns": g},
    )


def drive_inputs(run_pattern: np.ndarray, n_patterns: int):
    """inputs(u (m, k, 3), idx) -> (m, k, 3 + 2P): each run's [r, ṙ] in its pattern's block (`with_drive`)."""

    def inputs(u: np.ndarray, idx: np.ndarray) -> np.ndarray:
        out = np.zeros(u.shape[:-1] + (3 + 2 * n_patterns,))
        out[..., :3] = u
        cols = 3 + 2 * run_pattern[idx]
        k = np.arange(idx.size)
        out[..., k, cols] = u[..., 0]
        out[..., k, cols + 1] = u[..., 1]
        return out

    return inputs


def _gas_block(
    setup: PostSetup, d: _Descriptor, N_all: np.ndarray, inflow: np.ndarray, nd: int, n: int
) -> slice:
    """Δp_gas,c = p_m((V_m/V)^n − 1) on w_c = V_c/V_m,c = 1 − N_c X/V_m,c, acting at every junction where
    the flows enter (Σ g_k on ċ for incompressible branches, the Q rows).  With a thermal time constant τ
    (gas_polytropic) the gas temperatures ϑ_c (the last states) follow the effect's law,
    ϑ̇ = −(n − 1)(1 + ϑ) V̇/V − (n/τ) ϑ and p_gas = p_m (V_m/V)(1 + ϑ); the block's arguments are then
    [w, ϑ, ṅ] and the returned slice covers w and ϑ."""
    nc = len(setup.circuits)
    Vm = np.array([c.mean_gas_volume for c in setup.circuits])
    pm = np.array([c.mean_pressure_abs for c in setup.circuits])
    rows, gamma = -N_all / Vm[:, None], -inflow.T.copy()
    law = setup.law
    if law.gas_thermal_time_constant is None:
        idx = np.array([c.polytropic_index for c in setup.circuits])
        return d.add_block(rows, np.ones(nc), gamma, _gas_law(pm, idx))
    iT = n - nc
    t_rows = np.zeros((nc, n))
    t_rows[:, iT:] = np.eye(nc)
    g_t = np.zeros((n, nc))
    g_t[iT:] = np.eye(nc)
    d.AX[iT:, iT:] = -(law.gas_index / law.gas_thermal_time_constant) * np.eye(nc)
    args = d.add_block(
        np.vstack([rows, t_rows, inflow]),
        [1.0] * nc + [0.0] * (2 * nc),
        np.hstack([gamma, g_t]),
        law.gas_thermal_law(pm, Vm, law.gas_index),
    )
    return slice(args.start, args.start + 2 * nc)


def _valve_block(
    setup: PostSetup, d: _Descriptor, kin: Kinematics, branch_index: dict, nd: int, n: int
) -> None:
    """The valves' excess Δv(Q) beyond r k_v Q on every branch flow (valve_nonlinearity)."""
    law = setup.law
    if law.valve_excess is None or law.valve_slope >= 1.0:
        return
    branches = [
        (b, q) for c in setup.circuits for b, (_, q) in zip(c.branches, branch_index[c.name], strict=True)
    ]
    rows, gamma = np.zeros((len(branches), n)), np.zeros((n, len(branches)))
    for j, (b, q) in enumerate(branches):
        if not b.sides()[0][2]:  # the valve on the node's junction side: on Q
            rows[j, q], gamma[q, j] = 1.0, -1.0
        else:  # on the piston flow
            rows[j, nd : 2 * nd] = kin.G[b.chamber]
            gamma[nd : 2 * nd, j] = -kin.G[b.chamber]
    k_ex = np.array([b.valve_loss for b, _ in branches]) * (1.0 - law.valve_slope)
    d.add_block(rows, np.zeros(len(branches)), gamma, law.valve_excess(k_ex))


def _friction_block(
    setup: PostSetup, opts: RigOptions, d: _Descriptor, kin: Kinematics, nd: int, n: int
) -> None:
    """Dry friction across each strut, −e_i f(δ̇_i) (the effect's law, or F tanh(δ̇/v_ε))."""
    F = setup.law.strut_friction
    if F <= 0:
        return
    E = kin.S[setup.strut_station]
    rows, gamma = np.zeros((E.shape[0], n)), np.zeros((n, E.shape[0]))
    rows[:, nd : 2 * nd] = E
    gamma[nd : 2 * nd] = -E.T
    fn = (
        setup.law.strut_friction_law(F)
        if setup.law.strut_friction_law is not None
        else _friction(np.full(E.shape[0], F), opts.friction_velocity)
    )
    d.add_block(rows, np.zeros(E.shape[0]), gamma, fn)
