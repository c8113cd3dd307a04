"""Assembly of the virtual rig's equations (`hiscli.rig.equations`) into a `RigSystem`: the states' layout,
the kinematics, the mechanics, the hydraulics (lines, line compliance, bypasses, the gas and valve blocks),
friction, the nonlinear blocks as closures over their constants, and the reduction by the prescribed
coordinates."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hiscli.config.setup import CIRCUITS, S_CHAMBERS
from hiscli.effects.base import RigLaw
from hiscli.errors import InputError
from hiscli.rig.physical import COORDS, RigOptions, Setup
from hiscli.rig.system import RigSystem


@dataclass
class _Layout:
    """Where each group of states sits in X = [c, ċ, extras]: node pressures P and junction-side flows Q
    (line compliance), gas temperatures (thermal gas), bypass flows Q_b and moved volumes U_b."""

    coord_names: list[str]
    extra_names: list[str]
    compl: bool
    thermal: bool
    nb: int = 0
    nu: int = 0

    @property
    def nc(self) -> int:
        return len(self.coord_names)

    @property
    def n(self) -> int:
        return 2 * self.nc + len(self.extra_names)

    @property
    def vel(self) -> slice:
        return slice(self.nc, 2 * self.nc)

    @property
    def iP(self) -> int:
        return 2 * self.nc

    @property
    def iQ(self) -> int:
        return 2 * self.nc + 4

    @property
    def iT(self) -> int:
        return 2 * self.nc + (8 if self.compl else 0)

    @property
    def qb(self) -> slice:
        i = self.iT + (2 if self.thermal else 0)
        return slice(i, i + self.nb)

    @property
    def ub(self) -> slice:
        i = self.qb.stop
        return slice(i, i + self.nu)

    def names(self) -> list[str]:
        coords = self.coord_names
        return [f"pos:{c}" for c in coords] + [f"vel:{c}" for c in coords] + self.extra_names


@dataclass
class _Kinematics:
    """Spring elongations e_sl, e_sr (suspension) and e_w (tyres), strut compressions δ = W c and mount
    deflections H c = z − (y_v ± bθ) (zero without mounts), over the nc coordinates."""

    e_sl: np.ndarray
    e_sr: np.ndarray
    e_w: np.ndarray
    W: np.ndarray
    H: np.ndarray


@dataclass
class _Descriptor:
    """M_X Ẋ = A_X X + Γ φ(J X + j0), assembled block by block: each nonlinear block brings its argument
    rows, their offsets, its force columns and its law together (`add_block`)."""

    MX: np.ndarray
    AX: np.ndarray
    rows: list[np.ndarray] = field(default_factory=list)
    offsets: list[float] = field(default_factory=list)
    gammas: list[np.ndarray] = field(default_factory=list)
    laws: list[tuple] = field(default_factory=list)  # (fn, n_args, n_phi)

    def add_block(self, rows: np.ndarray, offsets, gamma: np.ndarray, fn) -> slice:
        """φ_k = fn(rows X + offsets) acting through the columns `gamma`; returns its argument slice."""
        start = sum(r.shape[0] for r in self.rows)
        self.rows.append(rows)
        self.offsets += list(offsets)
        self.gammas.append(gamma)
        self.laws.append((fn, rows.shape[0], gamma.shape[1]))
        return slice(start, start + rows.shape[0])

    def nonlinear(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list]:
        """J, j0, Γ and the blocks (fn, argument slice, φ slice)."""
        n = self.MX.shape[0]
        J = np.vstack(self.rows) if self.rows else np.zeros((0, n))
        GX = np.hstack(self.gammas) if self.gammas else np.zeros((n, 0))
        blocks, ia, ip = [], 0, 0
        for fn, na, nphi in self.laws:
            blocks.append((fn, slice(ia, ia + na), slice(ip, ip + nphi)))
            ia, ip = ia + na, ip + nphi
        return J, np.array(self.offsets, dtype=float), GX, blocks


def build_system(setup: Setup, options: RigOptions | None = None, prescribe_left_wheel: bool = False,
                 mount_loss_omega: float | None = None) -> RigSystem:
    """Assemble the descriptor equations of `setup` and reduce them to a `RigSystem`.

    `mount_loss_omega` (rad/s) turns a top-mount loss factor η into the viscous c = η k/ω_ref in A; with
    None the loss factor must be supplied per run through `make_rhs(mount_damping_extra=...)`.
    Steps: the state layout, the kinematics, the mechanics (M, C, K and the mounts), the hydraulics (line
    inertance and resistance, line compliance, bypasses, the gas and valve blocks), friction, and the
    reduction by the prescribed left wheel.
    """
    opts = options or RigOptions()
    law = setup.law
    mount = law.mount if setup.hydraulic else None  # (k, c, η)
    lay, bypass = _layout(setup, mount is not None)
    kin = _kinematics(setup.half_track, lay.nc, mount is not None)
    K, C, Mc, mount_c = _mechanics(setup, opts, kin, mount, mount_loss_omega)
    d = _Descriptor(MX=np.eye(lay.n), AX=np.zeros((lay.n, lay.n)))
    d.AX[:lay.nc, lay.vel] = np.eye(lay.nc)
    gas_args = inflow = None
    if setup.hydraulic:
        Mc, C, gas_args, inflow = _hydraulics(setup, lay, kin, d, Mc, C, bypass)
    _friction_block(law, opts, lay, kin, d)
    info: dict = {}
    if mount:
        zi = [lay.coord_names.index("z_l"), lay.coord_names.index("z_r")]
        if np.linalg.eigvalsh(Mc[np.ix_(zi, zi)]).min() < 1e-6:
            Mc[zi, zi] += opts.mount_node_mass_fallback
            info["mount_node_mass_added"] = opts.mount_node_mass_fallback
    vel = lay.vel
    d.MX[vel, vel] = Mc
    d.AX[vel, :lay.nc] = -K
    d.AX[vel, vel] += -C
    A1X = np.zeros((lay.n, lay.n))
    A1X[vel, vel] = -(kin.H.T @ kin.H)
    J, j0, GX, blocks = d.nonlinear()
    names = lay.names()
    red = _reduce(d.MX, d.AX, A1X, J, GX, lay.nc, ["y_wl"] if prescribe_left_wheel else [], lay.coord_names)
    p_idx = red.pop("prescribed_idx")
    if inflow is not None:
        inflow = _reduce_rows(inflow, red["free"], *p_idx)
    return RigSystem(setup=setup, options=opts, state_names=[names[i] for i in red.pop("free")], j0=j0,
                     blocks=blocks, gas_args=gas_args, inflow=inflow, mount_damping=mount_c, info=info, **red)


def _layout(setup: Setup, mount: bool) -> tuple[_Layout, tuple | None]:
    """The states' layout, and the bypass matrices (D, conductances, Bu) or None."""
    law, hyd = setup.law, setup.hydraulic
    compl = hyd and law.bulk_modulus is not None
    thermal = hyd and setup.thermal_time_constant is not None
    lay = _Layout(coord_names=list(COORDS) + (["z_l", "z_r"] if mount else []), extra_names=[],
                  compl=compl, thermal=thermal)
    if compl:
        lay.extra_names += [f"P:{i + 1}" for i in range(4)] + [f"Q:{i + 1}" for i in range(4)]
    if thermal:
        lay.extra_names += ["gas_temp:A", "gas_temp:B"]
    bypass = law.chamber_bypass if hyd else ()
    if not bypass:
        return lay, None
    # bypass flows Q_b, and the independent volumes U_b they have moved between circuits
    if compl:
        raise InputError("--effect", "chamber bypasses with a line compliance (effective bulk modulus) "
                         "are not implemented in the virtual rig")
    D, g_b, Bu = _bypass_matrices(bypass, _circuit_membership(setup))
    lay.nb, lay.nu = D.shape[1], Bu.shape[1]
    lay.extra_names += [f"Qb:{k + 1}" for k in range(lay.nb)] + [f"Ub:{k + 1}" for k in range(lay.nu)]
    return lay, (D, g_b, Bu)


