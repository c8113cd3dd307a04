"""Map values checked against the rig config at import (issue 25): `setup.mass_config: 7` where the config
has 1-4 is an error naming the key and the valid values, with `--config` or the map's `config:` key; so is
a mean pressure at or below the accumulator precharge.  Synthetic pushes (tests/_import_helpers.py)."""

from __future__ import annotations

import yaml
from _import_helpers import free_map, pushes, write_csv


def _setup(tmp_path, config_path, **setup):
    t, chans, _ = pushes(n_push=2)
    write_csv(tmp_path / "rec.csv", t, chans)
    m = free_map(tmp_path / "map.yaml", setup=setup)
    return m, tmp_path / "rec.csv"


def test_an_unknown_mass_config_is_an_error_at_import(run_his, tmp_path, config_path):
    m, src = _setup(tmp_path, config_path, mass_config=7)
    code, _, err = run_his("import", m, src, "--out", tmp_path / "rec.h5", "--config", config_path)
    assert code == 2 and not (tmp_path / "rec.h5").exists()
    (line,) = err.strip().splitlines()
    assert "setup.mass_config" in line and "mass config 7" in line and "[1, 2, 3, 4]" in line
    d = yaml.safe_load(m.read_text())
    d["config"] = str(config_path)  # the map's own key does the same
    m.write_text(yaml.safe_dump(d))
    code, _, err = run_his("import", m, src, "--out", tmp_path / "rec.h5")
    assert code == 2 and "setup.mass_config" in err


def test_a_known_mass_config_imports_and_a_pressure_below_the_precharge_does_not(run_his, tmp_path,
                                                                                 config_path):
    m, src = _setup(tmp_path, config_path, mass_config=2)
    code, _, err = run_his("import", m, src, "--out", tmp_path / "rec.h5", "--config", config_path)
    assert code == 0, err
    m, src = _setup(tmp_path, config_path, mass_config=2, mean_pressure="1 bar")
    code, _, err = run_his("import", m, src, "--out", tmp_path / "rec2.h5", "--config", config_path)
    assert code == 2 and "setup.mean_pressure" in err and "precharge" in err


def test_without_a_config_the_import_says_what_it_did_not_check_and_the_fits_name_the_file(run_his, tmp_path,
                                                                                           config_path):
    """`mass_config: 7` with no config to check it against: the import says the setup went unchecked, and
    fit-free's refusal names the recording's mass_config (not an option fit-free does not have)."""
    m, src = _setup(tmp_path, config_path, mass_config=7)
    code, _, err = run_his("import", m, src, "--out", tmp_path / "rec.h5")
    assert code == 0, err
    assert f"his: info: {m}: setup not checked against a rig config (--config CONFIG" in err
    rec = tmp_path / "rec.h5"
    code, _, err = run_his("fit-free", config_path, rec, "--no-figures", "--out", tmp_path / "ff")
    assert code == 2 and not (tmp_path / "ff").exists()
    (line,) = err.strip().splitlines()
    assert line == (f"his: error: {rec}: mass_config: mass config 7 is not in the config "
                    "(has [1, 2, 3, 4])") and "--mass-config" not in err


def test_the_models_setup_names_where_its_mass_config_came_from():
    from hiscli.config.setup import mass_config_source

    assert mass_config_source("--pressure") == "--mass-config"
    assert mass_config_source("setup.pressure") == "setup.mass_config"
    assert mass_config_source("runs/a.h5") == "runs/a.h5: mass_config"
