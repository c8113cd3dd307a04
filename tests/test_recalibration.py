"""Recalibration (specs/effects.md): the `uncertain:` block, a circuit's own accumulator in the model and the
virtual rig, and the `recalibrate:<key>` candidates.

References: ranges computed here from the config's own numbers; the virtual rig (independent of the model)
for a circuit's own gas volume; today's config for "the same value in both circuits is today's model".
"""

from __future__ import annotations

import numpy as np
import pytest

from hiscli.config import load_config
from hiscli.config.uncertain import values
from hiscli.diagnosis.effects import with_effects
from hiscli.diagnosis.recalibration import recalibration_library
from hiscli.errors import InputError
from hiscli.model import halfcar_from_config
from hiscli.rig import build_system, resolve_setup, simulate_stepped_sine

CONFIG = "configs/uts-halfcar.yaml"
NO_UNCERTAIN = "uncertain={}"


@pytest.fixture(scope="module")
def cfg():
    return load_config(CONFIG)


# --- 1. the uncertain: block ---------------------------------------------------------------------------


def test_rig_of_record_declares_the_table_of_rig_of_record_md(cfg):
    """Every row of "What a lab typically gets wrong", expanded per mass config, side and circuit, in SI."""
    got = {u.key: u for u in values(cfg)}
    for n, mc in cfg.mass_configs.items():
        u = got[f"mass_configs.{n}.sprung_mass"]
        assert (u.lower, u.upper) == pytest.approx((0.97 * mc.sprung_mass, 1.03 * mc.sprung_mass), rel=1e-12)
        u = got[f"mass_configs.{n}.roll_inertia"]
        assert (u.lower, u.upper) == pytest.approx((0.9 * mc.roll_inertia, 1.1 * mc.roll_inertia), rel=1e-12)
    for side in ("left", "right"):
        for what in ("suspension_stiffness", "tyre_stiffness"):
            k, u = getattr(getattr(cfg.mechanics, what), side), got[f"mechanics.{what}.{side}"]
            assert (u.value, u.lower, u.upper) == pytest.approx((k, 0.9 * k, 1.1 * k), rel=1e-12)
        for what in ("suspension_damping", "tyre_damping"):
            u = got[f"mechanics.{what}.{side}"]
            assert (u.value, u.lower, u.upper) == (0.0, 0.0, 2000.0)  # 0 .. 2 kN*s/m
    v0 = cfg.hydraulics.accumulator.gas_volume
    for c in ("A", "B"):  # a circuit without its own accumulator: the shared one's value
        u = got[f"hydraulics.circuits.{c}.accumulator.gas_volume"]
        assert (u.value, u.lower, u.upper) == pytest.approx((v0, 0.5 * v0, 1.5 * v0), rel=1e-12)
    assert "sprung_sensor_offset" in got
    assert len(got) == 2 * len(cfg.mass_configs) + 8 + 2 + 1


@pytest.mark.parametrize("item, needle", [
    ("uncertain.mass_configs.*.roll_inertai=±10 %",
     "uncertain.mass_configs.*.roll_inertai: unknown key: mass_configs.1.roll_inertai is not a value of the "
     "config (did you mean `roll_inertia`?)"),
    ("uncertain.mechanics.tyre_damping.left=1 .. 2 kN*s/m",
     "uncertain.mechanics.tyre_damping.left: the range '1 .. 2 kN*s/m' (1000 N*s/m .. 2000 N*s/m) excludes "
     "the config's value 0 N*s/m"),
    ("uncertain.mechanics.tyre_damping.left=0 .. 2 kN",
     "uncertain.mechanics.tyre_damping.left: '0 .. 2 kN': '0 kN' is not a damping"),
    ("uncertain.mass_configs.4.roll_inertia=±10 kg", "'10 kg' is not an inertia"),
    ("uncertain.mass_configs.4.roll_inertia=10 %", "cannot read '10 %' as a range"),
    ("uncertain.mechanics.tyre_damping.left=±10 %", "a relative range of a value that is 0 is empty"),
    ("uncertain.mechanics.tyre_damping.left=-1 .. 2 kN*s/m", "must not be negative"),
    ("uncertain.name=±1 %", "uncertain.name: unknown key"),
])
def test_uncertain_block_is_validated_strictly(item, needle):
    with pytest.raises(InputError) as err:
        load_config(CONFIG, [NO_UNCERTAIN, item])
    assert needle in str(err.value)
    assert len(str(err.value).splitlines()) == 1  # one problem, one line


