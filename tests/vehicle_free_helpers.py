"""Synthetic free decays of a vehicle (made here, not by the virtual post rig): a known sum of damped modes,
each with its own ω_n, ζ and body shape, projected onto the stations' body channels
a_i = z̈ + y_i φ̈ − x_i θ̈, with white noise."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from hiscli.analysis.decay.vehicle import ReferenceMode, VehicleLayout

CONFIG = "configs/vehicles/fullcar-roll-his.yaml"
FS = 500.0
NOISE = 0.02  # m/s² per channel, the virtual rig's default


def layout_of(v, modes) -> VehicleLayout:
    nb = v.n_body
    ref = tuple(ReferenceMode(m.name, m.s, np.asarray(m.shape)[:nb]) for m in modes.modes)
    return VehicleLayout(v.stations, v.x, v.y, np.diag(v.M)[:nb], ref)


def synthetic_events(v, truth: dict, seed: int = 0, scale: float = 100.0, noise: float = NOISE,
                     rounds: int = 1):
    """`rounds` pushes per station: a_i(t) = Re Σ_k c_k (P_i u_k) e^{s_k t} after t0 = 1 s, with
    s_k = ω_k(−ζ_k + j√(1 − ζ_k²)), u_k the given body shape and c_k its impulse participation
    (P_pushed · u_k)/(u_kᴴ W u_k) · s_k²/(jω_d) (an ideal impulse's acceleration), plus white noise."""
    rng = np.random.default_rng(seed)
    nb, W = v.n_body, np.diag(v.M)[:v.n_body]
    P = v.P[:, :nb]
    t = np.arange(int(6 * FS)) / FS
    tau = np.clip(t - 1.0, 0.0, None)
    events = []
    for j in range(rounds * len(v.stations)):
        i, st = j % len(v.stations), v.stations[j % len(v.stations)]
        acc = np.zeros((len(t), len(v.stations)))
        for wn, z, u in truth.values():
            s = wn * (-z + 1j * np.sqrt(1 - z * z))
            c = (P[i] @ u) / np.real(np.conj(u) @ (W * u)) * s * s / (1j * s.imag)
            acc += np.real(np.outer(c * np.exp(s * tau), P @ u)) * (t >= 1.0)[:, None]
        acc = scale * acc + noise * rng.standard_normal(acc.shape)
        events.append(SimpleNamespace(acceleration=acc, name=f"{j:03d}", impulse_time_s=None,
                                      impulse_station=st))
    return events, [f"body_{s}" for s in v.stations]


def truth_from(modes, factors: dict | None = None) -> dict:
    """name -> (ω_n, ζ, body shape) of the model's body modes and first wheel hop, ω_n scaled by factors."""
    factors = factors or {}
    names = ("bounce", "roll", "pitch", "wheel_hop_bounce")
    return {n: (modes[n].omega_n * factors.get(n, 1.0), modes[n].zeta, np.asarray(modes[n].shape)[:3])
            for n in names}
