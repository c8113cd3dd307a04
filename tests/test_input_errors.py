"""Numbers that cannot be misread, and every problem of a config at once, with suggestions."""

from __future__ import annotations

import re

import pytest
from robustness_helpers import assert_error_lines

from hiscli.config import load_config
from hiscli.config.load import problems_error
from hiscli.units import parse_quantity

CLASS_NAME = re.compile(r"\b[A-Z][a-z]+(?:[A-Z][a-z]+)*(?:Error|Exception)\b|ValidationError|Quantity")


def _config(tmp_path, config_path, *replacements):
    text = config_path.read_text()
    for old, new in replacements:
        assert old in text, old
        text = text.replace(old, new, 1)
    p = tmp_path / "rig.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text,dimension,why", [
    ("30,1 mm", "length", "comma"),
    ("1,000 bar", "pressure", "comma"),
    ("2.665e9,", "loss_coefficient", "comma"),
    ("1 000 bar", "pressure", "separated by a space"),
    ("1_000 bar", "pressure", "separator"),
    ("1'000 bar", "pressure", "separator"),
    ("1.2.3 m", "length", "two decimal points"),
    ("٣٠ mm", "length", "digits 0-9"),
])
def test_ambiguous_numerals_are_refused(text, dimension, why):
    with pytest.raises(ValueError, match=why):
        parse_quantity(text, dimension)


@pytest.mark.parametrize("text,dimension,si", [
    ("30.1 mm", "length", 0.0301), ("2.665e9 kg/s/m^4", "loss_coefficient", 2.665e9), (".5 m", "length", 0.5),
    ("-0.5 bar", "pressure", -5e4), ("1.5 GPa", "pressure", 1.5e9), ("241 cm^3", "volume", 241e-6),
    ("347.4 kg*m^2", "inertia", 347.4), ("1e-3", "length", 1e-3),
])
def test_plain_numerals_still_read(text, dimension, si):
    assert parse_quantity(text, dimension) == pytest.approx(si, rel=1e-12)


def test_the_cached_unit_registry_is_a_fresh_one_and_an_unusable_cache_falls_back(tmp_path, monkeypatch):
    """pint's registry from its disk cache converts as one parsed afresh (g is the gram, not g₀); with the
    cache folder a file (cannot be made a folder) the registry is still built, uncached."""
    import pint

    from hiscli import units

    fresh = pint.UnitRegistry(autoconvert_offset_to_baseunit=True)
    cases = ["1 g", "1 bar", "1 degC", "1 mile/hour", "2.665e9 Pa*s/m^3", "1 lbf", "3 psi", "1 mm^3"]
    for cache in (tmp_path / "cache", tmp_path / "cache"):  # parsed and saved, then loaded
        reg = pint.UnitRegistry(autoconvert_offset_to_baseunit=True, cache_folder=cache)
        for q in cases:
            assert reg(q).to_base_units().magnitude == fresh(q).to_base_units().magnitude, q
        assert str(reg("1 g").to_base_units().units) == "kilogram"
    assert any(cache.glob("*.pickle"))
    (tmp_path / "file").write_text("not a folder")
    refusing = _refusing(pint.UnitRegistry.__init__, tmp_path / "file")
    monkeypatch.setattr(pint.UnitRegistry, "__init__", refusing)
    units.ureg.cache_clear()
    try:
        assert units.ureg()("1 g").to("kg").magnitude == 1e-3
    finally:
        units.ureg.cache_clear()


def _refusing(init, folder):
    """UnitRegistry.__init__ with pint's ':auto:' cache folder replaced by `folder`."""
    def patched(self, *args, cache_folder=None, **kw):
        if cache_folder == ":auto:":
            cache_folder = folder / "pint"  # below a file: mkdir fails
        return init(self, *args, cache_folder=cache_folder, **kw)
    return patched


@pytest.mark.parametrize("value", ['"30,1 mm"', '"1,000 bar"', "2.665e9,"])
def test_decimal_comma_in_set_exits_2_saying_so(run_his, tmp_path, config_path, value):
    key = {"m": "hydraulics.cylinder.bore", "r": "hydraulics.mean_pressure", ",": "hydraulics.components."
           "cylinder_valve.loss_coefficient"}[value.strip('"')[-1]]
    code, _, err = run_his("predict", config_path, "--set", f"{key}={value}", "--out", tmp_path / "o")
    assert code == 2 and key in err and "comma" in err and "(from --set)" in err, err
    assert len(assert_error_lines(err)) == 1
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("key,value", [
    ("hydraulics.cylinder.bore", "301 mm"), ("hydraulics.cylinder.bore", "3.01 mm"),
    ("hydraulics.components.hose_1.bore", "127 mm"), ("hydraulics.components.steel_pipe.bore", "1.33 mm"),
    ("hydraulics.cylinder.rod", "1.04 mm"),
])
def test_ten_times_slip_in_a_bore_is_refused(run_his, tmp_path, config_path, key, value):
    code, _, err = run_his("check-config", config_path, "--set", f"{key}={value}")
    # a 3 mm bore is refused already as narrower than the rod
    assert code == 2 and ((key in err and "implausible" in err) or "thinner than the bore" in err), err


@pytest.mark.parametrize("key,value", [
    ("hydraulics.components.hose_1.length", "3 m"), ("hydraulics.components.hose_2.length", "50 mm"),
    ("mechanics.unsprung_mass.left", "511 kg"), ("mechanics.unsprung_mass.right", "5.11 kg"),
    ("mass_configs.4.sprung_mass", "5996 kg"), ("mass_configs.1.sprung_mass", "64.88 kg"),
    ("mass_configs.2.roll_inertia", "2717 kg*m^2"), ("mechanics.half_track", "7.5 m"),
])
def test_ten_times_slip_in_a_length_or_mass_is_warned(run_his, config_path, key, value, caplog):
    code, out, err = run_his("check-config", config_path, "--set", f"{key}={value}")
    assert code == 0, err
    warned = [r.getMessage() for r in caplog.records if r.levelname == "WARNING" and key in r.getMessage()]
    assert warned and "implausible" in warned[0] and "10×" in warned[0], caplog.text


