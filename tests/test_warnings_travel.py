"""Warnings travel (specs/daq-import.md): the import's warnings are stored in the recording (root attribute
`import_warnings`), and every analysis prints them, keeps them in its summary.json per input, and the report
shows them beside the result they concern."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import pytest
import yaml

from hiscli.errors import InputError
from hiscli.io.recording import read_recording, version_of, write_recording

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "rig_data" / "nominal" / "stepped-sine_mc4_ao_20bar.h5"
WARNINGS = ["daq.tdms: sprung_right: polarity disagrees with the other channels", "ünïcode: 5.2 cycles"]


def _with_warnings(src: Path, dst: Path, warnings: list[str], extra_channel: bool = False) -> Path:
    rec = read_recording(src)
    rec.attrs["import_warnings"] = list(warnings)
    if extra_channel:  # a version-2 recording: one more channel
        import numpy as np

        rec.channels = [*rec.channels, "drive_copy"]
        rec.channel_units = [*[rec.unit(c) for c in rec.channels[:-1]], "m"]
        for m in rec.members:
            m.acceleration = np.column_stack([m.acceleration, m.acceleration[:, 0]])
    write_recording(rec, dst)
    return dst


@pytest.mark.parametrize("extra", [False, True], ids=["v1", "v2"])
def test_import_warnings_round_trip_in_both_format_versions(tmp_path, extra):
    out = _with_warnings(SWEEP, tmp_path / "w.h5", WARNINGS, extra)
    with h5py.File(out, "r") as f:
        assert f.attrs["format_version"] == (2 if extra else 1)
        assert [v.decode() if isinstance(v, bytes) else v for v in f.attrs["import_warnings"]] == WARNINGS
    rec = read_recording(out)
    assert rec.import_warnings == WARNINGS and version_of(rec) == (2 if extra else 1)
    assert read_recording(SWEEP).import_warnings == []  # a file without the attribute has none


def test_import_warnings_of_the_wrong_type_are_refused(tmp_path):
    out = tmp_path / "bad.h5"
    shutil.copy(SWEEP, out)
    with h5py.File(out, "r+") as f:
        f.attrs["import_warnings"] = [1, 2]
    with pytest.raises(InputError) as e:
        read_recording(out)
    assert "root attribute import_warnings" in str(e.value)


def _flipped_import(run_his, tmp_path, config_path) -> Path:
    """A virtual-rig free decay through `his import` with its inverted sensor's `scale: -1` left out: exit 2
    naming the channel and the fix; with `checks: {polarity: warn}` a warning (acceptance 4 of issue 25)."""
    src = tmp_path / "fd.csv"
    code, _, _ = run_his("simulate", config_path, "--kind", "free-decay", "--mass-config", "1", "--pressure",
                         "10 bar", "--seed", "3", "--daq", "csv", "--out", src)
    assert code == 0
    m = yaml.safe_load((tmp_path / "fd.map.yaml").read_text())
    assert m["channels"]["sprung_right"].pop("scale") == -1.0  # the sensor the rig mounted upside down
    (tmp_path / "flip.yaml").write_text(yaml.safe_dump(m))
    code, _, err = run_his("import", tmp_path / "flip.yaml", src, "--out", tmp_path / "flip.h5")
    assert code == 2 and not (tmp_path / "flip.h5").exists()  # polarity is an error ...
    (line,) = err.strip().splitlines()
    assert "sprung_right: polarity disagrees" in line and "channels.sprung_right.scale: -1" in line
    m["checks"] = {"polarity": "warn"}  # ... unless the map says warn
    (tmp_path / "flip.yaml").write_text(yaml.safe_dump(m))
    code, _, err = run_his("import", tmp_path / "flip.yaml", src, "--out", tmp_path / "flip.h5")
    assert code == 0 and "sprung_right: polarity" in err
    return tmp_path / "flip.h5"


def test_a_flipped_sensors_warning_reaches_fit_free_and_the_report(run_his, tmp_path, config_path):
    rec = _flipped_import(run_his, tmp_path, config_path)
    stored = read_recording(rec).import_warnings
    assert len(stored) == 1 and "sprung_right: polarity disagrees" in stored[0]
    code, _, err = run_his("fit-free", config_path, rec, "--no-figures", "--out", tmp_path / "res" / "ff")
    assert code == 0
    assert f"his: warning: {rec} (from its import): {stored[0]}" in err.splitlines()
    summary = json.loads((tmp_path / "res" / "ff" / "summary.json").read_text())
    assert summary["recordings"][0]["import_warnings"] == stored

    code, _, _ = run_his("report", tmp_path / "res", "--out", tmp_path / "report")
    assert code == 0
    md = (tmp_path / "report" / "report.md").read_text()
    section = md[md.index("### ff"):]
    verdict, key = section.index("**Theory 1 from free vibration"), section.index("**Key numbers**")
    said = section.index(f"- import warning: {rec}: {stored[0]}")
    assert verdict < said < key  # beside the result it concerns: after the verdict, before the numbers
    findings = md[md.index("## Findings"):md.index("## Free vibration")]
    assert "The import of 1 input(s) warned" in findings
    html = (tmp_path / "report" / "report.html").read_text()
    art = html[html.index('<article id="f-ff"'):]
    assert art.index('class="verdict warn"') < art.index("import-warnings") < art.index("Key numbers")
    assert "sprung_right: polarity disagrees" in art[:art.index("Key numbers")]


def test_fit_forced_keeps_each_recordings_import_warnings(run_his, tmp_path, config_path):
    warned = _with_warnings(SWEEP, tmp_path / "warned.h5", WARNINGS)
    clean = ROOT / "rig_data" / "nominal" / "stepped-sine_mc4_ao_25bar.h5"
    code, _, err = run_his("fit-forced", config_path, warned, clean, "--no-figures", "--out", tmp_path / "fo")
    assert code == 0
    assert sum("(from its import)" in ln for ln in err.splitlines()) == 2
    recs = json.loads((tmp_path / "fo" / "summary.json").read_text())["recordings"]
    assert [r["import_warnings"] for r in recs] == [WARNINGS, []]


def test_diagnose_keeps_the_import_warnings_per_input_and_the_report_shows_them(tmp_path):
    from hiscli.analysis.frf import load_frf
    from hiscli.diagnosis.data import DiagnosisData
    from hiscli.diagnosis.results import DiagnosisResult
    from hiscli.report.findings import view_diagnose

    warned = _with_warnings(SWEEP, tmp_path / "warned.h5", WARNINGS)
    clean = ROOT / "rig_data" / "nominal" / "stepped-sine_mc4_ao_25bar.h5"
    data = DiagnosisData([load_frf(warned), load_frf(clean)], ["train", "test"])
    assert data.import_warnings() == {str(warned): WARNINGS}
    res = DiagnosisResult(outcome="none", import_warnings=data.import_warnings())
    back = DiagnosisResult.model_validate_json(res.model_dump_json(by_alias=True))
    v = view_diagnose(back, "diag")
    assert v.import_warnings == [f"{warned}: {w}" for w in WARNINGS] and v.tone == "warn"
    assert "The import of 1 input(s) warned (2 warning(s)" in v.findings[0][1]


def test_his_diagnose_prints_and_keeps_the_import_warnings(run_his, tmp_path, config_path):
    warned = _with_warnings(SWEEP, tmp_path / "warned.h5", WARNINGS)
    clean = ROOT / "rig_data" / "nominal" / "stepped-sine_mc4_ao_25bar.h5"
    code, _, err = run_his("diagnose", config_path, warned, clean, "--no-figures", "--out", tmp_path / "d")
    assert code == 0, err
    assert [ln for ln in err.splitlines() if "(from its import)" in ln] == [
        f"his: warning: {warned} (from its import): {w}" for w in WARNINGS]
    summary = json.loads((tmp_path / "d" / "summary.json").read_text())
    assert summary["import_warnings"] == {str(warned): WARNINGS}
    assert f"> import warning ({warned}): {WARNINGS[0]}" in (tmp_path / "d" / "report.md").read_text()
