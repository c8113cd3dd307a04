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