def _kinematics(b: float, nc: int, mount: bool) -> _Kinematics:
    e_sl = np.zeros(nc)
    e_sl[:4] = [1.0, 0.0, -1.0, -b]
    e_sr = np.zeros(nc)
    e_sr[:4] = [0.0, 1.0, -1.0, b]
    H = np.zeros((2, nc))
    if not mount:
        return _Kinematics(e_sl, e_sr, np.eye(nc)[:2], np.vstack([e_sl, e_sr]), H)
    W = np.zeros((2, nc))
    W[0, 0], W[0, 4], W[1, 1], W[1, 5] = 1.0, -1.0, 1.0, -1.0
    H[0, [2, 3, 4]] = [-1.0, -b, 1.0]
    H[1, [2, 3, 5]] = [-1.0, b, 1.0]
    return _Kinematics(e_sl, e_sr, np.eye(nc)[:2], W, H)


def _mechanics(setup: Setup, opts: RigOptions, kin: _Kinematics, mount, mount_loss_omega: float | None):
    """K, C = Σ k e eᵀ over the springs and dampers (+ the mounts' k, c Hᵀ H), M, and the mount damping."""
    nc = kin.e_sl.size
    e_sl, e_sr, e_w = kin.e_sl, kin.e_sr, kin.e_w

    def assemble(side, tyre):
        return (side[0] * np.outer(e_sl, e_sl) + side[1] * np.outer(e_sr, e_sr)
                + tyre[0] * np.outer(e_w[0], e_w[0]) + tyre[1] * np.outer(e_w[1], e_w[1]))

    law = setup.law
    K = assemble(setup.suspension_stiffness, setup.tyre_stiffness)
    C = assemble(np.add(setup.suspension_damping, law.suspension_damping),
                 np.add(setup.tyre_damping, law.tyre_damping))
    if law.strut_damping:
        C += law.strut_damping * kin.W.T @ kin.W
    Mc = np.diag([*setup.unsprung_mass, setup.sprung_mass, setup.roll_inertia]
                 + [opts.mount_node_mass + (law.mount_mass if mount else 0.0)] * (nc - 4))
    mount_c = 0.0
    if mount:
        k_m, c_m, eta = mount
        K += k_m * kin.H.T @ kin.H
        mount_c = c_m
        if eta > 0 and mount_loss_omega is not None:
            mount_c += eta * k_m / mount_loss_omega
        C += mount_c * kin.H.T @ kin.H
    return K, C, Mc, mount_c


