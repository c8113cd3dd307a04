"""Describing functions against energy per cycle (a second method), and their null limits."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from hiscli.config import load_config
from hiscli.effects.coulomb_friction import coulomb_df
from hiscli.effects.valve_nonlinearity import saturation_df, valve_df
from hiscli.model import halfcar_from_config
from hiscli.model.describing import gas_law_df
from hiscli.units import hz_to_rad

OMEGA = hz_to_rad(np.arange(0.5, 20.01, 0.25))


@pytest.mark.parametrize("n", [1.0, 1.4])
def test_gas_law_df_is_the_first_fourier_coefficient(n):
    for eps in (0.01, 0.1, 0.3, 0.6, 0.9):  # the closed form ₂F₁ up to EPS_MAX
        p1 = quad(lambda phi, e=eps: (1 - e * np.sin(phi)) ** (-n) * np.sin(phi), 0, 2 * np.pi)[0] / np.pi
        assert gas_law_df(np.array([eps]), n)[0] == pytest.approx(p1 / (n * eps), rel=1e-10)
    # small-swing expansion 1 + (n+1)(n+2)ε²/8
    assert gas_law_df(np.array([0.02]), n)[0] == pytest.approx(1 + (n + 1) * (n + 2) * 0.02**2 / 8, rel=1e-6)


def test_valve_df_dissipates_the_energy_of_the_piecewise_law():
    k, knee, r = 2.665e9, 1e-4, 0.3

    def dp(q):
        a = abs(q)
        return np.sign(q) * (k * a if a <= knee else k * knee + r * k * (a - knee))

    for Q in (5e-5, 2e-4, 1e-3):
        # energy per cycle ∮ Δp dV = ∫ Δp(Q sin φ) Q sin φ dφ/ω  =  π k_eq Q²/ω
        e = quad(lambda phi, a=Q: dp(a * np.sin(phi)) * a * np.sin(phi), 0, 2 * np.pi, limit=200)[0]
        assert valve_df(np.array([Q]), knee, r)[0] * k == pytest.approx(e / (np.pi * Q**2), rel=1e-6)
    assert saturation_df(np.array([1.0]))[0] == 1.0
    assert valve_df(np.array([1e-6]), knee, r)[0] == 1.0  # below the knee: linear


def test_friction_df_dissipates_the_energy_of_its_law():
    F, w, ve = 40.0, 12.0, 5e-4
    for X in (1e-5, 2e-4, 2e-3, 2e-2):
        V = w * X
        # energy per cycle of F tanh(v/v_ε) under v = V cos: ∮ f dx = ∫ F tanh(V cos θ/v_ε) V cos θ dθ/ω
        e = quad(lambda th, a=V: F * np.tanh(a * np.cos(th) / ve) * a * np.cos(th), 0, 2 * np.pi,
                 limit=400)[0] / w
        c = coulomb_df(F, np.array([w]), np.array([X]), ve)[0]
        assert np.pi * c * w * X**2 == pytest.approx(e, rel=1e-4)
    # Coulomb limit far above the regularising velocity: 4 F X per cycle
    c = coulomb_df(F, np.array([w]), np.array([0.05]), ve)[0]
    assert np.pi * c * w * 0.05**2 == pytest.approx(4 * F * 0.05, rel=1e-3)
    assert coulomb_df(F, np.array([w]), np.array([0.0]), ve)[0] == pytest.approx(F / ve)


def test_null_effects_reproduce_the_nominal_model_exactly(config_path):
    base = halfcar_from_config(load_config(config_path), 4, "anti-oppositional", 20e5)
    nulls = ["effects.valve_nonlinearity.knee_flow=1e-4", "effects.valve_nonlinearity.slope_ratio=1",
             "effects.coulomb_friction.force=0", "effects.gas_polytropic.n=1.4"]
    null = halfcar_from_config(load_config(config_path, nulls), 4, "anti-oppositional", 20e5)
    for amp in (None, 2.6e-3):
        a = base.transmissibility(OMEGA, amp).magnitudes()
        b = null.transmissibility(OMEGA, amp).magnitudes()
        np.testing.assert_allclose(b, a, rtol=1e-12)


def test_vanishing_amplitude_gives_the_linear_model(cfg):
    hc = halfcar_from_config(cfg, 4, "anti-oppositional", 25e5)
    np.testing.assert_allclose(hc.transmissibility(OMEGA, 1e-9).magnitudes(),
                               hc.transmissibility(OMEGA).magnitudes(), rtol=1e-9)


def test_gas_law_df_stiffens_the_roll_mode_at_25_bar(cfg):
    """At ±2.6 mm the gas volume swings by over 10 % near roll resonance; the stiffer gas spring moves
    the roll peak up and raises it (less valve flow per unit gas stiffness)."""
    hc = halfcar_from_config(cfg, 4, "anti-oppositional", 25e5)
    f = np.linspace(2.0, 6.0, 801)
    lin = hc.transmissibility(hz_to_rad(f))
    res = hc.response(hz_to_rad(f), 2.6e-3)
    assert res.info["converged"].all()
    assert res.info["max_gas_swing"] > 0.1
    assert f[np.argmax(np.abs(res.transmissibility.roll))] > f[np.argmax(np.abs(lin.roll))]


def test_valve_blow_off_and_friction_describing_functions_act_where_their_physics_says(config_path):
    cfg = load_config(config_path)
    base = halfcar_from_config(cfg, 4, "anti-oppositional", 20e5)
    blow = halfcar_from_config(load_config(config_path, ["effects.valve_nonlinearity.knee_flow=2e-5",
                                                         "effects.valve_nonlinearity.slope_ratio=0.4"]),
                               4, "anti-oppositional", 20e5)
    f = hz_to_rad(np.linspace(6, 16, 201))
    # blow-off lowers the valves' damping of wheel hop: the right-wheel response there rises
    assert np.abs(blow.transmissibility(f, 2.6e-3).wheel_right).max() > \
        1.05 * np.abs(base.transmissibility(f, 2.6e-3).wheel_right).max()
    fr = halfcar_from_config(load_config(config_path, ["effects.coulomb_friction.force=40"]),
                             4, "anti-oppositional", 20e5)
    # friction's equivalent damping grows as the amplitude falls
    r_small = fr.response(OMEGA, 0.5e-3)
    r_large = fr.response(OMEGA, 5e-3)
    for r in (r_small, r_large):
        assert r.info["converged"].mean() > 0.95  # near stick the fixed point may stall: flagged
    ok = r_small.info["converged"] & r_large.info["converged"]
    small, large = r_small.info["strut_damping"][ok], r_large.info["strut_damping"][ok]
    assert np.all(small >= large)  # equal only where both are stuck at the rigid cap
    assert np.mean(small > large) > 0.8


def test_fluid_compliance_softens_and_vanishes_at_a_stiff_modulus(config_path, cfg):
    """The added compliance 1/β enters to first order: the change of |T| falls tenfold from β = 1e10 to
    1e11 Pa (the top of the plausible range) and is small there."""
    base = halfcar_from_config(cfg, 4, "anti-oppositional", 20e5)
    ref = base.transmissibility(OMEGA).magnitudes()

    def change(beta: float) -> float:
        c = load_config(config_path, [f"effects.fluid_compliance.bulk_modulus={beta}"])
        model = halfcar_from_config(c, 4, "anti-oppositional", 20e5)
        return float(np.max(np.abs(model.transmissibility(OMEGA).magnitudes() / ref - 1)))

    assert change(1e11) < 5e-3
    assert change(1e10) / change(1e11) == pytest.approx(10.0, rel=0.1)
    soft = halfcar_from_config(load_config(config_path, ["effects.fluid_compliance.bulk_modulus=1e8"]),
                               4, "anti-oppositional", 20e5)
    assert soft.modes()["roll"].omega_n < 0.99 * base.modes()["roll"].omega_n