def test_check_config_refuses_a_bad_range_with_exit_2(capsys):
    from hiscli.cli.main import main

    code = main(["check-config", CONFIG, "--set", "uncertain.mass_configs.4.sprung_mass=600 .. 610 kg"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert "uncertain.mass_configs.4.sprung_mass: the range '600 .. 610 kg'" in err and "excludes" in err


# --- 2. a circuit's own accumulator ----------------------------------------------------------------------

OWN = ["hydraulics.circuits.A.accumulator.gas_volume=241 cm^3",
       "hydraulics.circuits.B.accumulator.gas_volume=241 cm^3"]
LOW_B = ["hydraulics.circuits.B.accumulator.gas_volume=120 cm^3"]


def test_the_same_gas_volume_in_both_circuits_is_todays_model_and_rig_exactly(cfg):
    own = load_config(CONFIG, OWN)
    w = 2 * np.pi * np.linspace(0.5, 20, 40)
    for arr in ("anti-oppositional", "anti-synchronous"):
        a = halfcar_from_config(cfg, 4, arr, 20e5).transmissibility(w).magnitudes()
        b = halfcar_from_config(own, 4, arr, 20e5).transmissibility(w).magnitudes()
        assert np.array_equal(a, b)
        s1 = build_system(resolve_setup(cfg, 4, arr, 20e5))
        s2 = build_system(resolve_setup(own, 4, arr, 20e5))
        for m in ("A", "Bu", "F", "J", "Ju", "j0"):
            assert np.array_equal(getattr(s1, m), getattr(s2, m)), m


def test_one_circuit_short_of_gas_model_against_rig_in_the_linear_limit(cfg):
    """Circuit B at half the gas: the rig's 0.1 mm response (noise-free) is the model's with B's own
    volume within 0.2 %, and not today's model (which misses by > 5 % somewhere)."""
    low = load_config(CONFIG, LOW_B)
    f = np.array([1.0, 1.6, 2.4, 3.2, 4.5, 7.0, 10.0])
    for arr in ("anti-oppositional", "anti-synchronous"):
        rec, _ = simulate_stepped_sine(low, 4, arr, 20e5, amplitude=1e-4, noise_std=0.0, frequencies_hz=f)
        rig = np.array([_harmonics(rec, s) for s in rec.steps])
        own = halfcar_from_config(low, 4, arr, 20e5).transmissibility(2 * np.pi * f)
        shared = halfcar_from_config(cfg, 4, arr, 20e5).transmissibility(2 * np.pi * f)
        own = np.abs(np.column_stack([own.wheel_right, own.bounce, own.roll]))
        shared = np.abs(np.column_stack([shared.wheel_right, shared.bounce, shared.roll]))
        assert np.max(np.abs(np.abs(rig) / own - 1)) < 2e-3, arr
        assert np.max(np.abs(np.abs(rig) / shared - 1)) > 0.05, arr


def _harmonics(rec, step) -> list[complex]:
    """First harmonics of right wheel, bounce and roll over the left wheel's (least squares)."""
    fs, w = rec.sample_rate_Hz, 2 * np.pi * step.frequency_hz
    a = step.acceleration
    t = np.arange(a.shape[0]) / fs
    X = np.column_stack([np.ones_like(t), np.cos(w * t), np.sin(w * t)])

    def h(x):
        c = np.linalg.lstsq(X, x, rcond=None)[0]
        return complex(c[1], -c[2])

    bounce, roll = rec.bounce_roll(a)
    wl = h(rec.channel(a, "wheel_left"))
    return [h(rec.channel(a, "wheel_right")) / wl, h(bounce) / wl, h(roll) / wl]


def test_a_circuit_accumulator_is_checked_against_its_shell():
    with pytest.raises(InputError, match="circuits.B.accumulator: gas_volume"):
        load_config(CONFIG, [NO_UNCERTAIN, "hydraulics.circuits.B.accumulator.gas_volume=330 cm^3"])
    load_config(CONFIG, [NO_UNCERTAIN, "hydraulics.circuits.B.accumulator={gas_volume: 330 cm^3, "
                                       "shell_volume: 400 cm^3}"])


# --- 3. the candidates ------------------------------------------------------------------------------------


def test_one_candidate_per_declared_value_its_null_the_config(cfg):
    lib = {c.name: c for c in recalibration_library(cfg, mass_configs=[4])}
    assert "recalibrate:mass_configs.4.roll_inertia" in lib and "recalibrate:mass_configs.1.roll_inertia" \
        not in lib  # a mass config the data do not hold moves nothing
    assert not any("sprung_sensor_offset" in n for n in lib)  # the offset bounds sensor_offset_error
    for c in lib.values():
        p = c.params[0]
        assert p.lower <= p.null <= p.upper and p.lower < p.start <= p.upper
        assert c.to_effect({"value": p.null}) is None
        null = with_effects(cfg, {c.name: c.to_effect({"value": p.null})})
        assert null.model_dump() == cfg.model_dump()  # the null is the config itself
    gas = lib["recalibrate:hydraulics.circuits.B.accumulator.gas_volume"].params[0]
    assert gas.upper == pytest.approx(cfg.hydraulics.accumulator.shell_volume, rel=1e-9)  # not 1.5 × 241
    assert gas.lower == pytest.approx(0.5 * cfg.hydraulics.accumulator.gas_volume, rel=1e-12)


def test_a_recalibrated_value_enters_the_config_and_says_so_plainly(cfg):
    lib = {c.name: c for c in recalibration_library(cfg)}
    c = lib["recalibrate:mass_configs.4.roll_inertia"]
    fx = c.to_effect({"value": 1.08 * 261.3})
    assert fx["ratio"] == pytest.approx(1.08) and fx["value"] == pytest.approx(282.204)
    assert fx["statement"] == ("the config's roll inertia of mass config 4 looks 8 % low (fitted 282.204 "
                               "kg*m^2, config 261.3 kg*m^2)")
    assert with_effects(cfg, {c.name: fx}).mass_configs[4].roll_inertia == pytest.approx(282.204)
    d = lib["recalibrate:mechanics.tyre_damping.right"]
    fx = d.to_effect({"value": 1000.0})
    assert fx["ratio"] is None and fx["statement"] == ("the config's tyre damping (right) is 0 N*s/m; the "
                                                       "data ask for 1000 N*s/m")
    g = lib["recalibrate:hydraulics.circuits.B.accumulator.gas_volume"]
    out = with_effects(cfg, {g.name: g.to_effect({"value": 0.7 * 241e-6})})
    assert out.hydraulics.circuits["B"].accumulator.gas_volume == pytest.approx(168.7e-6)
    assert out.hydraulics.circuits["A"].accumulator is None
    assert "looks 30 % high" in g.describe(0.7 * 241e-6)


def test_the_declared_offset_bounds_sensor_offset_error_and_adds_no_candidate(cfg):
    from types import SimpleNamespace

    from hiscli.diagnosis.recalibration import non_effect_candidates

    data = SimpleNamespace(frf=[SimpleNamespace(mass_config=4)], modal=[SimpleNamespace(mass_config=1)],
                           common_offset=lambda: 0.6)
    lib = {c.name: c for c in non_effect_candidates(cfg, data)}
    (p,) = lib["sensor_offset_error"].params
    assert (p.null, p.lower, p.upper) == pytest.approx((0.6, 0.55, 0.65), rel=1e-12)  # ±5 cm
    assert [n for n in lib if "offset" in n] == ["sensor_offset_error"]
    held = {n.split(".")[1] for n in lib if n.startswith("recalibrate:mass_configs.")}
    assert held == {"1", "4"}  # the mass configs the data hold
    bare = load_config(CONFIG, [NO_UNCERTAIN])
    (p,) = {c.name: c for c in non_effect_candidates(bare, data)}["sensor_offset_error"].params
    assert (p.lower, p.upper) == pytest.approx((0.3, 0.9))  # undeclared: 0.5-1.5 times the stated


def test_structural_damping_gives_way_to_the_declared_dampings(tmp_path, config_path):
    """The rig of record declares every suspension and tyre damping uncertain: `structural_damping` would
    be the same physics under a second name (an ambiguity by construction), so it is left out; a config
    that declares none keeps it, and one that declares only the tyres keeps it too."""
    import re

    from hiscli.config.load import load_config
    from hiscli.diagnosis.effects import library
    from hiscli.diagnosis.recalibration import superseded

    def names(cfg):
        return {c.name for c in superseded(library(cfg), cfg)}

    assert "structural_damping" in {c.name for c in library(load_config(config_path))}
    assert "structural_damping" not in names(load_config(config_path))
    text = config_path.read_text(encoding="utf-8")
    bare = tmp_path / "bare.yaml"
    bare.write_text(re.sub(r"\nuncertain:\n(  .*\n)+", "\n", text), encoding="utf-8")
    assert not load_config(bare).uncertain  # the block is gone
    assert "structural_damping" in names(load_config(bare))
    tyres = tmp_path / "tyres.yaml"
    tyres.write_text(re.sub(r"\n  mechanics\.suspension_damping\.\*:.*\n", "\n", text), encoding="utf-8")
    assert len(load_config(tyres).uncertain) == 7 and "structural_damping" in names(load_config(tyres))


def test_a_recalibration_of_a_value_an_effect_adds_to_stands_for_it():
    """`effect_of`: the power study scores a named tyre-damping recalibration as structural damping."""
    from hiscli.diagnosis.recalibration import effect_of
    from hiscli.study.power import score

    assert effect_of("recalibrate:mechanics.tyre_damping.right") == "structural_damping"
    assert effect_of("recalibrate:mass_configs.4.roll_inertia") == "recalibrate:mass_configs.4.roll_inertia"
    assert effect_of("coulomb_friction") == "coulomb_friction"
    case = {"kind": "single", "truth": "structural_damping", "expect": ["structural_damping"], "exit_code": 0,
            "outcome": "named", "named": ["recalibrate:mechanics.tyre_damping.right"]}
    assert score(case)["correct"] and not score(case)["wrong"]
    assert not score({**case, "named": ["gas_polytropic"]})["correct"]
