"""The first-contact items of issue 25: what a new user meets first (a default output folder for `his study`,
a fit-forced verdict coherent with its reduced χ², row labels that tell files apart, a report headline that
states conclusions and says when the data are synthetic)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from _results_helpers import GRID_STUDY as GRID

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "rig_data" / "nominal" / "stepped-sine_mc4_ao_20bar.h5"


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


def test_misfit_threshold_is_the_practical_two_or_the_chi2_quantile():
    from hiscli.fitting.params import misfit_threshold

    assert misfit_threshold(300) == 2.0 and misfit_threshold(23) == 2.0
    assert misfit_threshold(5) == pytest.approx(15.086 / 5, rel=1e-4)  # χ²₅(0.99) = 15.086 (tables)
    assert misfit_threshold(1) == pytest.approx(6.635, rel=1e-4)  # χ²₁(0.99) = 6.635


def test_fit_forced_verdict_follows_the_reduced_chi2(run_his, cfg, config_path, tmp_path):
    """The nominal 20 bar sweep (virtual rig, nonlinear gas spring): the paper's linear model leaves
    residuals ~5 σ (reduced χ² ≈ 24 ≫ 2), so its k_v is no valve measurement; with describing functions
    the model reaches the noise (reduced χ² ≈ 1) and the verdict is ok (k_v within 0.2 % of the rig's)."""
    from hiscli.analysis.frf import load_frf
    from hiscli.fitting.forced import fit_theory2

    d = load_frf(SWEEP)
    linear = fit_theory2(cfg, [d])
    assert linear.reduced_chi2 > 10 and linear.verdict.startswith("misfit: reduced chi2 = ")
    df = fit_theory2(cfg, [d], describing=True)
    assert df.reduced_chi2 < 2 and df.verdict == "ok"
    assert df.k_v == pytest.approx(2.665e9, rel=2e-3)  # the rig's k_v (rig_data's truth)
    code, out, _ = run_his("fit-forced", config_path, SWEEP, "--no-figures", "--out", tmp_path / "fo")
    assert code == 0
    row = next(ln for ln in out.splitlines() if ln.strip().startswith("anti-oppositional, 20 bar"))
    assert row.split()[-1] == "misfit" and "MODEL MISFIT: reduced chi2" in out
    summary = json.loads((tmp_path / "fo" / "summary.json").read_text())
    assert summary["theory2"]["verdict"].startswith("misfit")


def test_two_files_of_one_setup_get_rows_that_tell_them_apart(run_his, config_path, tmp_path):
    import shutil

    import pandas as pd

    from hiscli.analysis.frf import load_frf, unique_labels

    a, b = tmp_path / "run-a.h5", tmp_path / "run-b.h5"
    for p in (a, b):
        shutil.copy(SWEEP, p)
    other = ROOT / "rig_data" / "nominal" / "stepped-sine_mc4_as_20bar.h5"
    code, out, _ = run_his("fit-forced", config_path, a, b, other, "--no-figures", "--out", tmp_path / "fo")
    assert code == 0
    setups = list(pd.read_csv(tmp_path / "fo" / "table4.csv").setup)
    assert setups == ["anti-oppositional, 20 bar (run-a.h5)", "anti-oppositional, 20 bar (run-b.h5)",
                      "anti-synchronous, 20 bar", "joint"]  # a setup of its own keeps its plain label
    recs = json.loads((tmp_path / "fo" / "summary.json").read_text())["recordings"]
    assert [r["setup"] for r in recs] == setups[:3] and all(s in out for s in setups)
    (tmp_path / "x").mkdir()
    shutil.copy(SWEEP, tmp_path / "x" / "run-a.h5")  # the same file name in another folder: the path
    twin = tmp_path / "x" / "run-a.h5"
    labels = unique_labels([load_frf(a), load_frf(twin)])
    assert labels == [f"anti-oppositional, 20 bar ({a})", f"anti-oppositional, 20 bar ({twin})"]


def test_report_title_states_the_conclusions_and_marks_synthetic_data(run_his, config_path, paper_csv,
                                                                      tmp_path):
    """Theory 1 on the paper's Table 3 (measured) and on a virtual-rig decay (its recording says synthetic),
    Theory 2 on a virtual-rig sweep, and a diagnosis: the title gives each k_v with its data's origin and the
    diagnosis's outcome; the synthetic folders say so beside their verdicts and in their findings."""
    from hiscli.report.html import build_report

    res = tmp_path / "res"
    rig = ROOT / "rig_data" / "nominal" / "free-decay_mc1_ao_10bar.h5"
    for args in (("fit-free", config_path, paper_csv, "--out", res / "paper"),
                 ("fit-free", config_path, rig, "--out", res / "rig"),
                 ("fit-forced", config_path, SWEEP, "--describing-functions", "--out", res / "sweep")):
        code, _, err = run_his(*args, "--no-figures")
        assert code == 0, err
    prov = [json.loads((res / n / "summary.json").read_text())["provenance"]["inputs"][0]
            for n in ("paper", "rig", "sweep")]
    assert [p.get("synthetic") for p in prov] == [None, True, True]
    kv = {n: json.loads((res / n / "summary.json").read_text()) for n in ("paper", "rig", "sweep")}
    diag = res / "diag"
    diag.mkdir()
    (diag / "summary.json").write_text(json.dumps({"command": "diagnose", "outcome": "named",
                                                   "named_effects": ["top_mount_compliance"]}))
    html, md = build_report(res, tmp_path / "report")
    title = md.splitlines()[0]
    t1p, t1r = (f"{kv[n]['theory1']['k_v_cyl'] / 1e9:.4g}" for n in ("paper", "rig"))
    t2 = f"{kv['sweep']['theory2']['k_v'] / 1e9:.4g}"
    assert title == (f"# uts-halfcar: Theory 1 k_v,cyl {t1p} × 10⁹ kg s⁻¹ m⁻⁴ on measured data, {t1r} × 10⁹ "
                     f"on synthetic data; Theory 2 k_v {t2} × 10⁹ on synthetic data; diagnosis named: top "
                     "mount compliance; synthetic (virtual rig) and measured data")
    assert f"<h1>{title[2:]}</h1>" in html
    paper, rigpart = md[md.index("### paper"):md.index("### rig")], md[md.index("### rig"):]
    assert "Synthetic data" not in paper
    beside = rigpart[:rigpart.index("Key numbers")]  # between the verdict and the key numbers
    assert "*Synthetic data: 1 of 1 input(s) are from the virtual rig" in beside
    findings = md[md.index("## Findings"):md.index("## Free vibration")].splitlines()
    assert [ln.endswith("[synthetic data]") for ln in findings if ln.startswith("- ")] == [
        False, True, True, False]  # paper, rig, sweep, the diagnosis (no inputs recorded)
