r"""The post rig's energy budget, written from the physical setup (not from the assembled matrices), so that
the equations' assembly can be checked by the balance

    ∫ P_posts dt = ΔE_stored + ∫ P_dissipated dt.

Stored (about the static equilibrium): kinetic ½ m ż² (body bounce, roll, pitch, wheels, mount nodes) and
½ L Q² (oil in the lines); springs ½ k_s δ², tyres ½ k_t (z_w − ξ)², mounts ½ k_m d_m²; chambers ½ C p²;
gas, the work done on it by the oil that entered,
E_gas = ∫ (p_gas − p_m) dU = p_m V_m/(n − 1) ((V_m/V)^{n−1} − 1) + p_m (V − V_m)
(−p_m V_m ln(V/V_m) + p_m (V − V_m) for n = 1).
Dissipated: c_s δ̇², c_t (ż_w − ξ̇)², c_m ḋ_m² in the mounts, the struts' viscous c δ̇² and friction δ̇ f(δ̇)
(δ the cylinder's compression, wheel − rod node with mounts); per branch (r k_v + R) Q² + Q Δv(Q); per
junction k_v,acc (Σ Q)².  The posts' power: the tyre force on the road end, (k_t (ξ − z_w) + c_t (ξ̇ − ż_w)) ξ̇.
"""

from __future__ import annotations

import numpy as np

from hiscli.rig.post.equations import PostSystem


def _motion(system: PostSystem, x: np.ndarray) -> dict:
    """Displacements and velocities (batch, nstation) of the wheels `zw`, the suspension deflections `d`
    (wheel − body point), the struts `st` (wheel − rod node, or `d` without mounts), the mounts `m` (node −
    body point), and the coordinates' velocities `v`."""
    s = system.setup
    nc, nb, n = len(s.coords), s.n_body, len(s.stations)
    c, v = x[:, :nc], x[:, nc : 2 * nc]
    out = {"v": v}
    for key, q in (("", c), ("d", v)):
        pitch = q[:, 2:3] if s.has_pitch else 0.0
        zb = q[:, :1] + s.y * q[:, 1:2] - s.x * pitch  # the body points above the stations
        zw = q[:, nb : nb + n]
        zn = q[:, nb + n :] if s.mounted else zb
        out |= {key + "zw": zw, key + "d": zw - zb, key + "st": zw - zn, key + "m": zn - zb}
    return out


def _branches(system: PostSystem, x: np.ndarray):
    """Per circuit: [(branch, its piston flow q, the flow Q past its node (q without one), the node's
    pressure p or None, the piston volume g c)], each (batch,)."""
    s = system.setup
    mo = _motion(system, x)
    nq = sum(q is not None for rows in system.branch_index.values() for _, q in rows)
    out = []
    for c in s.circuits:
        rows = []
        for b, (ch, q) in zip(c.branches, system.branch_index[c.name], strict=True):
            ga = s.chamber_sign[ch] * s.chamber_area[ch]
            i = s.chamber_station[ch]
            qp = ga * mo["dst"][:, i]
            if q is None:
                rows.append((b, qp, qp, None, ga * mo["st"][:, i]))
            else:  # states [c, ċ, p (nq), Q (nq), …]: a branch's p sits nq before its Q
                rows.append((b, qp, x[:, q], x[:, q - nq], ga * mo["st"][:, i]))
        out.append(rows)
    return out


def stored_energy(system: PostSystem, x: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """E_stored (batch,) at states x (batch, n) and road displacements ξ (batch, nstation)."""
    s = system.setup
    mo = _motion(system, x)
    v, n = mo["v"], len(s.stations)
    inert = [s.body_mass, s.roll_inertia] + ([s.pitch_inertia] if s.has_pitch else [])
    E = 0.5 * (v[:, : s.n_body] ** 2 @ np.array(inert)) + 0.5 * (
        v[:, s.n_body : s.n_body + n] ** 2 @ s.unsprung_mass
    )
    E += 0.5 * (mo["d"] ** 2 @ s.spring_stiffness) + 0.5 * ((mo["zw"] - xi) ** 2 @ s.tyre_stiffness)
    if s.mounted:  # the mount springs and the nodes' mass (the hardware's, and the rig's fallback)
        m_node = (
            system.options.mount_node_mass + s.law.mount_mass + system.info.get("mount_node_mass_added", 0.0)
        )
        E += 0.5 * s.law.mount[0] * (mo["m"] ** 2).sum(axis=1) + 0.5 * m_node * (
            v[:, s.n_body + n :] ** 2
        ).sum(axis=1)
    for circ, rows in zip(s.circuits, _branches(system, x), strict=True):
        U = 0.0
        for b, q, Q, p, vol in rows:
            (La, _, _), (Lb, _, _) = b.sides()
            E += 0.5 * La * q**2 + 0.5 * Lb * Q**2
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
    mo = _motion(system, x)
    zw, vw = mo["zw"], mo["dzw"]
    P_in = ((s.tyre_stiffness * (xi - zw) + s.tyre_damping * (xi_dot - vw)) * xi_dot).sum(axis=1)
    D = mo["dd"] ** 2 @ s.spring_damping + (vw - xi_dot) ** 2 @ s.tyre_damping
    D += system.mount_damping * (mo["dm"] ** 2).sum(axis=1)  # 0 without mounts
    ds = mo["dst"][:, s.strut_station]
    D += law.strut_damping * (ds**2).sum(axis=1)
    if law.strut_friction > 0:
        fn = law.strut_friction_law(law.strut_friction) if law.strut_friction_law is not None else None
        f = fn(ds) if fn is not None else law.strut_friction * np.tanh(ds / system.options.friction_velocity)
        D += (ds * f).sum(axis=1)
    r = law.valve_slope if law.valve_excess is not None else 1.0
    flows = []
    for circ, rows in zip(s.circuits, _branches(system, x), strict=True):
        total = 0.0
        for b, q, Q, _, _ in rows:
            (_, Ra, va), (_, Rb, _) = b.sides()
            D += Ra * q**2 + Rb * Q**2
            qv = q if va else Q  # the flow through the valves
            D += r * b.valve_loss * qv**2
            total = total + Q
            flows.append((b, qv))
        D += circ.accumulator_valve_loss * total**2
    if law.valve_excess is not None and r < 1.0 and flows:
        k_ex = np.array([b.valve_loss for b, _ in flows]) * (1.0 - r)
        Q = np.stack([q for _, q in flows], axis=1)
        D += (Q * law.valve_excess(k_ex)(Q)).sum(axis=1)
    return P_in, D
