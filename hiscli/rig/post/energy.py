r"""The post rig's energy budget, written from the physical setup (not from the assembled matrices), so that
the equations' assembly can be checked by the balance

    ∫ P_posts dt = ΔE_stored + ∫ P_dissipated dt.

Stored (about the static equilibrium): kinetic ½ m ż² (body bounce, roll, pitch, wheels) and ½ L Q² (oil in
the lines); springs ½ k_s δ², tyres ½ k_t (z_w − ξ)²; chambers ½ C p²; gas, the work done on it by the oil
that entered, E_gas = ∫ (p_gas − p_m) dU = p_m V_m/(n − 1) ((V_m/V)^{n−1} − 1) + p_m (V − V_m)
(−p_m V_m ln(V/V_m) + p_m (V − V_m) for n = 1).
Dissipated: c_s δ̇², c_t (ż_w − ξ̇)², the struts' viscous c δ̇² and friction δ̇ f(δ̇); per branch
(r k_v + R) Q² + Q Δv(Q); per junction k_v,acc (Σ Q)².  The posts' power: the tyre force on the road end,
(k_t (ξ − z_w) + c_t (ξ̇ − ż_w)) ξ̇.
"""

from __future__ import annotations

import numpy as np

from hiscli.rig.post.equations import PostSystem


def _motion(system: PostSystem, x: np.ndarray):
    s = system.setup
    nd = len(s.dof)
    c, v = x[:, :nd], x[:, nd : 2 * nd]
    pitch_c = c[:, 2:3] if s.has_pitch else 0.0
    pitch_v = v[:, 2:3] if s.has_pitch else 0.0
    zb = c[:, :1] + s.y * c[:, 1:2] - s.x * pitch_c  # body points above the stations
    vb = v[:, :1] + s.y * v[:, 1:2] - s.x * pitch_v
    zw, vw = c[:, s.n_body :], v[:, s.n_body :]
    return c, v, zw - zb, vw - vb, zw, vw


def _branches(system: PostSystem, x: np.ndarray):
    """Per circuit: [(branch, its flow Q (batch,), its chamber pressure p or None, piston volume g c)]."""
    s = system.setup
    _, _, delta, ddelta, _, _ = _motion(system, x)
    nq = (system.n_states - 2 * len(s.dof)) // 2
    out = []
    for c in s.circuits:
        rows = []
        for b, (ch, q) in zip(c.branches, system.branch_index[c.name], strict=True):
            ga = s.chamber_sign[ch] * s.chamber_area[ch]
            i = s.chamber_station[ch]
            vol = ga * delta[:, i]
            if q is None:
                rows.append((b, ga * ddelta[:, i], None, vol))
            else:  # states [c, ċ, p (nq), Q (nq)]: a branch's p sits nq before its Q
                rows.append((b, x[:, q], x[:, q - nq], vol))
        out.append(rows)
    return out


def stored_energy(system: PostSystem, x: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """E_stored (batch,) at states x (batch, n) and road displacements ξ (batch, nstation)."""
    s = system.setup
    c, v, delta, _, zw, _ = _motion(system, x)
    inert = [s.body_mass, s.roll_inertia] + ([s.pitch_inertia] if s.has_pitch else [])
    E = 0.5 * (v[:, : s.n_body] ** 2 @ np.array(inert)) + 0.5 * (v[:, s.n_body :] ** 2 @ s.unsprung_mass)
    E += 0.5 * (delta**2 @ s.spring_stiffness) + 0.5 * ((zw - xi) ** 2 @ s.tyre_stiffness)
    for circ, rows in zip(s.circuits, _branches(system, x), strict=True):
        U = 0.0
        for b, Q, p, vol in rows:
            E += 0.5 * b.inertance * Q**2
            U = U + vol
            if p is not None:
                E += 0.5 * b.compliance * p**2
                U = U - b.compliance * p
        pm, Vm, n = circ.mean_pressure_abs, circ.mean_gas_volume, circ.polytropic_index
        V = Vm - U
        gas = (
            -pm * Vm * np.log(V / Vm)
            if abs(n - 1.0) < 1e-12
            else pm * Vm / (n - 1.0) * ((Vm / V) ** (n - 1) - 1)
        )
        E += gas + pm * (V - Vm)
    return E


def power(
    system: PostSystem, x: np.ndarray, xi: np.ndarray, xi_dot: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(P_posts, P_dissipated), each (batch,), at states x and road ξ, ξ̇ (batch, nstation)."""
    s, law = system.setup, system.setup.law
    _, _, _, dd, zw, vw = _motion(system, x)
    P_in = ((s.tyre_stiffness * (xi - zw) + s.tyre_damping * (xi_dot - vw)) * xi_dot).sum(axis=1)
    D = dd**2 @ s.spring_damping + (vw - xi_dot) ** 2 @ s.tyre_damping
    ds = dd[:, s.strut_station]
    D += law.strut_damping * (ds**2).sum(axis=1)
    if law.strut_friction > 0:
        fn = law.strut_friction_law(law.strut_friction) if law.strut_friction_law is not None else None
        f = fn(ds) if fn is not None else law.strut_friction * np.tanh(ds / system.options.friction_velocity)
        D += (ds * f).sum(axis=1)
    r = law.valve_slope if law.valve_excess is not None else 1.0
    flows = []
    for circ, rows in zip(s.circuits, _branches(system, x), strict=True):
        total = 0.0
        for b, Q, _, _ in rows:
            D += (r * b.valve_loss + b.line_resistance) * Q**2
            total = total + Q
            flows.append((b, Q))
        D += circ.accumulator_valve_loss * total**2
    if law.valve_excess is not None and r < 1.0 and flows:
        k_ex = np.array([b.valve_loss for b, _ in flows]) * (1.0 - r)
        Q = np.stack([q for _, q in flows], axis=1)
        D += (Q * law.valve_excess(k_ex)(Q)).sum(axis=1)
    return P_in, D