def _hydraulics(setup: Setup, lay: _Layout, kin: _Kinematics, d: _Descriptor, Mc, C, bypass):
    """Line inertance (added mass Gᵀ L G) and resistance, the accumulator valve, the line compliance's
    nodes, the bypasses, and the gas and valve blocks.  Returns M, C, where the gas arguments sit and the
    rows (2, n) of each accumulator's net inflow."""
    law, vel, iP, iQ = setup.law, lay.vel, lay.iP, lay.iQ
    compl, nb = lay.compl, lay.nb
    G = np.diag(setup.areas) @ S_CHAMBERS @ kin.W  # (4, nc): piston outflows q = G ċ
    L_p = setup.branch_inertance / 2.0 if compl else setup.branch_inertance
    R_p = setup.branch_resistance / 2.0 if compl else setup.branch_resistance
    r = law.valve_slope if law.valve_excess is not None else 1.0
    Mc = Mc + G.T @ np.diag(L_p) @ G
    C = C + G.T @ np.diag(R_p + r * setup.valve_loss) @ G
    Pc = _circuit_membership(setup)  # chamber -> circuit
    N = Pc.T @ G  # (2, nc): net volume displaced into each circuit
    k_acc = setup.accumulator_valve_loss
    MX, AX = d.MX, d.AX
    if compl:
        Ci = setup.branch_compliance
        MX[iP:iP + 4, iP:iP + 4] = np.diag(Ci)
        MX[iQ:iQ + 4, iQ:iQ + 4] = np.diag(setup.branch_inertance / 2.0)
        AX[vel, iP:iP + 4] = -G.T  # node pressure acts on the pistons
        AX[iP:iP + 4, vel] = G  # C Ṗ = q − Q
        AX[iP:iP + 4, iQ:iQ + 4] = -np.eye(4)
        AX[iQ:iQ + 4, iP:iP + 4] = np.eye(4)  # (L/2) Q̇ = P − (R/2) Q − Δp_J
        AX[iQ:iQ + 4, iQ:iQ + 4] = -np.diag(setup.branch_resistance / 2.0) - k_acc * Pc @ Pc.T
    else:
        C = C + k_acc * N.T @ N
    if nb:
        D, g_b, Bu = bypass
        _bypass(D, g_b, Bu, Pc, AX, MX, G, L_p, R_p + r * setup.valve_loss, k_acc * Pc @ Pc.T, vel, lay.qb,
                lay.ub)
    gas, inflow = _gas_block(setup, lay, d, N, Pc, bypass)
    if law.valve_excess is not None and r < 1.0:
        _valve_block(setup, lay, d, G, r, bypass)
    return Mc, C, gas, inflow


