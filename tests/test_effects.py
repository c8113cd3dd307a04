"""Effects as plug-ins: the registry, robust candidate parameter spaces, and the effects' physics.

Robust spaces: every candidate, driven at the corners of its bounds and at random points inside them,
maps to a config the validator accepts, and the model built from it (the `his predict` path: linear
transmissibility and modes, and the describing-function solve at a drive amplitude) is finite.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

from hiscli.config import load_config
from hiscli.diagnosis.effects import library, with_effects
from hiscli.effects.registry import BUILTINS, effects
from hiscli.errors import InputError
from hiscli.model import halfcar_from_config
from hiscli.units import hz_to_rad

OMEGA = hz_to_rad(np.geomspace(0.5, 20.0, 24))
SETUPS = [(4, "anti-oppositional", 20e5), (4, "anti-synchronous", 15e5), (1, "anti-oppositional", 10e5)]


def _exercise(cfg, cand, values, k_v=None, setup=SETUPS[0]):
    """values -> config (validated) -> model: linear T, modes, DF solve; all finite."""
    out = with_effects(cfg, {cand.name: cand.to_effect(values)}, k_v)
    mc, arr, p = setup
    hc = halfcar_from_config(out, mc, arr, p)
    lin = hc.transmissibility(OMEGA).magnitudes()
    assert np.all(np.isfinite(lin)), (cand.name, values)
    res = hc.response(OMEGA, 2.6e-3)
    assert np.all(np.isfinite(res.transmissibility.magnitudes())), (cand.name, values)
    modes = hc.modes()
    assert all(np.isfinite(m.omega_n) for m in modes.modes), (cand.name, values)
    return out


def test_registry_holds_the_five_effects_of_the_spec(cfg):
    assert list(effects())[:5] == list(BUILTINS)
    names = [c.name for c in library(cfg)]
    assert names[:5] == list(BUILTINS)
    for c in library(cfg):  # every null is inside its bounds and maps to "absent"
        for p in c.params:
            assert p.lower <= p.null <= p.upper and p.lower <= p.start <= p.upper, (c.name, p)
        assert c.to_effect(c.null_values()) is None, c.name


def test_unknown_effect_names_the_key_and_the_nearest_name(config_path):
    with pytest.raises(InputError) as e:
        load_config(config_path, ["effects.coulomb_fricton.force=2"])
    assert "coulomb_fricton" in str(e.value) and "coulomb_friction" in str(e.value)


@pytest.mark.parametrize("name", BUILTINS)
def test_every_candidate_at_the_corners_of_its_bounds(cfg, name):
    cand = {c.name: c for c in library(cfg)}[name]
    corners = itertools.product(*[(p.lower, p.upper, p.null) for p in cand.params])
    for vals in corners:
        values = dict(zip(cand.param_names, vals, strict=True))
        for k_v in (None, 1e7, 1e12):  # the selector's k_v bounds
            _exercise(cfg, cand, values, k_v)


def test_near_null_values_map_to_absent_not_to_refused_configs(cfg):
    lib = {c.name: c for c in library(cfg)}
    # a compliance fitted near zero: not a 1e12 N/m mount (beyond the schema), but no mount at all
    assert lib["top_mount_compliance"].to_effect({"compliance": 1e-12, "loss_factor": 0.2}) is None
    # an added fluid compliance near zero: not a 1e12 Pa modulus, but the nominal lines
    assert lib["fluid_compliance"].to_effect({"compliance": 1e-13}) is None
    assert lib["gas_polytropic"].to_effect({"n": 1.4, "thermal_rate": 1e-7}) is None
    assert lib["coulomb_friction"].to_effect({"force": 0.0}) is None
    assert lib["valve_nonlinearity"].to_effect({"knee_flow": 1e-3, "slope_ratio": 1.0}) is None
    for name in ("top_mount_compliance", "fluid_compliance"):
        vals = {p.name: (1e-13 if p.name == "compliance" else 0.2) for p in lib[name].params}
        assert lib[name].is_null(vals)


@seed(20261215)
@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_random_points_inside_the_bounds_give_valid_configs_and_finite_models(cfg, data):
    cands = library(cfg)
    cand = data.draw(st.sampled_from(cands), label="candidate")
    values = {}
    for p in cand.params:
        # uniform on a log scale near the null as well as linear: small strengths matter most
        u = data.draw(st.floats(0.0, 1.0), label=p.name)
        log = data.draw(st.booleans(), label=f"{p.name} log")
        span = p.upper - p.lower
        if log and p.null in (p.lower, p.upper) and span > 0:
            x = span * 10.0 ** (-12.0 * u)
            values[p.name] = p.lower + x if p.null == p.lower else p.upper - x
        else:
            values[p.name] = p.lower + u * span
    setup = data.draw(st.sampled_from(SETUPS), label="setup")
    k_v = data.draw(st.sampled_from([None, 1e8, 5e10]), label="k_v")
    _exercise(cfg, cand, values, k_v, setup)


def test_two_candidates_at_once_stay_valid(cfg):
    lib = library(cfg)
    for a, b in itertools.combinations(lib, 2):
        va = {p.name: p.upper for p in a.params}
        vb = {p.name: p.upper for p in b.params}
        out = with_effects(cfg, {a.name: a.to_effect(va), b.name: b.to_effect(vb)})
        hc = halfcar_from_config(out, 4, "anti-oppositional", 20e5)
        assert np.all(np.isfinite(hc.response(OMEGA, 2.6e-3).transmissibility.magnitudes())), (a.name, b.name)
