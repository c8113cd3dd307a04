"""The first-contact items of issue 25: what a new user meets first (a default output folder for `his study`,
a fit-forced verdict coherent with its reduced χ², row labels that tell files apart, a report headline that
states conclusions and says when the data are synthetic)."""

from __future__ import annotations

import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GRID = """setup: {mass_config: 4, arrangement: anti-oppositional}
design:
  grid:
    hydraulics.mean_pressure: {from: 10 bar, to: 30 bar, num: 2}
    hydraulics.accumulator.gas_volume: {from: 160 cm^3, to: 320 cm^3, num: 2}
task: {kind: predict, fmax: 20 Hz, frequencies: 100}
chunk: 2
"""


def test_study_without_out_writes_a_fresh_runs_folder_and_says_so(run_his, tmp_path, monkeypatch):
    study = tmp_path / "tiny-map.yaml"
    study.write_text(f"config: {ROOT / 'configs' / 'uts-halfcar.yaml'}\n" + GRID, encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    code, out, err = run_his("study", study, "--serial", "--no-figures")
    assert code == 0, err
    made = sorted((tmp_path / "runs").glob("study-tiny-map-*"))
    assert len(made) == 1 and str(made[0].relative_to(tmp_path)) in out
    assert json.loads((made[0] / "summary.json").read_text())["points"] == 4
    code, again, _ = run_his("study", study, "--serial", "--no-figures")  # a second run never collides
    assert code == 0 and len(list((tmp_path / "runs").glob("study-tiny-map-*"))) == 2
    code, text, _ = run_his("study", "--help")
    assert code == 0 and "runs/study-<study file name>-<time>" in " ".join(text.split())
