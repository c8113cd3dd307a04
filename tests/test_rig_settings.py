"""The rig simulators' settings objects (hiscli.rig.settings): a call with `RigRun` and the experiment's own
settings gives the same bytes as the call with the same values as keywords (the second method), keywords
override the objects' fields, and an unknown keyword is refused as Python refuses one."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hiscli.config import load_config
from hiscli.rig import (
    Pushes,
    RigRun,
    SineSteps,
    simulate_broadband,
    simulate_free_decay,
    simulate_stepped_sine,
)

CFG = load_config(Path(__file__).resolve().parents[1] / "configs" / "uts-halfcar.yaml")


def _same(a, b) -> None:
    blocks_a, blocks_b = (*a[0].events, *a[0].steps), (*b[0].events, *b[0].steps)
    assert len(blocks_a) == len(blocks_b) > 0
    for x, y in zip(blocks_a, blocks_b, strict=True):
        assert np.array_equal(x.acceleration, y.acceleration)
    assert a[1] == b[1]  # the truth


def test_objects_and_keywords_give_the_same_recording():
    rig = RigRun(seed=7, fs=200.0, noise_std=0.05, extra_channels=("pressure_A",))
    _same(simulate_free_decay(CFG, 1, run=rig, pushes=Pushes(n_events=2, duration_s=3.0)),
          simulate_free_decay(CFG, 1, seed=7, fs=200.0, noise_std=0.05, extra_channels=("pressure_A",),
                              n_events=2, duration_s=3.0))
    steps = SineSteps(frequencies_hz=[2.0, 6.0], min_record_s=1.0, min_cycles=4.0, amplitude=1e-3)
    _same(simulate_stepped_sine(CFG, 4, "anti-oppositional", 20e5, run=rig, steps=steps),
          simulate_stepped_sine(CFG, 4, "anti-oppositional", 20e5, seed=7, fs=200.0, noise_std=0.05,
                                extra_channels=("pressure_A",), frequencies_hz=[2.0, 6.0], min_record_s=1.0,
                                min_cycles=4.0, amplitude=1e-3))


def test_keywords_override_the_objects_fields():
    kw = dict(fs=200.0, n_events=1, duration_s=2.0)
    a, _ = simulate_free_decay(CFG, 1, run=RigRun(seed=1), seed=2, **kw)
    b, _ = simulate_free_decay(CFG, 1, seed=2, **kw)
    c, _ = simulate_free_decay(CFG, 1, seed=1, **kw)
    assert np.array_equal(a.events[0].acceleration, b.events[0].acceleration)
    assert not np.array_equal(a.events[0].acceleration, c.events[0].acceleration)  # the seed took


def test_unknown_keyword_is_a_type_error_naming_it():
    with pytest.raises(TypeError, match="n_event\\b"):
        simulate_free_decay(CFG, 1, n_event=2)
    with pytest.raises(TypeError, match="n_events"):  # a free-decay setting is not the stepped sine's
        simulate_stepped_sine(CFG, 4, n_events=2)


def test_broadband_keeps_its_own_default_rate():
    rec, _ = simulate_broadband(CFG, 4, duration_s=16.0, n_runs=1, noise_std=0.0)
    assert rec.sample_rate_Hz == 200.0
