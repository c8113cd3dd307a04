"""`his study`: study files, designs, the predict task's numbers, failing points, kill and resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hiscli.errors import InputError
from hiscli.model import halfcar_from_config
from hiscli.study.run import prepare
from hiscli.study.store import work_folder
from hiscli.study.tasks import fast_modes, point_setup, predict_point, quasi_static_stiffness, refine_peak
from hiscli.units import P_ATM

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "uts-halfcar.yaml"
HIS = Path(sys.executable).parent / "his"


def write_study(tmp_path: Path, body: str, name: str = "study.yaml") -> Path:
    p = tmp_path / name
    p.write_text(f"config: {CONFIG}\n" + body, encoding="utf-8")
    return p


GRID = """setup: {mass_config: 4, arrangement: anti-oppositional}
design:
  grid:
    hydraulics.mean_pressure: {from: 10 bar, to: 30 bar, num: NP}
    hydraulics.accumulator.gas_volume: {from: 160 cm^3, to: 320 cm^3, num: NV}
task: {kind: predict, fmax: 20 Hz, frequencies: 200}
chunk: CH
"""


def grid_study(tmp_path, n_p=3, n_v=3, chunk=4, name="grid.yaml"):
    body = GRID.replace("NP", str(n_p)).replace("NV", str(n_v)).replace("CH", str(chunk))
    return write_study(tmp_path, body, name)


# --- the predict task's numbers ----------------------------------------------------------------
@pytest.mark.slow
def test_fast_modes_equal_the_full_search_over_the_roll_map():
    """The seeded batched Newton finds the roots the full search of hiscli.model.modes finds, at the
    corners and the middle of the README's map (10-30 bar, 160-320 cm³) and beyond it."""
    prep = prepare(ROOT / "configs" / "studies" / "roll-map.yaml")
    ref = halfcar_from_config(point_setup(prep.base, prep.setup, {})[0], 4, "anti-oppositional").modes()
    corners = [(10, 160), (10, 320), (30, 160), (30, 320), (20, 241), (40, 100), (6, 300), (60, 50)]
    for p_bar, v_cm3 in corners:
        values = {"hydraulics.mean_pressure": p_bar * 1e5, "hydraulics.accumulator.gas_volume": v_cm3 * 1e-6}
        cfg, mc, arr, p = point_setup(prep.base, prep.setup, values)
        model = halfcar_from_config(cfg, mc, arr, p)
        fast, full = fast_modes(model, ref), model.modes()
        assert fast is not None, (p_bar, v_cm3)
        assert [m.name for m in fast.modes] == [m.name for m in full.modes]
        for a, b in zip(fast.modes, full.modes, strict=True):
            assert abs(a.s - b.s) < 1e-9 * abs(b.s), (p_bar, v_cm3, a.name)


@pytest.mark.slow
def test_transmissibility_peaks_against_a_dense_axis():
    """The parabola through the largest sample of 200 points recovers the peak of a 200,000-point axis."""
    prep = prepare(ROOT / "configs" / "studies" / "roll-map.yaml")
    task = {"kind": "predict", "fmax_Hz": 20.0, "frequencies": 200}
    out = predict_point(prep.base, "t", prep.setup, task, {"values": {}, "seed": [0]})
    cfg, mc, arr, p = point_setup(prep.base, prep.setup, {})
    model = halfcar_from_config(cfg, mc, arr, p)
    from hiscli.units import hz_to_rad

    f = np.linspace(0.01, 20.0, 200_000)
    mags = model.transmissibility(hz_to_rad(f)).magnitudes()
    for j, ch in enumerate(("wheel_right", "bounce", "roll")):
        i = np.argmax(mags[:, j])
        assert out[f"{ch}_peak_Hz"] == pytest.approx(f[i], abs=2e-3 * f[i] + 1e-4), ch
        assert out[f"{ch}_peak"] == pytest.approx(mags[i, j], rel=2e-4), ch
    # the parabola's vertex of an exact parabola is exact
    x = np.linspace(0, 1, 11)
    assert refine_peak(x, -(x - 0.537) ** 2 + 3) == pytest.approx((0.537, 3.0), rel=1e-12)


