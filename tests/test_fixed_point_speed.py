"""The describing functions' fixed point, Anderson-mixed (`vehicle_effects.fixed_point`), against the plain
relaxation it replaced (`ANDERSON_DEPTH` = 0, the second method): the same transmissibility, the same
finite-difference derivatives a diagnosis's fits take, in fewer iterations.  Half-car of the rig's config,
a valve's knee, dry friction and the gas law alone, on an axis through the body and wheel resonances."""

from __future__ import annotations

import numpy as np
import pytest

from hiscli.diagnosis.data import DF_TOL, solve_describing
from hiscli.diagnosis.effects import with_effects
from hiscli.model import halfcar_from_config, vehicle_effects

OMEGA = 2 * np.pi * np.linspace(0.5, 20.0, 40)
AMPLITUDES = (0.5e-3, 2.6e-3, 8e-3)
CASES = {"valve": {"valve_nonlinearity": {"knee_flow": 9e-5, "slope_ratio": 0.5, "sharpness": 0.5}},
         "friction": {"coulomb_friction": {"force": 1.5}},
         "gas": {}}
STEPS = {"valve": ("valve_nonlinearity", "knee_flow"), "friction": ("coulomb_friction", "force")}


def car(cfg, effects):
    return halfcar_from_config(with_effects(cfg, effects), 4, "anti-oppositional", 20e5)


@pytest.fixture
def plain(monkeypatch):
    def solve(fn, *args, **kw):
        with monkeypatch.context() as m:
            m.setattr(vehicle_effects, "ANDERSON_DEPTH", 0)
            return fn(*args, **kw)

    return solve


@pytest.mark.parametrize("case", list(CASES))
def test_the_mixed_iteration_reaches_the_plain_relaxations_fixed_point(cfg, plain, case):
    model = car(cfg, CASES[case])
    its, its_plain = 0, 0
    for amp in AMPLITUDES:
        res = solve_describing(model, OMEGA, amp, DF_TOL)
        ref = plain(model.response, OMEGA, amp, tol=1e-12, max_iter=2000)
        assert np.all(res.info["converged"]) and np.all(ref.info["converged"])
        T, T_ref = res.transmissibility.series(), ref.transmissibility.series()
        np.testing.assert_allclose(np.abs(T), np.abs(T_ref), rtol=1e-8)
        np.testing.assert_allclose(T, T_ref, rtol=1e-8, atol=1e-8 * np.abs(T_ref).max())
        its += res.info["iterations"]
        its_plain += plain(solve_describing, model, OMEGA, amp, DF_TOL).info["iterations"]
    assert its <= 0.75 * its_plain, (its, its_plain)


@pytest.mark.parametrize("case", list(STEPS))
def test_finite_differences_of_the_fixed_point_are_the_plain_relaxations(cfg, plain, case):
    """d|T|/dθ by the selection's forward step (relative 1e-3), each solve warm-started from the last as the
    Evaluator does, equals the plain relaxation's within 1e-4 of its largest entry."""
    eff, key = STEPS[case]
    base = CASES[case]
    stepped = {**base, eff: {**base[eff], key: base[eff][key] * (1 + 1e-3)}}
    models = [car(cfg, base), car(cfg, stepped)]

    def derivative(amp):
        r0 = solve_describing(models[0], OMEGA, amp, DF_TOL)
        r1 = solve_describing(models[1], OMEGA, amp, DF_TOL, r0.info)
        return np.abs(r1.transmissibility.series()) - np.abs(r0.transmissibility.series())

    for amp in AMPLITUDES:
        d, d_plain = derivative(amp), plain(derivative, amp)
        assert np.abs(d_plain).max() > 1e-6  # the step moves |T|
        np.testing.assert_allclose(d, d_plain, rtol=0, atol=1e-4 * np.abs(d_plain).max())


@pytest.mark.parametrize("case", list(STEPS))
def test_a_fits_default_step_differences_the_fixed_point_cleanly(cfg, plain, case):
    """At `least_squares_fit`'s default step (relative 1e-6) the mixed solves at `DF_TOL` give d|T|/dθ
    within 1e-3 of the exact fixed point's (the plain relaxation at 1e-14); the plain one at `DF_TOL` was
    off by up to 4e-2 when this was written."""
    eff, key = STEPS[case]
    base = CASES[case]
    models = [car(cfg, base), car(cfg, {**base, eff: {**base[eff], key: base[eff][key] * (1 + 1e-6)}})]
    e0 = plain(models[0].response, OMEGA, 2.6e-3, tol=1e-14, max_iter=3000)
    e1 = plain(models[1].response, OMEGA, 2.6e-3, tol=1e-14, max_iter=3000, start=e0.info)
    exact = np.abs(e1.transmissibility.series()) - np.abs(e0.transmissibility.series())
    near = solve_describing(car(cfg, {**base, eff: {**base[eff], key: base[eff][key] * 1.01}}), OMEGA, 2.6e-3,
                            DF_TOL)  # where a fit came from
    r0 = solve_describing(models[0], OMEGA, 2.6e-3, DF_TOL, near.info)
    r1 = solve_describing(models[1], OMEGA, 2.6e-3, DF_TOL, r0.info)
    d = np.abs(r1.transmissibility.series()) - np.abs(r0.transmissibility.series())
    np.testing.assert_allclose(d, exact, rtol=0, atol=1e-3 * np.abs(exact).max())
