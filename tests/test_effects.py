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


def test_registry_holds_the_effects_of_the_spec(cfg):
    assert list(effects())[:len(BUILTINS)] == list(BUILTINS)
    names = [c.name for c in library(cfg)]
    assert names[:len(BUILTINS)] == list(BUILTINS)
    for c in library(cfg):  # every null is inside its bounds and maps to "absent"
        for p in c.params:
            assert p.lower <= p.null <= p.upper and p.lower <= p.start <= p.upper, (c.name, p)
        assert c.to_effect(c.null_values()) is None, c.name


def test_unknown_effect_names_the_key_and_the_nearest_name(config_path):
    with pytest.raises(InputError) as e:
        load_config(config_path, ["effects.coulomb_fricton.force=2"])
    assert "coulomb_fricton" in str(e.value) and "coulomb_friction" in str(e.value)


@pytest.mark.parametrize("name", BUILTINS)
@pytest.mark.slow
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
    assert lib["top_mount_compliance"].to_effect({"compliance": 1e-12, "damping_time": 5e-3}) is None
    # a damping time on a stiff mount: the damping stays inside the schema
    stiff = lib["top_mount_compliance"].to_effect({"compliance": 2e-10, "damping_time": 1e-2})
    assert stiff["damping"] <= 1e7
    # an added fluid compliance near zero: not a 1e12 Pa modulus, but the nominal lines
    assert lib["fluid_compliance"].to_effect({"compliance": 1e-13}) is None
    assert lib["gas_polytropic"].to_effect({"n": 1.4, "thermal_rate": 1e-7}) is None
    assert lib["coulomb_friction"].to_effect({"force": 0.0}) is None
    assert lib["valve_nonlinearity"].to_effect({"knee_flow": 1e-3, "slope_ratio": 1.0}) is None
    for name in ("top_mount_compliance", "fluid_compliance"):
        vals = {p.name: (1e-13 if p.name == "compliance" else p.upper) for p in lib[name].params}
        assert lib[name].is_null(vals)


@seed(20261215)
@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
@pytest.mark.slow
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


# --- the effects' physics: the parameters the candidates now fit -------------------------------------


def test_thermal_gas_index_between_isothermal_and_polytropic(config_path):
    """n(jω) = (1 + jωτ)/(1 + jωτ/n): → 1 as ωτ → 0, → n as ωτ → ∞, and its phase (the gas spring's loss)
    peaks at ωτ = √n with tan φ = (√n − 1/√n)/2 (Pourmovahed & Otis' linear form)."""
    n, tau = 1.4, 0.2
    c = load_config(config_path, [f"effects.gas_polytropic.n={n}",
                                  f"effects.gas_polytropic.thermal_time_constant={tau}"])
    acc = halfcar_from_config(c, 4, "anti-oppositional", 20e5).hyd.accumulator
    x = np.array([1e-5, 1e5]) / tau
    idx = acc.index(1j * x)
    assert idx[0] == pytest.approx(1.0, abs=1e-4) and idx[1] == pytest.approx(n, rel=1e-4)
    w = np.geomspace(1e-2, 1e2, 4001) / tau
    phase = np.angle(acc.index(1j * w))
    assert w[np.argmax(phase)] * tau == pytest.approx(np.sqrt(n), rel=5e-3)
    assert np.tan(phase.max()) == pytest.approx((np.sqrt(n) - 1 / np.sqrt(n)) / 2, rel=1e-5)
    # the accumulator impedance is the gas law's n(s) p_m/(s V_m) (Z_a of his-physics.md, no valve)
    s = 1j * w[:5]
    np.testing.assert_allclose(acc.impedance(s), acc.index(s) * acc.mean_pressure_abs / (s * acc.mean_volume))


def test_mount_condensation_is_the_series_combination(config_path, cfg):
    """B(s) with a mount k(1 + jη) + sc equals the mechanics plus Eᵀ [K_c (K_c + k_m)⁻¹ k_m] E (struts and
    mounts in series, a second derivation), and the series stiffness has the Kelvin–Voigt limits:
    the elastic k at ω → 0 and the rigid strut (no mount) as c ω → ∞."""
    k, c, eta = 2e5, 3e3, 0.15
    cm = load_config(config_path, [f"effects.top_mount_compliance.stiffness={k}",
                                   f"effects.top_mount_compliance.damping={c}",
                                   f"effects.top_mount_compliance.loss_factor={eta}"])
    hc = halfcar_from_config(cm, 4, "anti-oppositional", 20e5)
    base = halfcar_from_config(cfg, 4, "anti-oppositional", 20e5)
    s = 1j * hz_to_rad(np.array([0.5, 3.0, 12.0]))
    Kc = base.strut_stiffness(s)
    km = (k * (1 + 1j * eta) + s * c)[:, None, None] * np.eye(2)
    series = Kc @ np.linalg.solve(Kc + km, km)
    E = base.E
    expect = base.dynamic_stiffness(s) - E.T @ Kc @ E + E.T @ series @ E  # rigid struts -> struts + mounts
    np.testing.assert_allclose(hc.dynamic_stiffness(s), expect, rtol=1e-9, atol=1e-6)
    mount = hc.mount_stiffness(np.array([1e-9j, 1e9j]))
    assert mount[0] == pytest.approx(k * (1 + 1j * eta), rel=1e-9)  # quasi-static: the elastic mount
    assert abs(mount[1]) > 1e4 * abs(Kc).max()  # high frequency: the damper locks the mount