def test_pressure_and_gas_volume_act_only_through_the_gas_stiffness():
    """K_g = n p_m²/(V_0 p_0): two points with the same p_m²/V_0 have the same modes and peaks."""
    prep = prepare(ROOT / "configs" / "studies" / "roll-map.yaml")
    task = {"kind": "predict", "fmax_Hz": 20.0, "frequencies": 200}
    p1, v1 = 12e5, 160e-6
    p2 = 2.0**0.5 * (p1 + P_ATM) - P_ATM  # (p_m)² doubled with V_0 doubled
    out = [predict_point(prep.base, "t", prep.setup, task,
                         {"values": {"hydraulics.mean_pressure": p, "hydraulics.accumulator.gas_volume": v},
                          "seed": [0]}) for p, v in ((p1, v1), (p2, 2 * v1))]
    for k in ("roll_omega_n_rad_s", "roll_zeta", "bounce_zeta", "roll_peak", "k_roll_qs_N_m_rad"):
        assert out[0][k] == pytest.approx(out[1][k], rel=1e-9), k
    values = {"hydraulics.mean_pressure": p2, "hydraulics.accumulator.gas_volume": v1}
    other = predict_point(prep.base, "t", prep.setup, task, {"values": values, "seed": [0]})
    assert other["roll_omega_n_rad_s"] > 1.05 * out[0]["roll_omega_n_rad_s"]


@pytest.mark.parametrize("arrangement", ["anti-oppositional", "anti-synchronous", "none"])
def test_quasi_static_stiffness_is_springs_plus_gas_springs(cfg, arrangement):
    """With the wheels held, K_qs = springs + gas springs K_g = n p_m/V_m (absolute, V_m = V_0 p_0/p_m)
    on the net volume each circuit sends to its accumulator.  Anti-oppositional: roll 2 K_g (A_a + A_p)² b²,
    bounce 2 K_g (A_p − A_a)²; anti-synchronous: roll 0, bounce 4 K_g (A_a² + A_p²)."""
    p = 20e5
    model = halfcar_from_config(cfg, 1, arrangement, p)
    k_b, k_r = quasi_static_stiffness(model)
    me, h = cfg.mechanics, cfg.hydraulics
    ks = me.suspension_stiffness.left + me.suspension_stiffness.right
    b = me.half_track
    a_p = np.pi * h.cylinder.bore**2 / 4
    a_a = a_p - np.pi * h.cylinder.rod**2 / 4
    pm = p + P_ATM
    v_m = h.accumulator.gas_volume * (h.accumulator.precharge + P_ATM) / pm
    kg = h.accumulator.polytropic_index * pm / v_m
    hyd = {"anti-oppositional": (2 * kg * (a_p - a_a) ** 2, 2 * kg * (a_a + a_p) ** 2 * b**2),
           "anti-synchronous": (4 * kg * (a_a**2 + a_p**2), 0.0), "none": (0.0, 0.0)}[arrangement]
    assert k_b == pytest.approx(ks + hyd[0], rel=1e-8)
    assert k_r == pytest.approx(ks * b**2 + hyd[1], rel=1e-8)


# --- study files -------------------------------------------------------------------------------
BAD = [
    ("colour: red\n" + GRID, "colour"),
    (GRID.replace("to: 30 bar", "too: 30 bar"), "design.grid.hydraulics.mean_pressure"),
    (GRID.replace("hydraulics.mean_pressure:", "hydraulics.mean_presure:"), "hydraulics.mean_presure"),
    (GRID.replace("from: 10 bar, to: 30 bar", "from: 10 kg, to: 30 kg"), "hydraulics.mean_pressure"),
    (GRID.replace("kind: predict", "kind: predcit"), "task"),
    (GRID.replace("design:\n", "design:\n  random: {samples: 3, parameters: {a.b: {distribution: normal, "
                  "mean: 1, std: 1}}}\n"), "design"),
    (GRID.replace("  grid:\n    hydraulics.mean_pressure: {from: 10 bar, to: 30 bar, num: NP}\n",
                  "  random:\n    samples: 5\n    parameters:\n      hydraulics.mean_pressure: "
                  "{distribution: normal, mean: 20 bar}\n").replace(
                      "    hydraulics.accumulator.gas_volume: {from: 160 cm^3, to: 320 cm^3, num: NV}\n", ""),
     "design.random.parameters.hydraulics.mean_pressure.std"),
    (GRID.replace("num: NP", "num: 0"), "design.grid.hydraulics.mean_pressure"),
    (GRID.replace("  grid:\n    hydraulics.mean_pressure: {from: 10 bar, to: 30 bar, num: NP}\n",
                  "  random:\n    samples: 5\n    parameters:\n      hydraulics.mean_pressure: "
                  "{distribution: normal, mean: 20 bar, std: 1 kg}\n").replace(
                      "    hydraulics.accumulator.gas_volume: {from: 160 cm^3, to: 320 cm^3, num: NV}\n", ""),
     "design.random.parameters.hydraulics.mean_pressure.std"),
    (GRID.replace("mass_config: 4", "mass_config: 9"), "setup.mass_config"),
    (GRID.replace("chunk: CH", "chunk: 0"), "chunk"),
]