def _gas_block(setup: Setup, lay: _Layout, d: _Descriptor, N, Pc, bypass) -> tuple[slice, np.ndarray]:
    """The accumulators' gas law on w = V/V_m = 1 − (N c − Σ C P)/V_m, with the temperature ϑ and the net
    inflow ṅ when the gas is thermal.  Returns where w (and ϑ) sit among the nonlinear arguments, and the
    rows (2, n) of ṅ."""
    law, n, vel = setup.law, lay.n, lay.vel
    iP, iQ, iT, qb, ub = lay.iP, lay.iQ, lay.iT, lay.qb, lay.ub
    Vm, pm = setup.circuit_mean_gas_volume, setup.mean_pressure_abs  # (2,): per circuit
    w_rows = np.zeros((2, n))
    w_rows[:, :lay.nc] = -N / Vm[:, None]
    nd_rows = np.zeros((2, n))  # net inflow ṅ into each circuit's gas
    g_p = np.zeros((n, 2))  # where the gas pressure acts
    if lay.compl:
        w_rows[:, iP:iP + 4] = (Pc * setup.branch_compliance[:, None]).T / Vm[:, None]
        nd_rows[:, iQ:iQ + 4] = Pc.T
        g_p[iQ:iQ + 4, :] = -Pc
    else:
        nd_rows[:, vel] = N
        g_p[vel, :] = -N.T
    if lay.nb:
        D, _, Bu = bypass
        w_rows[:, ub] = Bu / Vm[:, None]
        nd_rows[:, qb] = -Pc.T @ D
        g_p[qb, :] = D.T @ Pc
    if not lay.thermal:
        return d.add_block(w_rows, [1.0, 1.0], g_p, _gas_law(pm, setup.polytropic_index)), nd_rows
    t_rows = np.zeros((2, n))
    t_rows[:, iT:iT + 2] = np.eye(2)
    g_t = np.zeros((n, 2))
    g_t[iT:iT + 2] = np.eye(2)
    d.AX[iT:iT + 2, iT:iT + 2] = -(setup.polytropic_index / setup.thermal_time_constant) * np.eye(2)
    args = d.add_block(np.vstack([w_rows, t_rows, nd_rows]), [1.0, 1.0] + [0.0] * 4, np.hstack([g_p, g_t]),
                       law.gas_thermal_law(pm, Vm, setup.polytropic_index))
    return slice(args.start, args.start + 4), nd_rows


