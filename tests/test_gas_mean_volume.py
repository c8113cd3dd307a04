"""The gas springs' mean state under oscillation (`vehicle_effects.mean_gas_volumes`): the cycle's mean
pressure rise, the static balance it moves, and the first-harmonic stiffness at the mean gas volume it sets.
The second method is the virtual rig, which integrates the gas law in time (synthetic data, noise-free)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hiscli.analysis.stepped_sine import process_stepped_sine
from hiscli.config import load_config
from hiscli.model import halfcar_from_config
from hiscli.model import vehicle_effects as ve
from hiscli.model.describing import gas_law_mean
from hiscli.rig.experiments import simulate_stepped_sine

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "uts-halfcar.yaml"
FREQS = np.array([2.5, 3.5, 4.5])  # through the 25 bar bounce and roll peaks (±2.6 mm)
PRESSURES = ("pressure_A", "pressure_B")


def test_the_gas_laws_mean_is_its_cycle_average():
    """m(ε) = ⟨(1 − ε sin φ)^(−n)⟩ by quadrature over a period, and 1 + n(n+1)ε²/4 for small swings."""
    phi = 2 * np.pi * (np.arange(4096) + 0.5) / 4096
    for n in (1.0, 1.4):
        for e in (0.05, 0.3, 0.6):
            assert gas_law_mean(e, n) == pytest.approx(np.mean((1 - e * np.sin(phi)) ** -n), rel=1e-10)
        assert gas_law_mean(1e-3, n) - 1 == pytest.approx(n * (n + 1) / 4 * 1e-6, rel=1e-5)


@pytest.fixture(scope="module")
def unequal():
    """Circuit A's gas at 181 cm³ (B's 241): the rig's stepped sine at 25 bar, and the model's response."""
    cfg = load_config(CONFIG, ["hydraulics.circuits.A.accumulator.gas_volume=181 cm^3"])
    rec, _ = simulate_stepped_sine(cfg, 4, "anti-oppositional", 25e5, frequencies_hz=FREQS, amplitude=2.6e-3,
                                   noise_std=0.0, extra_channels=PRESSURES, fs=500.0)
    return process_stepped_sine(rec), cfg


def test_the_mean_pressure_rise_of_each_circuit_is_the_rigs(unequal):
    """The rig's pressure channels keep their mean: it rises by up to 0.37 bar at 4.5 Hz, nearly alike in
    both circuits though their gas differs (the static balance moves their volumes); the model's within
    2 % of the rise."""
    rig, cfg = unequal
    model = halfcar_from_config(cfg, 4, "anti-oppositional", 25e5)
    rise = model.response(2 * np.pi * FREQS, 2.6e-3).info["mean_pressure_rise"]
    for j, c in enumerate("AB"):
        measured = rig.pressure_mean[:, j] - 25e5
        assert measured.max() > 3e4
        np.testing.assert_allclose(rise[c], measured, rtol=0.02, atol=300.0)


def test_unequal_circuits_transmit_as_on_the_rig_only_with_the_mean_volume(unequal, monkeypatch):
    """|T| of bounce, roll and the right wheel within 0.3 % of the rig's at every step (bounce at 3.5 Hz:
    0.19 %); with the gas held at its charged volume (the mean shift left out) 1.06 % there."""
    rig, cfg = unequal
    w = 2 * np.pi * FREQS

    def worst(t):
        return max(float(np.max(np.abs(np.abs(getattr(t, k)) / np.abs(getattr(rig, k)) - 1)))
                   for k in ("bounce", "roll", "wheel_right"))

    def model():
        return halfcar_from_config(cfg, 4, "anti-oppositional", 25e5).transmissibility(w, 2.6e-3)

    assert worst(model()) < 3e-3
    monkeypatch.setattr(ve, "mean_gas_volumes", lambda step, eps: {k: 1.0 + 0 * x for k, x in eps.items()})
    assert worst(model()) > 1e-2