@pytest.mark.parametrize("body,key", BAD)
def test_bad_study_files_exit_2_with_one_line_naming_the_key(run_his, tmp_path, body, key):
    study = write_study(tmp_path, body.replace("NP", "3").replace("NV", "2").replace("CH", "5"))
    code, out, err = run_his("study", study, "--serial", "--out", tmp_path / "o")
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("his: error: ") and key in lines[0], err
    assert not (tmp_path / "o").exists() and not work_folder(tmp_path / "o").exists()


def test_a_missing_config_and_an_existing_output_are_refused(run_his, tmp_path):
    study = tmp_path / "s.yaml"
    study.write_text("config: nowhere.yaml\n" + GRID.replace("NP", "2").replace("NV", "2").replace("CH", "2"))
    code, _, err = run_his("study", study, "--serial", "--out", tmp_path / "o")
    assert code == 2 and "config" in err and "nowhere.yaml" in err
    (tmp_path / "o").mkdir()
    code, _, err = run_his("study", grid_study(tmp_path), "--serial", "--out", tmp_path / "o")
    assert code == 2 and "--force" in err


# --- designs -----------------------------------------------------------------------------------
RANDOM = """setup: {mass_config: 4}
design:
  random:
    method: METHOD
    samples: N
    parameters:
      hydraulics.components.cylinder_valve.loss_coefficient:
        {distribution: lognormal, median: 2.665e9, sigma: 0.1}
      hydraulics.accumulator.gas_volume: {distribution: uniform, low: 200 cm^3, high: 280 cm^3}
      hydraulics.mean_pressure: {distribution: normal, mean: 20 bar, std: 0.5 bar}
seed: 11
task: {kind: predict, frequencies: 100}
"""


def test_monte_carlo_points_depend_only_on_their_index_and_lhs_is_stratified(tmp_path):
    def design(method, n):
        return prepare(write_study(tmp_path, RANDOM.replace("METHOD", method).replace("N", str(n)),
                                   f"{method}{n}.yaml")).design

    a, b = design("monte-carlo", 20), design("monte-carlo", 50)
    assert [p["values"] for p in a.points] == [p["values"] for p in b.points[:20]]
    assert [p["seed"] for p in a.points] == [p["seed"] for p in b.points[:20]]
    v = np.array([p["values"]["hydraulics.accumulator.gas_volume"] for p in b.points])
    assert np.all((v >= 200e-6) & (v <= 280e-6))
    lhs = design("latin-hypercube", 40)
    u = np.array([p["values"]["hydraulics.accumulator.gas_volume"] for p in lhs.points])
    strata = np.floor((u - 200e-6) / 80e-6 * 40).astype(int)
    assert sorted(strata) == list(range(40))  # one sample in each of the 40 strata
    kv = np.array([p["values"]["hydraulics.components.cylinder_valve.loss_coefficient"] for p in b.points])
    assert np.median(np.log(kv / 2.665e9)) == pytest.approx(0.0, abs=0.05)


@pytest.mark.slow
def test_random_study_writes_statistics_and_histograms(run_his, tmp_path):
    study = write_study(tmp_path, RANDOM.replace("METHOD", "monte-carlo").replace("N", "60"))
    code, out, err = run_his("study", study, "--serial", "--out", tmp_path / "o")
    assert code == 0, err
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    from _results_helpers import load_checked

    from hiscli.study.results import StudyResult

    res = load_checked(tmp_path / "o" / "summary.json", StudyResult,
                       {"points": None, "failed": None, "table": None, "engine": None})
    assert res.table_file == s["table"] and res.table().points.iloc[0] == 60
    assert s["points"] == 60 and s["failed"] == 0 and s["engine"] == "serial"
    t = pd.read_parquet(tmp_path / "o" / s["table"])
    st = s["statistics"]["roll_omega_n_rad_s"]
    assert st["mean"] == pytest.approx(t.roll_omega_n_rad_s.mean())
    assert st["p2.5"] < st["median"] < st["p97.5"]
    assert (tmp_path / "o" / "histograms.png").stat().st_size > 0
    # the CSV twin holds the same table
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "o" / "table.csv", keep_default_na=False,
                                              na_values=[""]).drop(columns="error"),
                                  t.drop(columns="error"), check_dtype=False, check_exact=False, rtol=1e-15)