def _valve_block(setup: Setup, lay: _Layout, d: _Descriptor, G, r: float, bypass) -> None:
    """The cylinder valves' excess law beyond r k_v q, on the branch flows q = G ċ (− D Q_b)."""
    n, vel = lay.n, lay.vel
    q_rows = np.zeros((4, n))
    q_rows[:, vel] = G
    g_v = np.zeros((n, 4))
    g_v[vel] = -G.T
    if lay.nb:
        D = bypass[0]
        q_rows[:, lay.qb] = -D
        g_v[lay.qb] = D.T
    d.add_block(q_rows, [0.0] * 4, g_v, setup.law.valve_excess(setup.valve_loss * (1.0 - r)))


def _friction_block(law: RigLaw, opts: RigOptions, lay: _Layout, kin: _Kinematics, d: _Descriptor) -> None:
    """Smoothed Coulomb friction on the struts' relative velocities δ̇ and the wheels' guide bearings; an
    effect's own strut friction law (`RigLaw.strut_friction_law`) is a block of its own."""
    f_strut = law.strut_friction
    own = law.strut_friction_law is not None and f_strut > 0
    if not (f_strut > 0 or opts.guide_friction_force > 0):
        return
    n, vel = lay.n, lay.vel
    rows = np.zeros((4, n))
    rows[:2, vel] = kin.W  # strut relative velocities δ̇
    rows[2:, vel] = kin.e_w  # wheel velocities (guide bearings)
    g_f = np.zeros((n, 4))
    g_f[vel, :2] = -kin.W.T
    g_f[vel, 2:] = -kin.e_w.T
    if own:
        d.add_block(rows[:2], [0.0] * 2, g_f[:, :2], law.strut_friction_law(f_strut))
        if opts.guide_friction_force > 0:
            forces = np.full(2, opts.guide_friction_force)
            d.add_block(rows[2:], [0.0] * 2, g_f[:, 2:], _friction(forces, opts.friction_velocity))
        return
    forces = np.array([f_strut, f_strut, opts.guide_friction_force, opts.guide_friction_force])
    d.add_block(rows, [0.0] * 4, g_f, _friction(forces, opts.friction_velocity))


def _reduce(MX, AX, A1X, J, GX, nc: int, presc: list[str], coord_names: list[str]) -> dict:
    """Solve the descriptor system for Ẋ with the coordinates `presc` prescribed (u = [y, ẏ, ÿ] given):
    Ẋ = A x + B_u u + F φ + …, the per-run mount damping A1, B1, the force map and the output maps."""
    n = MX.shape[0]
    p_pos = [coord_names.index(c) for c in presc]
    p_vel = [nc + k for k in p_pos]
    free = [i for i in range(n) if i not in p_pos + p_vel]
    Minv = np.linalg.inv(MX[np.ix_(free, free)])

    def inputs(X, mass):  # columns of prescribed positions, velocities, accelerations (−M)
        return np.hstack([X[np.ix_(free, p_pos)], X[np.ix_(free, p_vel)], -mass[np.ix_(free, p_vel)]]) \
            if presc else np.zeros((len(free), 0))

    Ju = _reduce_rows(J, free, p_pos, p_vel)[1]
    Gy = np.zeros((n, 4))
    Gy[nc:2 * nc, :] = np.eye(nc)[:, :4]
    out_x = np.zeros((len(free), 4))
    out_u = np.zeros((3 * len(presc), 4))
    for k in range(4):
        if k in p_pos:
            out_u[2 * len(presc) + p_pos.index(k), k] = 1.0
        else:
            out_x[free.index(nc + k), k] = 1.0
    return dict(free=free, prescribed=list(presc), prescribed_idx=(p_pos, p_vel),
                A=Minv @ AX[np.ix_(free, free)],
                Bu=Minv @ inputs(AX, MX), A1=Minv @ A1X[np.ix_(free, free)],
                B1=Minv @ inputs(A1X, np.zeros_like(MX)), F=Minv @ GX[free], J=J[:, free], Ju=Ju,
                force_map=Minv @ Gy[free], out_x=out_x, out_u=out_u)


