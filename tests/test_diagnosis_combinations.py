"""Combinations the power study does not hold, as an outside campaign would bring them (synthetic data: the
virtual rig on rig_data/'s programme, `recal_helpers.make_campaign`).

- Both circuits short of gas (a shared precharge leak).  To first order a gas spring's stiffness is
  n p_m/V_m, so a gas index 17.6 % high mimics 15 % less gas.  The index a nitrogen accumulator can have is
  bounded by the gas's isentropic exponent (`gas_polytropic.N_PLAUSIBLE_MAX`, checked here against a
  Peng-Robinson nitrogen as the second method); above it the index is implausible and the two circuits'
  volumes are named.
- A suspension spring off beside a valve with a smooth knee.  At seed 3 the pairs first ranked are the
  valve beside a sensor gain and beside a gas index, which tie, each leaving the held-out gap open (at
  seeds 1 and 2 the right pair is found at once).  At 6ae49a9 the search ended there, `partial` with the
  valve alone; at 031343f the valve was named alone and the next step found the spring.  Now the spring is
  among the valve's partners screened beside its own fit (`Selector._partners`), and the pair is named
  at the first step (the tie itself: `tests/test_pair_look_alike.py`).
- A fluid compliance beside a roll inertia off.  The two close the held-out gap (χ²/n 1.27 against the
  practical threshold of 1.32 at n = 222) and leave it just above the noise, where a gas index and a gain
  on wheel_right are look-alikes of the rest.  Neither is needed, so the outcome is `named`, not
  `ambiguous` (it was, at a held-out χ²/n of 1.70 once the look-alike was taken out).
- A roll inertia 8 % off beside a regularised friction (0.8 N, built up over 4 mm/s).  At seed 2 the pair
  first ranked was the roll inertia with a valve whose knee sat at 1.003e-5 ± 2.0e-6 m³/s, a standard error
  from the 1e-5 below which a valve is a friction in disguise; it was named (held-out χ²/n 0.93).  Now that
  knee is pinned at its bound (`outcomes.pinned_at_bound`), and the friction is found among the roll
  inertia's partners screened beside its own fit (`Selector._partners`).
- A roll inertia off in a mass config that only a free decay holds.  The held-out sweeps (mass config 4)
  cannot see it, so the outcome is `none`; the decay's miss is reported with the value it would ask for,
  never named (`hiscli.diagnosis.unseen`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from recal_helpers import CONFIG, diagnose, make_campaign
from scipy.optimize import brentq

from hiscli.config import load_config
from hiscli.diagnosis.outcomes import implausible
from hiscli.effects import gas_polytropic

GAS = "hydraulics.circuits.{}.accumulator.gas_volume"
KNEE = {"knee_flow": 8e-5, "slope_ratio": 0.5, "sharpness": 0.6}


def nitrogen_isentropic_exponent(p_abs: float, T: float = 293.15) -> float:
    """k = γ·(−(V/p)(∂p/∂V)_T) of nitrogen on the Peng-Robinson equation of state, p = RT/(V − b) −
    a(T)/(V² + 2bV − b²), with c_v = 5R/2 + T a''(T) L, L = ln[(V + (1+√2)b)/(V + (1−√2)b)]/(2√2 b), and
    c_p = c_v − T (∂p/∂T)²/(∂p/∂V)."""
    R, Tc, Pc, w = 8.314462, 126.19, 33.958e5, 0.0372
    kap = 0.37464 + 1.54226 * w - 0.26992 * w**2
    b = 0.07780 * R * Tc / Pc

    def a(t):
        return 0.45724 * R**2 * Tc**2 / Pc * (1 + kap * (1 - np.sqrt(t / Tc))) ** 2

    def p(t, v):
        return R * t / (v - b) - a(t) / (v * v + 2 * b * v - b * b)

    v, h = brentq(lambda x: p(T, x) - p_abs, 1.01 * b, 10 * R * T / p_abs), 1e-2
    ln = np.log((v + (1 + np.sqrt(2)) * b) / (v + (1 - np.sqrt(2)) * b)) / (2 * np.sqrt(2) * b)
    cv = 2.5 * R + T * (a(T + h) - 2 * a(T) + a(T - h)) / h**2 * ln
    dpdt = (p(T + h, v) - p(T - h, v)) / (2 * h)
    dpdv = (p(T, v * (1 + 1e-6)) - p(T, v * (1 - 1e-6))) / (2e-6 * v)
    return (cv - T * dpdt**2 / dpdv) / cv * (-v / p_abs) * dpdv


def test_the_plausible_gas_index_holds_nitrogen_at_the_rigs_pressures_and_not_a_lost_volume():
    assert nitrogen_isentropic_exponent(1e5) == pytest.approx(1.40, abs=2e-3)  # the ideal diatomic gas
    k27, k100 = nitrogen_isentropic_exponent(27e5), nitrogen_isentropic_exponent(100e5)  # 25 bar gauge
    assert k27 < gas_polytropic.N_PLAUSIBLE_MAX < k100
    cand = gas_polytropic.EFFECT.candidate(load_config(CONFIG))
    assert implausible(cand, {"n": k27, "thermal_rate": 0.0}) == []
    # the index that mimics 15 % less gas: n₀/0.85
    assert implausible(cand, {"n": 1.4 / 0.85, "thermal_rate": 0.0}) == ["n = 1.647 outside 1..1.5"]


@pytest.mark.slow
def test_both_circuits_short_of_gas_name_both_volumes_not_a_gas_index(tmp_path):
    paths = make_campaign(tmp_path / "rec", ["hydraulics.accumulator.gas_volume=205 cm^3"], seed=1)
    s = diagnose(paths, tmp_path / "diag")
    assert s["outcome"] == "named"
    assert sorted(s["named_effects"]) == ["recalibrate:" + GAS.format(c) for c in "AB"]
    for c in "AB":
        assert s["effects"]["recalibrate:" + GAS.format(c)]["value"] == pytest.approx(205e-6, rel=5e-3)


@pytest.mark.slow
def test_a_spring_off_beside_a_smooth_knee_is_found_among_the_valves_partners(tmp_path):
    sets = ["mechanics.suspension_stiffness.left=19.6 kN/m",
            *(f"effects.valve_nonlinearity.{k}={v}" for k, v in KNEE.items())]
    s = diagnose(make_campaign(tmp_path / "rec", sets, seed=3, f_step=0.5), tmp_path / "diag")
    first = [p["pair"] for st in s["steps"] if st.get("step") == 1 and "pairs" in st for p in st["pairs"]]
    assert "valve_nonlinearity+recalibrate:mechanics.suspension_stiffness.left" in first, "the path"
    assert [st["from"] for st in s["steps"] if "added" in st] == ["pair", "pair"]
    assert s["outcome"] == "named"
    assert s["named_effects"] == ["valve_nonlinearity", "recalibrate:mechanics.suspension_stiffness.left"]
    spring = s["effects"]["recalibrate:mechanics.suspension_stiffness.left"]["value"]
    assert spring == pytest.approx(19.6e3, rel=1e-2)
    valve = s["effects"]["valve_nonlinearity"]
    for k, v in KNEE.items():
        assert valve[k] == pytest.approx(v, rel=0.05), k


@pytest.mark.slow
def test_a_roll_inertia_off_where_only_a_decay_sees_it_is_reported_not_named(tmp_path):
    from hiscli.diagnosis.unseen import UNSEEN_Z

    s = diagnose(make_campaign(tmp_path / "rec", ["mass_configs.2.roll_inertia=288 kg*m^2"], seed=1),
                 tmp_path / "diag")
    assert s["outcome"] == "none" and s["named_effects"] == []  # the held-out sweeps are at the noise
    (miss,) = s["unseen_decays"]
    assert (miss["mass_config"], miss["mode"]) == (2, "roll") and abs(miss["z"]) > UNSEEN_Z
    # ω ∝ I^(−1/2) about: 6 % more inertia, 3 % lower
    assert miss["omega_n_measured_rad_s"] / miss["omega_n_model_rad_s"] == pytest.approx(
        (271.7 / 288) ** 0.5, abs=5e-3)
    assert miss["would"]["mass_configs.2.roll_inertia"] == pytest.approx(288.0, rel=1.5e-2)
    assert miss["would"]["mass_configs.2.sprung_mass"] is None  # no sprung mass in range moves the roll
    assert miss["words"] in s["warnings"] and "mass config 2" in s["recommendation"]


@pytest.mark.slow
def test_a_roll_inertia_off_beside_a_regularised_friction_names_the_friction_not_a_valve(tmp_path):
    sets = ["mass_configs.4.roll_inertia=240 kg*m^2", "effects.coulomb_friction.force=0.8",
            "effects.coulomb_friction.build_up_velocity=0.004"]
    s = diagnose(make_campaign(tmp_path / "rec", sets, seed=2, f_step=1.0), tmp_path / "diag")
    pairs = [p for st in s["steps"] if "pairs" in st for p in st["pairs"]]
    assert any("pinned at a bound: valve_nonlinearity.knee_flow" in p["why"] for p in pairs), "the path"
    assert s["outcome"] == "named"
    assert sorted(s["named_effects"]) == ["coulomb_friction", "recalibrate:mass_configs.4.roll_inertia"]
    assert s["effects"]["coulomb_friction"]["force"] == pytest.approx(0.8, rel=0.05)
    assert s["effects"]["recalibrate:mass_configs.4.roll_inertia"]["value"] == pytest.approx(240, rel=2e-3)


def test_a_decay_miss_no_declared_value_reaches_says_so():
    """A roll inertia 57 % high in mass config 3 (an outside campaign: ω_n 21 % low, 82 σ) is beyond its
    declared ±10 %: the words say that no value in range closes it, rather than stopping short."""
    from hiscli.diagnosis.unseen import UnseenMiss

    miss = UnseenMiss("MC3 anti-oppositional, 10 bar (free decay)", 3, "roll", 14.85, 18.87, -82.1,
                      {"mass_configs.3.sprung_mass": None, "mass_configs.3.roll_inertia": None})
    words = miss.sentence({})
    assert "(-21 %, 82 σ)" in words
    assert "no declared value of mass config 3 within its range closes it" in words
    assert "no declared value" not in replace(miss, would={}).sentence({})


@pytest.mark.slow
def test_a_fluid_compliance_beside_a_roll_inertia_names_both(tmp_path):
    """Both are named, at their values.  Look-alikes used to tie beside them at the threshold (the rule,
    `_unneeded`, is tested on a stand-in: tests/test_unneeded_look_alikes.py); with the gas springs' mean
    volume modelled none is tried.  The held-out gap ends just above G (1.34 against 1.32, `partial`): the
    rig's line compliance (a lumped node per branch) and the model's part above 10 Hz by up to 5e-4 of |T|,
    at the truth too."""
    sets = ["effects.fluid_compliance.bulk_modulus=8e8", "mass_configs.4.roll_inertia=251 kg*m^2"]
    s = diagnose(make_campaign(tmp_path / "rec", sets, seed=1, f_step=0.5), tmp_path / "diag")
    assert s["named_effects"] == ["fluid_compliance", "recalibrate:mass_configs.4.roll_inertia"]
    assert s["ambiguous"] is None
    assert s["reduced_chi2_test_after"] <= 1.1 * s["gap_threshold_reduced_chi2"]
    assert s["effects"]["fluid_compliance"]["bulk_modulus"] == pytest.approx(8e8, rel=0.05)
    assert s["effects"]["recalibrate:mass_configs.4.roll_inertia"]["value"] == pytest.approx(251, rel=2e-3)