# --- failing points, kill and resume ------------------------------------------------------------
def test_a_point_the_validator_refuses_is_recorded_and_the_others_complete(run_his, tmp_path):
    study = write_study(tmp_path, """setup: {mass_config: 4}
design:
  grid:
    hydraulics.accumulator.precharge: [2 bar, 5 bar, 50 bar, 8 bar]
task: {kind: predict, frequencies: 100}
chunk: 2
""")
    code, out, err = run_his("study", study, "--serial", "--out", tmp_path / "o")
    assert code == 0, err
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["points"] == 4 and s["failed"] == 1
    assert s["failures"][0]["point"] == 2 and "precharge" in s["failures"][0]["error"]
    t = pd.read_parquet(tmp_path / "o" / "table.parquet")
    assert list(t.status) == ["ok", "ok", "failed", "ok"]
    assert np.isnan(t.roll_omega_n_rad_s[2]) and np.all(np.isfinite(t.roll_omega_n_rad_s[[0, 1, 3]]))
    # at a given mean pressure the gas stiffness n p_m²/(V_0 p_0) falls with the precharge; the roll too
    assert t.roll_omega_n_rad_s[0] > t.roll_omega_n_rad_s[1] > t.roll_omega_n_rad_s[3]
    assert "point 2 failed" in out


def _live_in_group(pgid: int) -> list[int]:
    """Processes of a process group that are not zombies (killed, waiting to be reaped)."""
    live = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            live.append(int(stat.parent.name))
    return live


def _store_points(folder: Path) -> int:
    n = 0
    if (folder / "points.jsonl").exists():
        for line in (folder / "points.jsonl").read_text().splitlines():
            try:
                json.loads(line)
                n += 1
            except json.JSONDecodeError:
                pass
    return n


@pytest.mark.slow
@pytest.mark.parametrize("engine", [["--serial"], ["--workers", "2"]], ids=["serial", "local"])
def test_a_killed_study_resumes_without_recomputing_its_points(run_his, tmp_path, engine):
    # 400 points on either engine: on the LocalCluster (load 4) the 60th is stored at 5.2 s and the run ends
    # at 10 s, a margin of 100 polls for the kill (the 800 it had on the cluster cost 4 CPU-s more)
    study = grid_study(tmp_path, 20, 20, chunk=10)
    total = 400
    out = tmp_path / "o"
    proc = subprocess.Popen([str(HIS), "study", str(study), *engine, "--no-figures", "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.time() + 120
        while _store_points(work_folder(out)) < 60 and time.time() < deadline and proc.poll() is None:
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    assert proc.returncode == -signal.SIGKILL, "the study ended before it could be killed"
    deadline = time.time() + 5
    while _live_in_group(proc.pid) and time.time() < deadline:
        time.sleep(0.1)
    assert _live_in_group(proc.pid) == []  # the whole group is gone: no worker outlives the kill
    assert not out.exists()  # the output folder appears whole at the end, or not at all
    had = _store_points(work_folder(out))
    assert 60 <= had < total
    code, _, err = run_his("study", study, *engine, "--no-figures", "--out", out)
    assert code == 0, err
    s = json.loads((out / "summary.json").read_text())
    assert s["figures"] == {} and not list(out.glob("*.png"))  # --no-figures: the table, no figures
    assert s["cached"] == had and s["computed"] == total - had and s["failed"] == 0
    assert not work_folder(out).exists()
    code, _, err = run_his("study", study, "--serial", "--no-figures", "--out", tmp_path / "whole")
    assert code == 0, err
    pd.testing.assert_frame_equal(pd.read_parquet(out / "table.parquet"),
                                  pd.read_parquet(tmp_path / "whole" / "table.parquet"), check_exact=True)


def test_check_workers_refuses_other_hiscli_sources():
    from hiscli.study.engine import check_workers

    class FakeClient:
        def get_versions(self, check, packages):
            from hiscli import __version__

            return {"workers": {"tcp://127.0.0.1:1": {"packages": {"hiscli": __version__}}}}

        def run(self, fn):
            return {"tcp://127.0.0.1:1": "0" * 64}

    with pytest.raises(InputError, match="other hiscli sources"):
        check_workers(FakeClient(), "--scheduler")
