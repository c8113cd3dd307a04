"""The virtual four-post rig (hiscli.rig.post) against the frequency-domain vehicle model (issue 27,
acceptance 1): at small amplitude, with linear laws, the stepped-sine transmissibilities of body bounce, roll,
pitch and each wheel against the reference displacement agree with `Vehicle.frf` within 0.5 % for both
example full cars and every named drive pattern.  The rig and the model share only the config; the rig's
harmonics are taken here by least squares at the drive frequency, against its own drive channel."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hiscli.config.topology import load_vehicle_config
from hiscli.model.vehicle import vehicle_from_config
from hiscli.rig.post.experiments import post_stepped_sines

VEHICLES = Path(__file__).resolve().parents[1] / "configs" / "vehicles"
FREQS = np.array([0.5, 1.4, 3.3, 8.0, 20.0])  # body modes, between, wheel hop, the sweep's top
PATTERNS = {
    "bounce": {"fl": 1, "fr": 1, "rl": 1, "rr": 1},
    "roll": {"fl": 1, "fr": -1, "rl": 1, "rr": -1},
    "pitch": {"fl": 1, "fr": 1, "rl": -1, "rr": -1},
    "warp": {"fl": 1, "fr": -1, "rl": -1, "rr": 1},
}
X = 1e-3  # m: small against the gas volume (ΔV/V_m < 1 %), so the gas law is linear to well below 0.5 %


def phasor(data: np.ndarray, fs: float, f: float) -> np.ndarray:
    """Complex amplitudes Z of the columns of data ≈ Re(Z e^{jωt}) (least squares on cos and sin)."""
    t = np.arange(data.shape[0]) / fs
    w = 2 * np.pi * f
    c = np.linalg.lstsq(np.column_stack([np.cos(w * t), np.sin(w * t)]), data, rcond=None)[0]
    return c[0] - 1j * c[1]


def rig_transmissibility(rec, veh) -> np.ndarray:
    """(steps, ndof) bounce, roll, (pitch), wheels per unit reference displacement, from the body and wheel
    channels (body DOFs from the body points by least squares, as the format says)."""
    st = list(veh.stations)
    fs = rec.sample_rate_Hz
    out = []
    for m in rec.steps:
        f = m.frequency_hz
        post, gain = next(iter(m.drive_pattern.items()))
        ref = phasor(rec.channel(m.acceleration, f"drive_{post}"), fs, f) / gain
        body = phasor(rec.columns(m.acceleration, "body", st), fs, f)
        wheel = phasor(rec.columns(m.acceleration, "wheel", st), fs, f)
        P = veh.P[:, : veh.n_body]
        q = np.linalg.lstsq(P, body, rcond=None)[0]
        acc = np.concatenate([q, wheel])
        out.append(-acc / (2 * np.pi * f) ** 2 / ref)
    return np.array(out)


@pytest.mark.parametrize("name", ["fullcar-roll-his", "fullcar-roll-pitch-his"])
def test_linear_limit_every_pattern(name):
    cfg = load_vehicle_config(VEHICLES / f"{name}.yaml")
    veh = vehicle_from_config(cfg)
    recs = post_stepped_sines(cfg, list(PATTERNS.values()), frequencies_hz=FREQS, amplitude=X, noise_std=0.0,
                              fs=200.0, ramp_cycles=2.0, min_cycles=4.0, min_record_s=1.0, settle_tol=1e-4)
    H = veh.frf(2 * np.pi * FREQS)  # (f, ndof, nstation)
    rot = np.isin(np.arange(len(veh.dof)), np.arange(1, veh.n_body))  # roll (and pitch)
    worst = {}
    for (pname, pat), (rec, _) in zip(PATTERNS.items(), recs, strict=True):
        g = np.array([pat[s] for s in veh.stations], dtype=float)
        Hm = H @ g
        Hr = rig_transmissibility(rec, veh)
        for kind in (rot, ~rot):  # translations (m/m) and rotations (rad/m), each on its own scale
            scale = np.abs(Hm[:, kind]).max(axis=1, keepdims=True)
            ref = np.maximum(np.abs(Hm[:, kind]), 0.01 * scale)  # an output nil by symmetry: 1 % of its kind
            err = np.abs(Hr[:, kind] - Hm[:, kind]) / ref
            worst[pname] = max(worst.get(pname, 0.0), float(err.max()))
    print(name, {k: f'{v:.2e}' for k, v in worst.items()})
    assert max(worst.values()) < 5e-3, worst


def test_thermal_gas_linearises_to_the_effects_index_law():
    """gas_polytropic with τ on the post rig (a temperature state per circuit): the rig's linearisation
    (`RigSystem.jacobian`, central differences) gives the frequency-domain model with the complex index
    n(s) = (1 + sτ)/(1 + sτ/n) of the effect, frequency by frequency, to 1e-6."""
    from dataclasses import replace

    from hiscli.effects.gas_polytropic import thermal_index
    from hiscli.rig.post.equations import build_post_system, with_drive
    from hiscli.rig.post.setup import resolve_post_setup

    cfg = load_vehicle_config(VEHICLES / "fullcar-roll-pitch-his.yaml")
    n, tau = 1.4, 0.3
    setup = resolve_post_setup(cfg, effects={"gas_polytropic": {"n": n, "thermal_time_constant": f"{tau} s"}})
    g = np.array([1.0, -1.0, 1.0, -1.0])
    system = with_drive(build_post_system(setup), g[None])
    J, nd = system.jacobian(), len(setup.dof)
    veh = vehicle_from_config(cfg)
    for f in (0.3, 1.0, 4.0):
        s = 2j * np.pi * f
        x = np.linalg.solve(s * np.eye(J.shape[0]) - J, system.Bu[:, 3] + s * system.Bu[:, 4])
        ns = thermal_index(s, n, tau)
        v = replace(veh, circuits=tuple(replace(c, accumulator=replace(c.accumulator, polytropic_index=ns))
                                        for c in veh.circuits))
        H = v.frf(np.array([2 * np.pi * f]))[0] @ g
        assert np.max(np.abs(x[:nd] - H)) < 1e-6 * np.max(np.abs(H)), f


MOUNT = {"stiffness": "8e5 N/m", "damping": "300 N*s/m", "mass": "1.5 kg"}


def mounted_reference(veh, g: np.ndarray, omega: np.ndarray, k_m: float, c_m: float, m_n: float):
    """(f, ndof) transmissibilities of `veh` with a mount (k_m, c_m) and a node mass m_n between every strut's
    rod and the body, from the model's mechanical matrices and circuit impedances Z_c(s): in [y, z] the
    cylinders act on the compressions S = W − Z (wheel − node) through s Dᵀ Z(s) D (D the chambers' ±A
    incidence on the stations), the mounts on H = Z − P, the node condensed by solving the whole system."""
    n, nd = len(veh.stations), len(veh.dof)
    Zn = np.hstack([np.zeros((n, nd)), np.eye(n)])
    P, W = np.hstack([veh.P, np.zeros((n, n))]), np.hstack([veh.W, np.zeros((n, n))])
    E, S, H = W - P, W - Zn, Zn - P
    M = np.diag(np.concatenate([np.diag(veh.M), np.full(n, m_n)]))
    K = E.T @ (veh.spring_stiffness[:, None] * E) + W.T @ (veh.tyre_stiffness[:, None] * W) + k_m * H.T @ H
    C = E.T @ (veh.spring_damping[:, None] * E) + W.T @ (veh.tyre_damping[:, None] * W) + c_m * H.T @ H
    D = np.zeros((len(veh.chambers), n))
    D[np.arange(len(veh.chambers)), veh.chamber_station] = veh.chamber_sign * veh.chamber_area
    out = []
    for w in omega:
        s = np.array([1j * w])
        Zc = np.zeros((len(veh.chambers),) * 2, dtype=complex)
        for c in veh.circuits:
            idx = np.array(c.chambers)
            Zc[np.ix_(idx, idx)] = veh.circuit_impedance(s, c)[0]
        B = s[0] ** 2 * M + s[0] * C + K + s[0] * S.T @ D.T @ Zc @ D @ S
        f = W.T @ ((veh.tyre_stiffness + s[0] * veh.tyre_damping) * g)
        out.append(np.linalg.solve(B, f)[:nd])
    return np.array(out)


def test_top_mount_against_the_model_with_mount_nodes():
    """top_mount_compliance on the post rig: its linearisation equals the frequency-domain reference with a
    node per strut (`mounted_reference`) to 1e-6, and a stepped sine (stiff: ETDRK4) within 0.5 %."""
    from hiscli.rig.post.equations import build_post_system, with_drive
    from hiscli.rig.post.setup import resolve_post_setup

    cfg = load_vehicle_config(VEHICLES / "fullcar-roll-pitch-his.yaml")
    veh = vehicle_from_config(cfg)
    g = np.array([PATTERNS["roll"][s] for s in veh.stations], dtype=float)
    freqs = np.array([1.0, 4.0, 12.0])
    ref = mounted_reference(veh, g, 2 * np.pi * freqs, 8e5, 300.0, 1.5)
    system = with_drive(build_post_system(resolve_post_setup(cfg, effects={"top_mount_compliance": MOUNT})),
                        g[None])
    J, nd = system.jacobian(), len(veh.dof)
    for k, w in enumerate(2 * np.pi * freqs):
        x = np.linalg.solve(1j * w * np.eye(J.shape[0]) - J, system.Bu[:, 3] + 1j * w * system.Bu[:, 4])
        assert np.max(np.abs(x[:nd] - ref[k])) < 1e-6 * np.max(np.abs(ref[k]))
    assert np.max(np.abs(ref - veh.frf(2 * np.pi * freqs) @ g)) > 0.01 * np.max(np.abs(ref))  # it matters
    ((rec, truth),) = post_stepped_sines(cfg, [PATTERNS["roll"]], frequencies_hz=freqs, amplitude=X,
                                         noise_std=0.0, fs=200.0, ramp_cycles=2.0, min_cycles=4.0,
                                         min_record_s=1.0, effects={"top_mount_compliance": MOUNT})
    assert truth["integrator"]["method"] == "etdrk4"
    Hr = rig_transmissibility(rec, veh)
    scale = np.abs(ref).max(axis=1, keepdims=True)
    err = np.max(np.abs(Hr - ref) / np.maximum(np.abs(ref), 0.01 * scale))
    print(f"top mount: rig against the reference {err:.2e}")
    assert err < 5e-3