@pytest.mark.parametrize("name, truth, config_params", [
    ("top_mount_compliance", {"compliance": 5e-7, "damping_time": 1.6e-3},
     {"stiffness": 2e6, "damping": 3200.0}),
    ("gas_polytropic", {"n": 1.3, "thermal_rate": 5.0}, {"n": 1.3, "thermal_time_constant": 0.2}),
])
def test_candidates_recover_the_new_parameters(cfg, name, truth, config_params):
    """The mount's damping and the gas' thermal rate are fitted by the candidates: least squares over the
    candidate's parameters, through its mapping to the config, recovers them from the model's own
    transmissibilities (three setups), starting from the candidate's start."""
    from scipy.optimize import least_squares

    cand = {c.name: c for c in library(cfg)}[name]
    setups = [(4, "anti-oppositional", 15e5), (4, "anti-synchronous", 20e5), (4, "anti-oppositional", 25e5)]

    def response(c):
        return np.concatenate([halfcar_from_config(c, *su).transmissibility(OMEGA).magnitudes().ravel()
                               for su in setups])

    data = response(with_effects(cfg, {name: config_params}))
    assert cand.to_effect(truth) == pytest.approx(config_params)

    def resid(x):
        vals = dict(zip(cand.param_names, x * [p.scale for p in cand.params], strict=True))
        return np.log(response(with_effects(cfg, {name: cand.to_effect(vals)}))) - np.log(data)

    x0 = np.array([p.start / p.scale for p in cand.params])
    lo = [p.lower / p.scale for p in cand.params]
    hi = [p.upper / p.scale for p in cand.params]
    fit = least_squares(resid, x0, bounds=(lo, hi), x_scale="jac", xtol=1e-12, ftol=1e-12)
    got = dict(zip(cand.param_names, fit.x * [p.scale for p in cand.params], strict=True))
    for p, v in truth.items():
        assert got[p] == pytest.approx(v, rel=1e-3), (got, truth)


def _rig_vs_model(cfg, fx, freqs, arrangement="anti-oppositional"):
    """|T| of the rig's small-amplitude steady state over the model's, and the model's over nominal."""
    from hiscli.rig import simulate_stepped_sine

    rec, _ = simulate_stepped_sine(cfg, 4, arrangement, 20e5, amplitude=1e-4, noise_std=0.0, fs=400.0,
                                   frequencies_hz=freqs, effects=fx)
    rig = []
    for step in rec.steps:
        a = step.acceleration
        t = np.arange(a.shape[0]) / rec.sample_rate_Hz
        w = 2 * np.pi * step.frequency_hz
        X = np.column_stack([np.ones_like(t), np.cos(w * t), np.sin(w * t)])
        bounce, roll = rec.bounce_roll(a)
        amp = [abs(complex(*np.linalg.lstsq(X, y, rcond=None)[0][1:])) for y in
               (rec.channel(a, "wheel_left"), rec.channel(a, "wheel_right"), bounce, roll)]
        rig.append(np.array(amp[1:]) / amp[0])
    model = with_effects(cfg, fx)
    fd = halfcar_from_config(model, 4, arrangement, 20e5).transmissibility(hz_to_rad(freqs)).magnitudes()
    nominal = halfcar_from_config(cfg, 4, arrangement, 20e5).transmissibility(hz_to_rad(freqs)).magnitudes()
    return np.array(rig) / fd, fd / nominal


@pytest.mark.slow
def test_thermal_gas_rig_matches_the_model(cfg):
    """The rig's gas energy equation (temperature state, heat exchange n/τ) and the model's n(s) are two
    implementations of one law: at ωτ ~ 1 their steady states agree within 1 %, where τ moves |T| by > 3 %."""
    fx = {"gas_polytropic": {"n": 1.4, "thermal_time_constant": 0.05}}
    ratio, effect = _rig_vs_model(cfg, fx, np.array([1.0, 2.5, 3.2, 4.5, 8.0]))
    assert np.abs(ratio - 1).max() < 0.01, ratio
    assert np.abs(effect - 1).max() > 0.03, effect


@pytest.mark.slow
def test_kelvin_voigt_lossy_mount_rig_matches_the_model(cfg):
    """A mount with both viscous damping and a loss factor: the rig (c + η k/ω at each step) and the model
    (k(1 + jη) + jωc) agree within 1 %; the damping and loss move |T| by > 3 % against the elastic mount."""
    freqs = np.array([2.0, 3.0, 6.0, 11.0])
    fx = {"top_mount_compliance": {"stiffness": 1e5, "damping": 400.0, "loss_factor": 0.1}}
    ratio, _ = _rig_vs_model(cfg, fx, freqs, "anti-synchronous")
    assert np.abs(ratio - 1).max() < 0.01, ratio
    elastic = with_effects(cfg, {"top_mount_compliance": {"stiffness": 1e5}})
    lossy = with_effects(cfg, fx)
    t_e, t_l = (halfcar_from_config(c, 4, "anti-synchronous", 20e5).transmissibility(hz_to_rad(freqs))
                .magnitudes() for c in (elastic, lossy))
    assert np.abs(t_l / t_e - 1).max() > 0.03


def test_configs_with_effects_pickle(config_path):
    """The `effects:` model is built from the registry at import; configs holding it still pickle (process
    pools, caches), as `hiscli.config.schema.Effects`."""
    import pickle

    c = load_config(config_path, ["effects.coulomb_friction.force=3", "effects.gas_polytropic.n=1.3"])
    assert pickle.loads(pickle.dumps(c)) == c
    # and so do models holding every built-in effect's element
    every = with_effects(c, {cand.name: cand.to_effect({p.name: p.start for p in cand.params})
                             for cand in library(c)})
    hc = halfcar_from_config(every, 4, "anti-oppositional", 20e5)
    again = pickle.loads(pickle.dumps(hc))
    np.testing.assert_array_equal(again.transmissibility(OMEGA, 2.6e-3).magnitudes(),
                                  hc.transmissibility(OMEGA, 2.6e-3).magnitudes())