def test_rig_of_record_is_plausible(run_his, config_path, caplog):
    code, _, err = run_his("check-config", config_path)
    assert code == 0 and not [r for r in caplog.records if r.levelname == "WARNING"], caplog.text


def test_rig_configs_in_use_are_plausible(config_path, caplog):
    """Every config of the repository, and the setups the tests and rig_data use, load without a warning."""
    root = config_path.parents[1]
    configs = sorted(root.glob("configs/*.yaml"))
    assert configs
    for c in configs:
        load_config(c)
    for over in (["hydraulics.cylinder.bore=27 mm"], ["hydraulics.accumulator.gas_volume=300 cm^3"]):
        load_config(config_path, over)
    assert not [r for r in caplog.records if r.levelname == "WARNING"], caplog.text


def test_key_typo_shows_the_suggestion_and_every_problem(run_his, tmp_path, config_path):
    bad = _config(tmp_path, config_path, ("    gas_volume: 241 cm^3", "    gas_volum: 241 cm^3"))
    code, _, err = run_his("check-config", bad)
    assert code == 2
    problems = assert_error_lines(err)
    assert err.splitlines()[0] == f"his: error: {bad}: 2 problems"
    assert problems[0].strip() == "hydraulics.accumulator.gas_volum: unknown key (did you mean `gas_volume`?)"
    assert problems[1].strip() == "hydraulics.accumulator.gas_volume: missing required key"


def test_every_problem_is_listed_up_to_the_limit(run_his, tmp_path, config_path):
    bad = _config(tmp_path, config_path, ("  half_track: 0.75 m", "  halftrack: 0.75 m"),
                  ("bore: 30.1 mm", "bore: 30,1 mm"), ("rod: 10.4 mm", "rod: 10.4 mmm"),
                  ("length: 300 mm", "lenght: 300 mm"),
                  ("precharge: 2 bar", "precharge: 20 barr"))
    code, _, err = run_his("check-config", bad, "--set", "hydraulics.fluid.density=lots")
    assert code == 2
    problems = [p.strip() for p in assert_error_lines(err)]
    expect = ["mechanics.halftrack: unknown key (did you mean `half_track`?)",
              "hydraulics.components.hose_1.lenght: unknown key (did you mean `length`?)",
              "mechanics.half_track: missing required key",
              "hydraulics.components.hose_1.length: missing required key",
              "hydraulics.fluid.density: cannot read 'lots' as a quantity",
              "hydraulics.cylinder.bore: '30,1 mm': a comma in a number is ambiguous",
              "hydraulics.cylinder.rod: unknown unit 'mmm' in '10.4 mmm' (did you mean 'mm'?)",
              "hydraulics.accumulator.precharge: unknown unit 'barr' in '20 barr' (did you mean 'bar'?)"]
    assert len(problems) == len(expect), problems
    for e in expect:
        assert any(p.startswith(e) for p in problems), (e, problems)
    assert "(from --set)" in next(p for p in problems if p.startswith("hydraulics.fluid.density"))
    assert not CLASS_NAME.search(err), err
    # beyond the limit: a count
    many = problems_error("x.yaml", [(f"k{i}", "bad") for i in range(25)])
    assert many.details[-1] == "... and 5 more" and len(many.details) == 21


@pytest.mark.parametrize("value,near", [("20 barr", "bar"), ("20 Bar", "bar"), ("5 psii", "psi")])
def test_unknown_unit_gets_the_nearest_unit(run_his, config_path, value, near):
    code, _, err = run_his("check-config", config_path, "--set", f"hydraulics.mean_pressure={value}")
    assert code == 2 and f"did you mean {near!r}?" in err and not CLASS_NAME.search(err), err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("old,new,expect", [
    ("unsprung_mass: {left: 51.1 kg, right: 51.1 kg}", "unsprung_mass: 3",
     "mechanics.unsprung_mass: must be a mapping of keys"),
    ("  fluid:\n    density: 870 kg/m^3\n    viscosity: 0.028 Pa*s\n    bulk_modulus: 1.5 GPa\n",
     "  fluid: [1, 2]\n", "hydraulics.fluid: must be a mapping of keys"),
    ("lumped_segments: 1", "lumped_segments: 1.5", "must be a whole number"),
    ("arrangement: anti-oppositional ", "arrangement: diagonal ", "must be 'anti-oppositional'"),
])
def test_no_python_class_names_reach_the_user(run_his, tmp_path, config_path, old, new, expect):
    bad = _config(tmp_path, config_path, (old, new))
    code, _, err = run_his("check-config", bad)
    assert code == 2 and not CLASS_NAME.search(err), err
    assert "MassLR" not in err and "Fluid" not in err and "instance of" not in err, err
    if expect:
        assert expect in err, err
    assert_error_lines(err)


def test_set_problems_are_all_listed_and_marked(run_his, config_path):
    code, _, err = run_his("check-config", config_path, "--set", "x", "--set", "=3")
    assert code == 2 and err.splitlines()[0] == "his: error: --set: 2 problems", err
    assert len(assert_error_lines(err)) == 2
    code, _, err = run_his("check-config", config_path, "--set", "hydraulics.acumulator.gas_volume=1")
    assert code == 2, err
    assert "hydraulics.acumulator: unknown key (did you mean `accumulator`?) (from --set)" in err
