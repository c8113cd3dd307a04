"""Broadband runs on the virtual four-post rig: a random reference displacement through the posts as a drive
pattern, recorded as format 3 (drive channels of the driven posts), and its H1 estimates (Welch, against the
drive channel) against the frequency-domain model's transmissibilities (the linear limit at 1 mm RMS)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.signal import csd, welch

from hiscli.config.topology import load_vehicle_config
from hiscli.io.vehicle_format import drive_pattern, station_positions
from hiscli.model.vehicle import vehicle_from_config
from hiscli.rig.post.experiments import post_broadband

VEHICLES = Path(__file__).resolve().parents[1] / "configs" / "vehicles"


@pytest.mark.slow  # among make check's longest (2-6 CPU-s); make test runs it
def test_random_pitch_drive_h1_against_the_model():
    cfg = load_vehicle_config(VEHICLES / "fullcar-roll-pitch-his.yaml")
    veh = vehicle_from_config(cfg)
    pattern = drive_pattern("pitch", station_positions(cfg))
    rec, truth = post_broadband(cfg, pattern, fs=100.0, noise_std=0.0, duration_s=80.0, n_runs=2,
                                amplitude=1e-3, seed=4)
    assert rec.kind == "broadband" and rec.stations_with("drive") == ["fl", "fr", "rl", "rr"]
    assert all(r.drive_pattern == {"fl": 1.0, "fr": 1.0, "rl": -1.0, "rr": -1.0} for r in rec.runs)
    fs, st = rec.sample_rate_Hz, list(veh.stations)
    P = veh.P[:, : veh.n_body]
    Pxy = Pxx = 0.0
    for r in rec.runs:
        ref = rec.channel(r.acceleration, "drive_fl")
        out = np.column_stack([np.linalg.lstsq(P, rec.columns(r.acceleration, "body", st).T, rcond=None)[0].T,
                               rec.columns(r.acceleration, "wheel", st)])
        f, pxy = csd(ref[:, None], out, fs=fs, nperseg=1024, axis=0)
        Pxy, Pxx = Pxy + pxy, Pxx + welch(ref, fs=fs, nperseg=1024)[1][:, None]
    band = (f >= 1.0) & (f <= 15.0)
    w = 2 * np.pi * f[band]
    H1 = Pxy[band] / Pxx[band] / -(w[:, None] ** 2)  # displacement per reference displacement
    g = np.array([pattern.get(s, 0.0) for s in st])
    Hm = veh.frf(w) @ g
    for k in (2, veh.n_body):  # pitch (rad/m) and the front-left wheel (m/m): the driven motions
        dev = np.abs(H1[:, k] / Hm[:, k] - 1.0)
        assert np.median(dev) < 0.01 and np.quantile(dev, 0.9) < 0.03, (k, np.median(dev), dev.max())
