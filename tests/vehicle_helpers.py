"""Synthetic version-3 stepped-sine recordings of a vehicle on a post rig, made from the frequency-domain
model's steady state (`Vehicle.frf` projected on the drive pattern) plus seeded Gaussian noise.  They are
synthetic (`synthetic: True`): a check of the analysis and the fit against the model that made them, not of
the model."""

from __future__ import annotations

import numpy as np

from hiscli.fitting.vehicle_forced import with_valves
from hiscli.io import VehicleRecording, VehicleStep, drive_pattern, station_positions
from hiscli.model.vehicle import vehicle_from_config
from hiscli.units import hz_to_rad

FS = 200.0


def synthetic_sweep(cfg, pattern: str, pressure_pa: float, freqs, *, amplitude_m: float = 5e-3,
                    noise: float = 0.01, cycles: float = 6.0, min_s: float = 1.0, seed: int = 0,
                    kv: dict | None = None, circuit_pressures: list[float] | None = None) -> VehicleRecording:
    """Steps at `freqs` (Hz) of `pattern` at `pressure_pa` in every circuit (or `circuit_pressures`, one per
    circuit in the config's order), with the valves' `kv` where given.  Each channel gets white noise of
    `noise` × its own amplitude at that step (for the posts, of the drive amplitude), seeded."""
    rng = np.random.default_rng(seed)
    pos = station_positions(cfg)
    gains = drive_pattern(pattern, pos)
    stations = list(cfg.stations)
    g = np.array([gains.get(s, 0.0) for s in stations])
    per = circuit_pressures or [pressure_pa] * len(cfg.circuits)
    veh = vehicle_from_config(with_valves(cfg, kv or {}, dict(zip(cfg.circuits, per, strict=True))))
    H = np.einsum("nds,s->nd", veh.frf(hz_to_rad(np.asarray(freqs, float))), g)  # (n, ndof) per unit ref
    channels = ([f"body_{s}" for s in stations] + [f"wheel_{s}" for s in stations]
                + [f"drive_{s}" for s in stations])
    steps = []
    for f, y in zip(freqs, H, strict=True):
        w = hz_to_rad(f)
        n = int(np.ceil(max(cycles / f, min_s) * FS))
        t = np.arange(n) / FS
        e = amplitude_m * np.exp(1j * w * t)
        amp = np.concatenate([-(w**2) * (veh.P @ y), -(w**2) * y[veh.n_body:], g.astype(complex)])
        x = np.real(amp[None, :] * e[:, None])
        scale = np.where(np.abs(amp) > 0, np.abs(amp), amplitude_m) * amplitude_m * noise
        x += rng.normal(size=x.shape) * scale[None, :]
        steps.append(VehicleStep(x, float(f), amplitude_m, gains))
    return VehicleRecording(kind="stepped-sine", vehicle=cfg.name, stations=stations, dampers_installed=True,
                            sample_rate_Hz=FS, channels=channels,
                            mean_pressure_Pa=None if circuit_pressures else float(pressure_pa),
                            circuit_pressures_Pa=circuit_pressures, steps=steps, attrs={"synthetic": True})
