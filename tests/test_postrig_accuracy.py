"""The four-post rig's step plan is accurate, not only stable, with steep dry friction: fullcar-roll-his with
20 N in every strut (F tanh(δ̇/v_ε), v_ε = 0.5 mm/s), a noise-free bounce sine at 5, 9 and 13 Hz at the
default 500 Hz against a second method, RK4 at 20 substeps per sample (it agrees with 40 to 1e-7)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_postrig import PATTERNS, phasor

import hiscli.rig.stepping as stepping
from hiscli.config.topology import load_vehicle_config
from hiscli.rig.physical import RigOptions
from hiscli.rig.post.experiments import post_stepped_sines

pytestmark = pytest.mark.slow  # its `reference` fixture: among make check's longest (4-6 CPU-s)

CFG = Path(__file__).resolve().parents[1] / "configs" / "vehicles" / "fullcar-roll-his.yaml"
FREQS = np.array([5.0, 9.0, 13.0])
TOL = 1e-3  # relative, on |T| of every accelerometer channel at every frequency


def magnitudes(**kw) -> tuple[np.ndarray, dict]:
    """(steps, channels) |a / ξ_ref| of the body and wheel channels, and the integrator's record."""
    ((rec, truth),) = post_stepped_sines(load_vehicle_config(CFG), [PATTERNS["bounce"]], frequencies_hz=FREQS,
                                         noise_std=0.0, min_record_s=1.0,
                                         effects={"coulomb_friction": {"force": "20 N"}}, **kw)
    names = [c for c in rec.channels if c.startswith(("body_", "wheel_"))]
    fs, out = rec.sample_rate_Hz, []
    for m in rec.steps:
        post, gain = next(iter(m.drive_pattern.items()))
        ref = phasor(rec.channel(m.acceleration, f"drive_{post}"), fs, m.frequency_hz) / gain
        acc = m.acceleration[:, [rec.channels.index(c) for c in names]]
        out.append(np.abs(phasor(acc, fs, m.frequency_hz) / ref))
    return np.array(out), truth["integrator"]


@pytest.fixture(scope="module")
def reference():
    return magnitudes(options=RigOptions(substeps=20))[0]


def test_friction_plan_matches_a_converged_reference(reference):
    got, it = magnitudes()
    err = np.abs(got / reference - 1)
    print(f"default plan {it['method']} x{it['substeps']}: max |T| error {err.max():.2e}")
    assert err.max() < TOL, f"{it}: max |T| error {err.max():.2e} (per step {err.max(axis=1)})"


def test_a_stability_only_plan_misses(reference, monkeypatch):
    """Without the accuracy rule the plan is one ETDRK4 step per sample, off by ~4 % (so the test above can
    fail)."""
    monkeypatch.setattr(stepping, "NONLINEAR_RATE_LIMIT", np.inf)
    got, it = magnitudes()
    assert (it["method"], it["substeps"]) == ("etdrk4", 1)
    assert np.abs(got / reference - 1).max() > 10 * TOL
