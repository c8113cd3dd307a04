"""The four-post rig on the UTS half-car written as a topology (`uts-halfcar-topology.yaml`: mass config 4,
anti-oppositional, 20 bar) against the half-car rig (`hiscli.rig`, `uts-halfcar.yaml`): two independent
assemblies of the same physics, so the same pushes give the same free decays (to 1e-8), nominal and with
the effects' vehicle forms (Coulomb friction, valve knee, thermal gas, line compliance, top mounts)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hiscli.config import load_config
from hiscli.config.topology import load_vehicle_config
from hiscli.rig import simulate_free_decay
from hiscli.rig.post.experiments import post_free_decay

ROOT = Path(__file__).resolve().parents[1]
EFFECTS = {
    "nominal": None,
    "friction, valve knee, thermal gas": {
        "coulomb_friction": {"force": "30 N"},
        "valve_nonlinearity": {"knee_flow": "1e-4 m^3/s", "slope_ratio": 0.4},
        "gas_polytropic": {"n": 1.3, "thermal_time_constant": "0.5 s"},
    },
    "fluid compliance, valve knee": {"fluid_compliance": {"bulk_modulus": "6e8 Pa"},
                                     "valve_nonlinearity": {"knee_flow": "1e-4 m^3/s", "slope_ratio": 0.4}},
    "top mounts": {"top_mount_compliance": {"stiffness": "6e6 N/m", "damping": "500 N*s/m",
                                            "loss_factor": 0.1}},
}


@pytest.mark.parametrize("case", list(EFFECTS))
def test_free_decays_equal_the_half_car_rigs(case):
    kw = dict(n_events=2, impulse_peaks_N=[600.0, 450.0], impulse_durations_s=[0.1, 0.07], noise_std=0.0,
              fs=200.0, duration_s=4.0, effects=EFFECTS[case])
    half, _ = simulate_free_decay(load_config(ROOT / "configs" / "uts-halfcar.yaml"), 4, "anti-oppositional",
                                  20e5, **kw)
    topo = load_vehicle_config(ROOT / "configs" / "vehicles" / "uts-halfcar-topology.yaml")
    post, _ = post_free_decay(topo, **kw)
    assert [e.impulse_station for e in post.events] == ["left", "right"]
    b, off = 0.75, half.sprung_sensor_offset_m  # the stations' y; the half-car's sensors at ±offset
    for e_half, e_post in zip(half.events, post.events, strict=True):
        sl, sr, wl, wr = (half.channel(e_half.acceleration, c) for c in half.channels[:4])
        bl, br = post.columns(e_post.acceleration, "body").T
        want = np.column_stack([(sl + sr) / 2, (sl - sr) / (2 * off), wl, wr])  # bounce, roll, wheels
        wheels = post.columns(e_post.acceleration, "wheel")
        got = np.column_stack([(bl + br) / 2, (bl - br) / (2 * b), wheels])
        assert np.max(np.abs(got - want) / np.abs(want).max(axis=0)) < 1e-8  # round-off of the stiff steps
