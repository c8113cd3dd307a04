"""`his import --init SOURCE`: a commented map skeleton from what the file holds, which parses as YAML and,
once its placeholder setup is filled in, imports (synthetic records; a German export and a TDMS file)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import yaml
from _import_helpers import FS, NAMES, pushes

GERMAN_NAMES = {"sprung_left": "Aufbau links [m/s²]", "sprung_right": "Aufbau rechts [m/s²]",
                "wheel_left": "Rad links [m/s²]", "wheel_right": "Rad rechts [m/s²]"}
FILLED = {"arrangement": "anti-oppositional", "mass_config": "1", "mean_pressure": "10 bar",
          "sprung_sensor_offset": "0.6 m"}


def _fill(text: str) -> str:
    """The user's part: each `<fill in>` of the setup replaced by a value."""
    lines = []
    for line in text.splitlines():
        key = line.split(":")[0].strip()
        fill = "<fill in>" in line and not line.lstrip().startswith("#")
        lines.append(line.replace("<fill in>", FILLED[key]) if fill else line)
    return "\n".join(lines) + "\n"


def test_init_on_a_german_export(run_his, tmp_path):
    t, chans, times = pushes()
    rng = np.random.default_rng(4)
    cols = {"Zeit [ms]": t * 1e3, **{GERMAN_NAMES[c]: x for c, x in chans.items()},
            "Druck A [bar]": 10.0 + 0.01 * rng.standard_normal(t.size)}
    src = tmp_path / "versuch07.csv"
    with open(src, "w", encoding="latin-1", newline="") as fh:
        fh.write("Prüfstand HIS;Versuch 7\nDatum;24.12.2026\n\n")
        pd.DataFrame(cols).to_csv(fh, sep=";", decimal=",", index=False, float_format="%.10g")
    code, out, err = run_his("import", "--init", src)
    assert code == 0 and err == "", err
    assert out.startswith("# import map for versuch07.csv") and "<fill in>" in out
    doc = yaml.safe_load(out)
    assert doc["source"] == {"format": "csv", "delimiter": ";", "decimal": ",", "encoding": "latin-1",
                             "skip_rows": 3, "time_column": "Zeit [ms]"}
    froms = {c: v["from"] for c, v in doc["channels"].items()}
    assert froms == {**GERMAN_NAMES, "pressure_A": "Druck A [bar]"}
    assert doc["channels"]["pressure_A"]["unit"] == "bar" and doc["setup"]["kind"] == "free-decay"
    assert "# (5 channels, rate 500 Hz)" in out
    # as written, the placeholders are refused, naming the key
    (tmp_path / "raw.yaml").write_text(out, encoding="utf-8")
    code, _, err = run_his("import", tmp_path / "raw.yaml", src, "--out", tmp_path / "o.h5")
    assert code == 2 and "setup.arrangement" in err
    (tmp_path / "map.yaml").write_text(_fill(out), encoding="utf-8")
    code, _, err = run_his("import", tmp_path / "map.yaml", src, "--out", tmp_path / "o.h5")
    assert code == 0, err
    doc = json.loads((tmp_path / "o.h5.import.json").read_text())
    assert len(doc["events"]) == len(times)
    from hiscli.io.recording import read_recording

    rec = read_recording(tmp_path / "o.h5")
    assert rec.sample_rate_Hz == np.float64(FS) and "pressure_A" in rec.channels


def test_init_on_a_tdms_file(run_his, tmp_path):
    from nptdms import ChannelObject, TdmsWriter

    t, chans, times = pushes()
    order = ["wheel_right", "sprung_right", "wheel_left", "sprung_left"]  # not the rig's order
    with TdmsWriter(str(tmp_path / "r.tdms")) as w:
        w.write_segment([ChannelObject("Rig", NAMES[c], chans[c], properties={
            "wf_increment": 1 / FS, "unit_string": "m/s^2"}) for c in order])
    code, out, err = run_his("import", "--init", tmp_path / "r.tdms")
    assert code == 0, err
    doc = yaml.safe_load(out)
    assert doc["source"] == {"format": "tdms"}
    assert {c: v["from"] for c, v in doc["channels"].items()} == NAMES
    (tmp_path / "map.yaml").write_text(_fill(out), encoding="utf-8")
    code, _, err = run_his("import", tmp_path / "map.yaml", tmp_path / "r.tdms", "--out", tmp_path / "o.h5")
    assert code == 0, err
    assert len(json.loads((tmp_path / "o.h5.import.json").read_text())["events"]) == len(times)


def test_init_says_what_list_says_of_a_cut_file(run_his, tmp_path):
    """A cut MDF (asammdf's own cut: uneven end steps): --init writes its skeleton and, as --list does,
    warns of the time base on stderr (nothing of it reaches stdout, which is the map)."""
    from asammdf import MDF, Signal

    t = np.arange(100) / 10.0
    mdf = MDF(version="4.10")
    mdf.append([Signal(np.sin(t), t, name="acc", unit="m/s2")])
    mdf.cut(start=0.05, stop=5.03).save(tmp_path / "cut.mf4", overwrite=True)
    _, _, list_err = run_his("import", "--list", tmp_path / "cut.mf4")
    code, out, err = run_his("import", "--init", tmp_path / "cut.mf4")
    assert code == 0 and yaml.safe_load(out)["source"] == {"format": "mdf"}
    assert err == list_err and "not uniform within 0.1%" in err and err.startswith("his: warning: ")


def test_init_takes_a_drive_by_its_name_only_where_its_unit_can_be_one(run_his, tmp_path):
    """OWI-Lab's real TDMS (sdypy_io_tdms, good_tdms_2) has an `ambient/displacement min` in '°' (stored as
    'Â°'): not the drive.  An LVDT in V or without a unit is; a channel in mm always is."""
    from nptdms import ChannelObject, TdmsWriter

    x = np.zeros(100)
    chans = [("displacement min", "Â°"), ("LVDT stroke", "V")]
    with TdmsWriter(str(tmp_path / "a.tdms")) as w:
        w.write_segment([ChannelObject("Rig", n, x, properties={"wf_increment": 0.002, "unit_string": u})
                         for n, u in chans])
    code, out, err = run_his("import", "--init", tmp_path / "a.tdms")
    assert code == 0, err
    drive = yaml.safe_load(out)["channels"]["drive"]
    assert drive["from"] == "LVDT stroke" and drive["unit"] == "V" and "sensitivity" in drive
