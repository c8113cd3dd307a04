"""The diagnosis' speed-ups give the answers of the plain computations they replace.

Each fast path is checked against an independent, plain evaluation of the same quantity: the cached branch
parts against an element-by-element walk of the circuit, the symmetric-period sums against the full-period
means, the batched Newton against one root at a time, and the undamped-first describing functions against
the damped iteration (and, in tests/test_diagnose.py, the whole diagnosis of a committed campaign both
ways).  No timing is asserted here: `benchmarks/diagnose_speed.py` measures it.
"""

from __future__ import annotations

import numpy as np
import pytest

from hiscli.diagnosis import data as ddata
from hiscli.diagnosis.effects import with_effects
from hiscli.model import halfcar_from_config
from hiscli.model.hydraulics import Medium, circuit_impedance
from hiscli.model.system import ValveSpec, _groups

OMEGA = 2 * np.pi * np.linspace(0.5, 20.0, 60)
CASES = {
    "nominal": {},
    "valve": {"valve_nonlinearity": {"knee_flow": 9e-5, "slope_ratio": 0.5}},
    "friction": {"coulomb_friction": {"force": 1.5}},
    "mount": {"top_mount_compliance": {"stiffness": 6e6, "damping": 300.0}},
    "fluid (lumped lines)": {"fluid_compliance": {"bulk_modulus": 6e8}},
}


def walk(hyd, s, circuit, q_a, q_b):
    """The circuit's transfer, valve and accumulator flows by walking every element with `Medium`."""
    medium = Medium(hyd.fluid, s)

    def elements(specs, chamber, side):
        out = [medium.chamber(hyd.chamber_volumes[chamber])]
        for group in _groups(specs):
            if isinstance(group[0], ValveSpec):
                out.append(medium.valve(group[0].loss_coefficient
                                        * hyd.valve_scale.get(f"{circuit}.{side}", 1.0)))
            else:
                for spec in group:
                    out.append(medium.line(spec.bore, spec.length, hyd.line_model, spec.bulk_modulus,
                                           hyd.segments, spec.name, hyd.line_friction))
        return out

    a, b = hyd.chambers(circuit)
    left = elements(hyd.circuits[circuit][0], a, "left")
    right = elements(hyd.circuits[circuit][1], b, "right")
    L, R = left[0], right[0]
    for el in left[1:]:
        L = L ** el
    for el in right[1:]:
        R = R ** el
    junction = medium.junction(hyd.accumulator.impedance(s, hyd.gas_scale.get(circuit, 1.0)))
    T = L ** junction ** R.reversed
    Z = circuit_impedance(T)
    flows = {}
    q_acc = 0
    for side, els, p, q in (("left", left, Z[:, 0, 0] * q_a + Z[:, 0, 1] * q_b, q_a),
                            ("right", right, Z[:, 1, 0] * q_a + Z[:, 1, 1] * q_b, q_b)):
        x = np.stack([p, q], axis=-1)[..., None]
        for el in els:
            if el.T[0, 0, 1] != 0 and f"{side}_valve" not in flows and el.name == "valve":
                flows[f"{side}_valve"] = x[:, 1, 0]
            x = el.T @ x
        q_acc = q_acc + x[:, 1, 0]
    flows["accumulator"] = q_acc
    return T.T, flows


@pytest.mark.parametrize("case", list(CASES))
def test_cached_branch_parts_reproduce_the_element_walk(cfg, case):
    s = 1j * OMEGA
    rng = np.random.default_rng(11)
    model = halfcar_from_config(with_effects(cfg, CASES[case]), 4, "anti-synchronous", 20e5)
    scales = {k: 1 + 0.3 * rng.random(s.size) for k in ("A.left", "A.right", "B.left", "B.right")}
    from dataclasses import replace

    hyd = replace(model.hyd, valve_scale=scales, gas_scale={"A": 1 + 0.1 * rng.random(s.size)})
    q_a, q_b = rng.normal(size=s.size) + 1j * rng.normal(size=s.size), 1e-4 * rng.normal(size=s.size) + 0j
    for circuit in ("A", "B"):
        T_ref, flows_ref = walk(hyd, s, circuit, q_a, q_b)
        np.testing.assert_allclose(hyd.circuit_transfer(s, circuit).T, T_ref, rtol=1e-12, atol=0)
        flows = hyd.circuit_flows(s, circuit, q_a, q_b)
        for k in ("left_valve", "right_valve", "accumulator"):
            np.testing.assert_allclose(flows[k], flows_ref[k], rtol=1e-10, atol=1e-12 * np.abs(q_a).max())


