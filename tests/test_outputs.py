"""Output folders that never collide (fresh defaults under runs/, --force on one folder only), consistent
file names, and `his predict` comparing several configs."""

from __future__ import annotations

import json
from datetime import datetime

import pandas as pd
import pytest

from hiscli.errors import InputError
from hiscli.output.folders import atomic_output, fresh_folder


def test_fresh_folder_never_reuses_a_name(tmp_path):
    now = datetime(2026, 12, 15, 0, 1, 2)
    a = fresh_folder("predict", "mc4-ao-20bar", root=tmp_path, now=now)
    assert a == tmp_path / "predict-mc4-ao-20bar-20261215-000102"
    a.mkdir()
    b = fresh_folder("predict", "mc4-ao-20bar", root=tmp_path, now=now)
    assert b.name == a.name + "-2"
    b.mkdir()
    assert fresh_folder("predict", "mc4-ao-20bar", root=tmp_path, now=now).name == a.name + "-3"
    assert fresh_folder("fit-free", "a b/../c", root=tmp_path, now=now).parent == tmp_path  # no path tricks


@pytest.mark.slow
def test_default_out_is_fresh_and_printed(run_his, tmp_path, config_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    outs = []
    for _ in range(2):
        code, stdout, err = run_his("predict", config_path, "--mass-config", "4", "--pressure", "20 bar",
                                    "--points", "20")
        assert code == 0, err
        outs.append(stdout.splitlines()[0].rsplit("-> ", 1)[1])
    assert outs[0] != outs[1]
    for o in outs:
        assert o.startswith("runs/predict-mc4-ao-20bar-")
        assert json.loads((tmp_path / o / "summary.json").read_text())["command"] == "predict"


@pytest.mark.slow
def test_force_replaces_that_folder_and_nothing_beside_it(run_his, tmp_path, config_path):
    parent = tmp_path / "results" / "predict"
    for name in ("table3-mc1", "mc4-ao", "target"):
        assert run_his("predict", config_path, "--points", "20", "--out", parent / name)[0] == 0
    (parent / "notes.txt").write_text("mine")
    before = {p: p.read_bytes() for p in parent.rglob("*") if p.is_file() and "target" not in p.parts}
    code, _, err = run_his("predict", config_path, "--points", "30", "--pressure", "15 bar",
                           "--out", parent / "target", "--force")
    assert code == 0, err
    after = {p: p.read_bytes() for p in parent.rglob("*") if p.is_file() and "target" not in p.parts}
    assert after == before  # every sibling file byte for byte
    assert sorted(p.name for p in parent.iterdir()) == ["mc4-ao", "notes.txt", "table3-mc1", "target"]
    s = json.loads((parent / "target" / "summary.json").read_text())
    assert s["setup"]["mean_pressures_Pa"] == [15e5]


def test_force_never_replaces_a_folder_of_output_folders(run_his, tmp_path, config_path):
    parent = tmp_path / "results" / "predict"
    assert run_his("predict", config_path, "--points", "20", "--out", parent / "table3-mc1")[0] == 0
    code, _, err = run_his("predict", config_path, "--points", "20", "--out", parent, "--force")
    assert code == 2 and "holds other output folders" in err and len(err.strip().splitlines()) == 1, err
    assert (parent / "table3-mc1" / "summary.json").is_file()
    with pytest.raises(InputError, match="holds other output folders"):
        with atomic_output(tmp_path / "results", force=True):
            pass


def test_predict_names_every_pressure_alike(run_his, tmp_path, config_path):
    out = tmp_path / "p"
    code, _, err = run_his("predict", config_path, "--mass-config", "4", "--pressure", "15 bar",
                           "--pressure", "20 bar", "--points", "40", "--out", out)
    assert code == 0, err
    for name in ("transmissibility_15bar.csv", "transmissibility_20bar.csv"):
        assert (out / name).is_file()
    # the contract's transmissibility.csv is the first pressure's
    assert (out / "transmissibility.csv").read_bytes() == (out / "transmissibility_15bar.csv").read_bytes()
    s = json.loads((out / "summary.json").read_text())
    assert [x["transmissibility_csv"] for x in s["setups"]] == ["transmissibility_15bar.csv",
                                                               "transmissibility_20bar.csv"]


@pytest.mark.slow
def test_predict_compares_two_configs_side_by_side(run_his, tmp_path, config_path):
    """A larger gas volume: softer hydraulic roll stiffness, lower anti-oppositional roll ω_n. Each column
    group equals the single-config prediction."""
    big = tmp_path / "big-gas.yaml"
    text = config_path.read_text()
    assert "gas_volume: 241 cm^3" in text
    big.write_text(text.replace("gas_volume: 241 cm^3", "gas_volume: 300 cm^3"))
    setup = ("--mass-config", "4", "--pressure", "20 bar", "--points", "40")
    code, stdout, err = run_his("predict", config_path, big, *setup, "--out", tmp_path / "both")
    assert code == 0, err
    both = pd.read_csv(tmp_path / "both" / "modes.csv").set_index("mode")
    assert "uts-halfcar: omega_n_rad_s" in stdout and "big-gas: omega_n_rad_s" in stdout
    assert both.loc["roll", "big-gas: omega_n_rad_s"] < 0.99 * both.loc["roll", "uts-halfcar: omega_n_rad_s"]
    for cfg, label in ((config_path, "uts-halfcar"), (big, "big-gas")):
        assert run_his("predict", cfg, *setup, "--out", tmp_path / label)[0] == 0
        one = pd.read_csv(tmp_path / label / "modes.csv").set_index("mode")
        for q in ("omega_n_rad_s", "frequency_Hz", "zeta"):
            pd.testing.assert_series_equal(both[f"{label}: {q}"], one[q], check_names=False)
        curve = pd.read_csv(tmp_path / "both" / f"transmissibility_{label}_20bar.csv")
        pd.testing.assert_frame_equal(curve, pd.read_csv(tmp_path / label / "transmissibility_20bar.csv"))
    md = (tmp_path / "both" / "modes.md").read_text()
    assert "big-gas: zeta" in md
    for f in ("transmissibility.png", "transmissibility.pdf"):
        assert (tmp_path / "both" / f).stat().st_size > 0
    s = json.loads((tmp_path / "both" / "summary.json").read_text())
    assert [c["label"] for c in s["configs"]] == ["uts-halfcar", "big-gas"]
    assert {m["name"] for m in s["modes"]} >= {"bounce", "roll"}


@pytest.mark.slow
def test_no_figures_leaves_out_the_png_and_pdf_and_nothing_else(run_his, tmp_path, config_path):
    """fit-forced on one committed sweep with and without figures: the same files but the PNG and PDF, and the
    same summary.json but for the command line (and time) it records."""
    sweep = config_path.parents[1] / "rig_data" / "nominal" / "stepped-sine_mc4_ao_20bar.h5"
    runs = {}
    for flag in ("--figures", "--no-figures"):
        code, _, err = run_his("fit-forced", config_path, sweep, flag, "--out", tmp_path / flag)
        assert code == 0, err
        runs[flag] = {p.name for p in (tmp_path / flag).iterdir()}
    figures = {n for n in runs["--figures"] if n.endswith((".png", ".pdf"))}
    assert figures and runs["--no-figures"] == runs["--figures"] - figures
    a, b = (json.loads((tmp_path / f / "summary.json").read_text()) for f in runs)
    assert a["provenance"].pop("command_line") != b["provenance"].pop("command_line")
    a["provenance"].pop("created"), b["provenance"].pop("created")
    assert a == b
