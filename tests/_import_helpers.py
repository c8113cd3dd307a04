"""Small synthetic DAQ records for the import tests (no rig simulation: damped sines and sines)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import yaml

FS = 500.0
G0 = 9.80665
NAMES = {"sprung_left": "AI0 body L", "sprung_right": "AI1 body R", "wheel_left": "AI2 wheel L",
         "wheel_right": "AI3 wheel R"}


def pushes(seed: int = 0, n_push: int = 3, fs: float = FS, noise: float = 0.02) -> tuple[np.ndarray, dict,
                                                                                      list[float]]:
    """(t, {rig channel: m/s²}, push times): downward pushes decaying as two damped modes."""
    rng = np.random.default_rng(seed)
    T = 4.0 + 8.0 * n_push
    t = np.arange(int(T * fs)) / fs
    chans = {c: noise * rng.standard_normal(t.size) for c in NAMES}
    times = [3.0 + 8.0 * i for i in range(n_push)]
    for i, t0 in enumerate(times):
        tau = np.clip(t - t0, 0, None)
        on = t >= t0
        side = 1.0 if i % 2 == 0 else -1.0
        b = -3.0 * np.exp(-3.0 * tau) * np.sin(7.8 * tau) * on
        r = -2.0 * np.exp(-2.2 * tau) * np.sin(12.4 * tau) * on
        chans["sprung_left"] += b + side * r
        chans["sprung_right"] += b - side * r
        chans["wheel_left"] += 0.3 * b
        chans["wheel_right"] += 0.3 * b
    return t, chans, times


def write_csv(path, t, chans, units=None, time_column="Time [s]"):
    units = units or {}
    cols = {time_column: t} if time_column else {}
    for rig, x in chans.items():
        cols[NAMES.get(rig, rig)] = x / G0 if units.get(rig) == "g" else x
    pd.DataFrame(cols).to_csv(path, index=False)


def free_map(path, source_name="rec.csv", **extra):
    m = {"source": {"format": "csv", "time_column": "Time [s]"},
         "channels": {rig: {"from": NAMES[rig], "unit": "m/s^2"} for rig in NAMES},
         "setup": {"kind": "free-decay", "arrangement": "anti-oppositional", "mass_config": 1,
                   "mean_pressure": "10 bar", "sprung_sensor_offset": "0.6 m"}}
    for k, v in extra.items():
        m[k] = {**m.get(k, {}), **v}
    path.write_text(yaml.safe_dump(m, sort_keys=False))
    return path


def ramp(tau):
    tau = np.clip(tau, 0.0, 1.0)
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)


def steps(freqs, seed: int = 0, fs: float = FS, X: float = 2.6e-3, dwell: float = 6.0, gap: float = 1.0):
    """(pieces, plateaus): per step (t, {rig: SI values incl. drive}) with a 3-cycle ramp up, `dwell` s at
    full amplitude, a ramp down and `gap` s at rest; plateaus (start, end) in each piece's time."""
    rng = np.random.default_rng(seed)
    out, plateaus = [], []
    for f in freqs:
        tr = 3.0 / f
        T = 2 * tr + dwell + gap
        t = np.arange(int(T * fs)) / fs
        R = ramp(t / tr) * (1.0 - ramp((t - tr - dwell) / tr))
        w = 2 * np.pi * f
        y = X * R * np.sin(w * t)
        acc = -w**2 * X * R * np.sin(w * t)  # the ramps' own terms are small; a synthetic stand-in
        ch = {"drive": y + 1e-6 * rng.standard_normal(t.size),
              "wheel_left": acc + 0.02 * rng.standard_normal(t.size),
              # responses with the signs physics gives at low frequency (hiscli.io.checks.polarity_stepped)
              "wheel_right": -0.3 * w**2 * X * R * np.sin(w * t - 0.25) + 0.02 * rng.standard_normal(t.size),
              "sprung_left": -0.9 * w**2 * X * R * np.sin(w * t - 0.1) + 0.02 * rng.standard_normal(t.size),
              "sprung_right": -0.5 * w**2 * X * R * np.sin(w * t - 0.2) + 0.02 * rng.standard_normal(t.size)}
        out.append((t, ch))
        plateaus.append((tr, tr + dwell))
    return out, plateaus


def forced_map(path, **extra):
    m = {"source": {"format": "csv", "time_column": "Time [s]"},
         "channels": {**{rig: {"from": NAMES[rig], "unit": "m/s^2"} for rig in NAMES},
                      "drive": {"from": "LVDT", "unit": "mm"}},
         "setup": {"kind": "stepped-sine", "arrangement": "anti-oppositional", "mass_config": 4,
                   "mean_pressure": "20 bar", "sprung_sensor_offset": "0.6 m"}}
    for k, v in extra.items():
        m[k] = {**m.get(k, {}), **v}
    path.write_text(yaml.safe_dump(m, sort_keys=False))
    return path


def write_forced_csv(path, t, ch):
    cols = {"Time [s]": t, **{NAMES[r]: ch[r] for r in NAMES}, "LVDT": ch["drive"] * 1e3}
    pd.DataFrame(cols).to_csv(path, index=False)