def _reduce_rows(rows: np.ndarray, free: list[int], p_pos: list[int], p_vel: list[int]):
    """Rows over X split into the free states' columns and the prescribed u = [y, ẏ, ÿ] columns (the
    accelerations enter no row)."""
    ru = (np.hstack([rows[:, p_pos], rows[:, p_vel], np.zeros((rows.shape[0], len(p_pos)))]) if p_pos
          else np.zeros((rows.shape[0], 0)))
    return rows[:, free], ru


def _circuit_membership(setup: Setup) -> np.ndarray:
    """Pc (4, 2): chamber i belongs to circuit j."""
    Pc = np.zeros((4, 2))
    for j, cn in enumerate(CIRCUITS):
        Pc[list(setup.circuit_chambers()[cn]), j] = 1.0
    return Pc


def _bypass_matrices(bypass, Pc: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """D (4, nb) of the bypasses, their conductances, and an orthonormal basis Bu (2, nu) of the volumes
    they move between the circuits (Pcᵀ D U = Bu u: only independent, non-conserved combinations are
    states, so the linearisation has no spurious zero eigenvalue)."""
    nb = len(bypass)
    D = np.zeros((4, nb))
    g = np.zeros(nb)
    for k, (i, j, cond) in enumerate(bypass):
        if not (0 <= i < 4 and 0 <= j < 4 and i != j) or not cond > 0:
            raise InputError("--effect", f"chamber bypass {k + 1}: needs two different chambers 0..3 and a "
                             f"positive conductance, got ({i}, {j}, {cond:g})")
        D[i, k], D[j, k], g[k] = 1.0, -1.0, cond
    U, sv, _ = np.linalg.svd(Pc.T @ D, full_matrices=False)
    return D, g, U[:, sv > 1e-9 * max(sv.max(), 1.0)]


def _bypass(D, g, Bu, Pc, AX, MX, G, L, Rv, Rj, vel, qb, ub) -> None:
    r"""Laminar bypasses between chambers (no line compliance), in the descriptor matrices.

    Bypass k carries Q_k = G_k (p_i − p_j) from chamber i to chamber j, so the circuits see the branch flows
    q = G ċ − D Q (D[i, k] = 1, D[j, k] = −1), and every chamber pressure is

        p = Pc Δp_gas + R_t q + L q̇ + Δp_excess(q),   R_t = diag(R + r k_v) + k_acc Pc Pcᵀ.

    The pistons feel −Gᵀ p; the bypass rows are Dᵀ p = diag(1/G_k) Q, i.e.

        Dᵀ L D Q̇ − Dᵀ L G c̈ = Dᵀ R_t G ċ − (Dᵀ R_t D + diag(1/G_k)) Q + Dᵀ Pc Δp_gas + Dᵀ Δp_excess,

    and the volumes moved between the circuits, u̇ = Buᵀ Pcᵀ D Q (Pcᵀ D U = Bu u), enter the gas volumes.
    The line inertance makes the mass matrix [G, −D]ᵀ L [G, −D] (+ mechanics) regular; the bypass time
    constants G_k (L_i + L_j) set the step.
    """
    Lm = np.diag(L)
    Rt = np.diag(Rv) + Rj
    if np.linalg.eigvalsh(D.T @ Lm @ D).min() <= 0:
        raise InputError("--effect", "a chamber bypass needs line inertance in the branches of both chambers")
    MX[vel, qb] = -G.T @ Lm @ D
    MX[qb, vel] = -D.T @ Lm @ G
    MX[qb, qb] = D.T @ Lm @ D
    AX[vel, qb] = G.T @ Rt @ D
    AX[qb, vel] = D.T @ Rt @ G
    AX[qb, qb] = -D.T @ Rt @ D - np.diag(1.0 / g)
    AX[ub, qb] = Bu.T @ Pc.T @ D


# --- nonlinear blocks (closures over their constants) -------------------------------------------------


def _gas_law(pm: float, n: float):
    def fn(w):  # w = V/V_m
        return pm * (w ** (-n) - 1.0)

    return fn


def _friction(forces: np.ndarray, v_eps: float):
    def fn(v):
        return forces * np.tanh(v * (1.0 / v_eps))

    return fn