def test_symmetric_period_sums_equal_the_full_period_means():
    from hiscli.effects.coulomb_friction import FRICTION_VELOCITY, coulomb_df
    from hiscli.model.describing import gas_law_df

    phi = np.linspace(0.0, 2 * np.pi, 1024, endpoint=False)
    om, X = np.linspace(1.0, 130.0, 40)[:, None], np.logspace(-8, -2, 30)[None, :]
    u = (om * X / FRICTION_VELOCITY)[..., None] * np.sin(phi)
    full = 2 * 3.0 * np.mean(np.tanh(u) * np.sin(phi), axis=-1) / (om * X)
    np.testing.assert_allclose(coulomb_df(3.0, om, X), full, rtol=1e-13)
    phi = np.linspace(0.0, 2 * np.pi, 128, endpoint=False)  # the gas law's closed form, ₂F₁, against it
    eps = np.logspace(-4, np.log10(0.9), 50)
    for n in (1.0, 1.4, 1.67):
        full = 2 * np.mean((1 - eps[:, None] * np.sin(phi)) ** (-n) * np.sin(phi), axis=-1) / (n * eps)
        np.testing.assert_allclose(gas_law_df(eps, n), full, rtol=1e-11)


def test_batched_newton_follows_each_root_as_alone(cfg):
    from hiscli.model.modes import _newton, _newton_many

    model = halfcar_from_config(with_effects(cfg, CASES["mount"]), 2, "anti-oppositional", 10e5)
    guesses = [m.s * (1 + 0.02j) for m in model.modes().modes]
    for (s1, it1, ok1), s0 in zip(_newton_many(model, guesses), guesses, strict=True):
        s2, it2, ok2 = _newton(model, s0)
        assert (it1, ok1) == (it2, ok2)
        assert abs(s1 - s2) <= 1e-12 * abs(s2)


@pytest.mark.parametrize("case", ["nominal", "valve", "friction", "mount"])
def test_undamped_describing_functions_reach_the_damped_fixed_point(cfg, case):
    model = halfcar_from_config(with_effects(cfg, CASES[case]), 4, "anti-oppositional", 20e5)
    damped = model.response(OMEGA, 2.6e-3, tol=1e-9)
    fast = ddata.solve_describing(model, OMEGA, 2.6e-3, 1e-9)
    assert np.all(fast.info["converged"])
    np.testing.assert_allclose(fast.y, damped.y, rtol=2e-8)
    # and warm-started from it, for a nearby model (a finite-difference step of a fit)
    near = halfcar_from_config(with_effects(cfg, CASES[case], k_v=2.665e9 * 1.001), 4, "anti-oppositional",
                               20e5)
    ref = near.response(OMEGA, 2.6e-3, tol=1e-9, start=damped.info)
    np.testing.assert_allclose(ddata.solve_describing(near, OMEGA, 2.6e-3, 1e-9, damped.info).y, ref.y,
                               rtol=2e-8)


def test_a_fast_solve_that_does_not_converge_falls_back_to_the_damped_one(cfg, monkeypatch):
    model = halfcar_from_config(with_effects(cfg, CASES["friction"]), 4, "anti-oppositional", 20e5)
    monkeypatch.setattr(ddata, "DF_FAST_ITER", 2)
    res = ddata.solve_describing(model, OMEGA, 2.6e-3, 1e-9)
    ref = model.response(OMEGA, 2.6e-3, tol=1e-9)
    assert res.info["iterations"] == ref.info["iterations"] > 2
    np.testing.assert_array_equal(res.y, ref.y)
