"""Acceptance 3 of issue 25 (the reading): a German export of a free-decay campaign (a 3-line preamble,
semicolons, decimal commas, a Latin-1 header with "Beschleunigung ... [m/s²]" and "Zeit [ms]", a pressure in
bar) imports and fits as the pre-cut recording of the same virtual-rig test: ω_n, ζ and Theory 1's k_v,cyl
within 0.3 %, and the pressure keeps its mean.  Synthetic: the virtual rig's `--daq csv` test with its own
circuit A pressure (`--extra-channels pressure_A`: the rig's junction pressure in bar, 10 bar mean, 100 Pa
transducer noise), rewritten by pandas."""

from __future__ import annotations

import json

import pandas as pd
import pytest
import yaml

FREE = ["--kind", "free-decay", "--mass-config", "1", "--pressure", "10 bar", "--seed", "3"]
G0 = 9.80665
GERMAN = {"AI0 body L [g]": "Beschleunigung Aufbau links [m/s²]",
          "AI1 body R [g]": "Beschleunigung Aufbau rechts [m/s²]",
          "AI2 wheel L [m/s^2]": "Beschleunigung Rad links [m/s²]",
          "AI3 wheel R [V]": "Sensor Rad rechts [V]", "P circuit A [bar]": "Druck Kreis A [bar]"}


def _his(*args):
    from hiscli.cli.main import main

    assert main([str(a) for a in args]) == 0, args


def _german(csv, out):
    """The virtual rig's CSV as a German lab program exports it."""
    df = pd.read_csv(csv)
    de = pd.DataFrame({"Zeit [ms]": df["Time [s]"] * 1e3})
    for old, new in GERMAN.items():
        de[new] = df[old] * (G0 if old.endswith("[g]") else 1.0)  # g -> m/s² as the export states
    with open(out, "w", encoding="latin-1", newline="") as fh:
        fh.write("Prüfstand HIS; Halbfahrzeug\nVersuch;Ausschwingen Massenkonfig. 1\nDatum;24.12.2026\n")
        de.to_csv(fh, sep=";", decimal=",", index=False, float_format="%.10g")


def _modes(folder):
    doc = json.loads((folder / "summary.json").read_text())
    return doc["recordings"][0]["modes"], doc["theory1"]["k_v_cyl"]


@pytest.mark.slow
def test_german_free_decay_export_fits_as_the_pre_cut_recording(tmp_path, config_path):
    _his("simulate", config_path, *FREE, "--out", tmp_path / "pre.h5")
    _his("fit-free", config_path, tmp_path / "pre.h5", "--no-figures", "--out", tmp_path / "ff-pre")
    _his("simulate", config_path, *FREE, "--daq", "csv", "--extra-channels", "pressure_A",
         "--out", tmp_path / "rig.csv")
    src = tmp_path / "versuch.csv"
    _german(tmp_path / "rig.csv", src)
    assert "Zeit [ms];Beschleunigung Aufbau links [m/s²]".encode("latin-1") in src.read_bytes()
    rig_map = yaml.safe_load((tmp_path / "rig.map.yaml").read_text())
    chans = {rig: {"from": GERMAN[c["from"]], **{k: v for k, v in c.items() if k in ("scale", "sensitivity")}}
             for rig, c in rig_map["channels"].items()}  # units from the file's header
    m = {"source": {"format": "csv", "delimiter": ";", "decimal": ",", "encoding": "latin-1", "skip_rows": 3,
                    "time_column": "Zeit [ms]"},
         "channels": chans, "setup": rig_map["setup"]}
    (tmp_path / "de.yaml").write_text(yaml.safe_dump(m, allow_unicode=True), encoding="utf-8")
    _his("import", tmp_path / "de.yaml", src, "--out", tmp_path / "de.h5")
    assert len(json.loads((tmp_path / "de.h5.import.json").read_text())["events"]) == 8
    _his("fit-free", config_path, tmp_path / "de.h5", "--no-figures", "--out", tmp_path / "ff-de")
    got, kv = _modes(tmp_path / "ff-de")
    ref, kv_ref = _modes(tmp_path / "ff-pre")
    for mode in ("bounce", "roll"):
        assert got[mode]["omega_n_rad_s"] == pytest.approx(ref[mode]["omega_n_rad_s"], rel=0.003), mode
        assert got[mode]["zeta"] == pytest.approx(ref[mode]["zeta"], rel=0.003), mode
    assert kv == pytest.approx(kv_ref, rel=0.003)
    # the pressure keeps its mean: stored as gauge Pa, each event's mean that of its source samples
    from hiscli.io.recording import read_recording

    rec = read_recording(tmp_path / "de.h5")
    j = rec.channels.index("pressure_A")
    assert rec.unit("pressure_A") == "Pa"
    doc = json.loads((tmp_path / "de.h5.import.json").read_text())
    bar = pd.read_csv(tmp_path / "rig.csv")["P circuit A [bar]"].to_numpy()
    for ev, meta in zip(rec.events, doc["events"], strict=True):
        a = int(round(meta["start_s"] * 500.0))
        src_mean = bar[a:a + len(ev.acceleration)].mean() * 1e5
        assert ev.acceleration[:, j].mean() == pytest.approx(src_mean, rel=1e-9)
        assert ev.acceleration[:, j].mean() == pytest.approx(10e5, rel=0.01)  # setup.mean_pressure
    assert not any("pressure_A" in w for w in rec.import_warnings)
