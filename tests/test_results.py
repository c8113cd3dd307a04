"""The typed results of the commands (hiscli/results.py and one `results` module per package): built from
the computations, written as summary.json, read back equal; their `.table()` and `.plot()`."""

from __future__ import annotations

from dataclasses import FrozenInstanceError
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.figure import Figure

from hiscli.errors import InputError
from hiscli.output.provenance import jsonable, provenance
from hiscli.results import Result

KV = 2.665e9


def _round_trip(result, tmp_path):
    """build → summary.json → load → equal: the same document (NaN is written as null, so a NaN comes back
    as None), and from the file on the model is exact (load → write → load gives an equal model)."""
    path = tmp_path / "summary.json"
    result.write(path)
    back = type(result).load(path)
    assert jsonable(back.summary()) == jsonable(result.summary())
    back.write(tmp_path / "again.json")
    assert type(result).load(tmp_path / "again.json") == back
    return back


def test_predict_result_round_trip_table_and_plot(cfg, config_path, tmp_path):
    from hiscli.model import halfcar_from_config
    from hiscli.model.results import ModeSummary, PredictResult, PredictSetup, PressureModes

    setups = [PressureModes(mean_pressure_Pa=p, modes=[ModeSummary.from_mode(m) for m in
                                                       halfcar_from_config(cfg, 4, "anti-oppositional",
                                                                           p).modes().modes])
              for p in (15e5, 25e5)]
    r = PredictResult(setup=PredictSetup(mass_config=4, arrangement="anti-oppositional",
                                         mean_pressures_Pa=[15e5, 25e5]),
                      modes=setups[0].modes, setups=setups, provenance=provenance(config_path, []))
    back = _round_trip(r, tmp_path)
    assert back.command == "predict" and back.provenance.config.file == str(config_path)
    t = back.table()
    assert list(t.columns) == ["mean_pressure_bar", "mode", "omega_n_rad_s", "frequency_Hz", "zeta"]
    assert {"bounce", "roll"} <= set(t["mode"]) and set(t.mean_pressure_bar) == {15.0, 25.0}
    np.testing.assert_allclose(t.frequency_Hz, t.omega_n_rad_s / (2 * np.pi), rtol=1e-12)
    # the gas stiffens with the mean pressure: roll is higher at 25 bar than at 15 bar
    roll = t[t["mode"] == "roll"].set_index("mean_pressure_bar").frequency_Hz
    assert roll[25.0] > roll[15.0]
    assert isinstance(back.plot(), Figure)


def test_fit_free_result_round_trip_table_and_plot(cfg, paper_csv, tmp_path):
    import pandas as pd

    from hiscli.api.free import _modal_rows
    from hiscli.fitting.modal import ModalData, theory1
    from hiscli.fitting.results import FitFreeResult, FreeSetup, Theory1Summary

    rows, (arr, p), recs, _ = _modal_rows(paper_csv)
    t1 = theory1(cfg, ModalData(pd.DataFrame(rows), arr, p, str(paper_csv)))
    r = FitFreeResult(setup=FreeSetup(arrangement=arr, mean_pressure_Pa=p), recordings=recs,
                      theory1=Theory1Summary.from_result(t1))
    back = _round_trip(r, tmp_path)
    assert back.theory1.k_v_cyl == t1.joint.report.params["k_v_cyl"]
    assert back.theory1.k_v_cyl_se == pytest.approx(t1.joint.report.stderr[0])
    assert t1.as_dict() == back.theory1.dump()  # the fit's as_dict is the model's
    t = back.table()
    assert len(t) == 2 * len(recs) and set(t["mode"]) == {"bounce", "roll"}
    one = t[(t.mass_config == 1) & (t["mode"] == "roll")].iloc[0]
    assert one.omega_n_rad_s == recs[0].modes["roll"].omega_n_rad_s
    assert one.k_v_cyl == t1.per_config[1].report.params["k_v_cyl"]
    assert isinstance(back.plot(), Figure)


def test_fit_forced_result_round_trip_table_and_plot(cfg, tmp_path):
    from hiscli.fitting.forced import FRFData, FRFModel, fit_theory2
    from hiscli.fitting.results import FitForcedResult, ForcedRecording, KvEpsilon, Theory2Summary

    f = np.arange(0.5, 20.01, 0.5)
    d = FRFData(frequency_hz=f, magnitude=np.zeros((f.size, 3)), arrangement="anti-oppositional",
                mass_config=4, mean_pressure_Pa=20e5, sigma=np.full((f.size, 3), 0.01))
    d.magnitude = FRFModel(cfg, d).magnitudes({"k_v_cyl": 3.0e9})  # the model at 3.0e9: the truth
    fit = fit_theory2(cfg, [d], KV)
    r = FitForcedResult(theory2=Theory2Summary.from_fit(fit, headline=True),
                        theory1=KvEpsilon(k_v=fit.k_v_theory1, epsilon=fit.epsilon_theory1),
                        model="linear (paper)",
                        recordings=[ForcedRecording(file="synthetic", setup=fit.label or "ao20",
                                                    **Theory2Summary.from_fit(fit).dump())])
    back = _round_trip(r, tmp_path)
    assert back.theory2.k_v == pytest.approx(3.0e9, rel=1e-3)
    lo, hi = back.theory2.ci
    assert lo <= back.theory2.k_v <= hi
    assert back.recordings[0].theory1.k_v == KV
    assert fit.as_dict() == jsonable({k: v for k, v in back.recordings[0].dump().items()
                                      if k not in ("file", "setup")})
    t = back.table()
    assert t.k_v.iloc[0] == pytest.approx(3.0e9, rel=1e-3)
    assert t.epsilon.iloc[0] < t.epsilon_theory1.iloc[0]  # Theory 2 fits better than the config's k_v
    assert isinstance(back.plot(), Figure)


DIAG = {"command": "diagnose", "outcome": "named", "named_effects": ["top_mount_compliance"],
        "effects": {"top_mount_compliance": {"stiffness": 5.9e6}}, "k_v": 2.66e9,
        "remainder": [], "config_out": "runs/d/config_out.yaml",
        "candidates": [{"name": "top_mount_compliance", "params": {"stiffness": 5.9e6},
                        "fit_params": {"compliance": 1.69e-7}, "epsilon": 2.3e-6, "delta_aicc": -1.4e5,
                        "accepted": True, "reasons": [], "step": 1},
                       {"name": "sensor_gain", "key": "sensor_gain:sprung_left",
                        "params": {"channel": "sprung_left", "gain": 0.995}, "epsilon": 3.2e-4,
                        "delta_aicc": -7.3e3, "accepted": False, "reasons": ["not significant"], "step": 1}],
        "epsilon_before": 2.76e-4, "epsilon_after": 2.27e-6, "epsilon_noise": 2.85e-6,
        "splits": [{"file": "a.h5", "setup": "s", "split": "train"}, {"file": "b.h5", "setup": "t",
                                                                      "split": "test"}],
        "a_key_of_a_newer_hiscli": {"x": [1, 2]}}


def test_diagnosis_result_round_trip_table_and_plot(tmp_path):
    from hiscli.diagnosis.results import DiagnosisResult

    r = DiagnosisResult.model_validate(DIAG)
    assert r.summary() == DIAG  # extra keys kept, nothing added
    back = _round_trip(r, tmp_path)
    assert back.candidates[1].params["channel"] == "sprung_left"  # a string parameter stays one
    assert back.held_out and back.a_key_of_a_newer_hiscli == {"x": [1, 2]}
    t = back.table()
    assert list(t.candidate) == ["top_mount_compliance", "sensor_gain"] and list(t.named) == [True, False]
    assert isinstance(back.plot(), Figure)


def test_import_and_study_results_round_trip(tmp_path):
    from hiscli.io.results import ImportResult, MapRef
    from hiscli.results import InputRef
    from hiscli.study.results import StudyResult

    r = ImportResult(map=MapRef(file="m.yaml", sha256="0" * 64, overrides=[]),
                     sources=[InputRef(file="a.csv", sha256="1" * 64)], recording="rec.h5", kind="free-decay",
                     events=[{"name": "001", "source": "a.csv", "start_s": 1.0, "end_s": 4.5},
                             {"name": "002", "source": "a.csv", "start_s": 6.0, "end_s": 9.5}], checks=[])
    back = _round_trip(r, tmp_path)
    assert list(back.table().start_s) == [1.0, 6.0] and isinstance(back.plot(), Figure)
    s = StudyResult(study="map", points=4, failed=1, table="table.parquet", engine="serial", computed=4,
                    cached=0, seconds=1.5)
    assert s.summary()["table"] == "table.parquet" and s.table_file == "table.parquet"  # the alias
    back = _round_trip(s, tmp_path)
    assert back.table().points.iloc[0] == 4 and isinstance(back.plot(), Figure)
    from hiscli.report.results import GatheredFolder, ReportResult

    rep = ReportResult(results_dir="results", folders=[GatheredFolder(path="a", command="predict")],
                       files=["report.html"])
    assert list(_round_trip(rep, tmp_path).table().command) == ["predict"]


def test_old_or_odd_summaries_still_load(tmp_path):
    from hiscli.fitting.results import FitForcedResult
    from hiscli.report.summaries import load_result

    p = tmp_path / "summary.json"
    p.write_text('{"command": "fit-forced", "theory2": {"k_v": 2.6e9}, "future": 1}')
    r = FitForcedResult.load(p)
    assert r.theory2.k_v == 2.6e9 and r.recordings == [] and r.theory2.ci is None and r.future == 1
    p.write_text('{"command": "fit-forced", "theory2": {"k_v": "big"}, "model": "linear (paper)"}')
    r = load_result(p)  # the report drops the key of the wrong type and keeps the rest
    assert isinstance(r, FitForcedResult) and r.theory2.k_v is None and r.model == "linear (paper)"
    with pytest.raises(InputError, match="theory2.k_v"):  # read directly, a wrong type is bad input
        FitForcedResult.load(p)
    p.write_text('{"command": "calibrate", "gain": 1.5}')
    assert type(load_result(p)) is Result and load_result(p).scalars() == [("command", "calibrate"),
                                                                          ("gain", 1.5)]
    p.write_text("[1, 2]")
    with pytest.raises(InputError, match="JSON object"):
        Result.load(p)


def test_selection_result_is_derived_not_edited():
    from dataclasses import replace

    from hiscli.diagnosis.selection import CandidateScore, ModelState, SelectionResult, outcome_of
    from hiscli.diagnosis.workflow import unconfirmed

    n = 444  # the paper's programme: G = 1.3
    assert outcome_of(["a"], True, [], 1.2 * n, n) == "named"
    assert outcome_of(["a"], True, [], 1.4 * n, n) == "partial"
    assert outcome_of([], False, [], 9.0 * n, n) == "none"
    assert outcome_of([], True, ["a", "b"], 9 * n, n) == "ambiguous"
    assert outcome_of([], True, [], 9.0 * n, n) == "unexplained"
    assert outcome_of(["a"], True, [], 1.4 * 50, 50) == "named"  # 50 points: the noise's quantile, 1.73
    assert outcome_of(["a"], True, ["b", "c"], 1.4 * n, n) == "ambiguous"  # look-alikes beside a name
    assert outcome_of(["a"], True, ["b", "c"], 1.2 * n, n) == "named"  # the name alone closes the gap

    def score(name, accepted):
        return CandidateScore(name=name, params={}, k_v=KV, chi2_train=1.0, chi2_test=1.0, epsilon_test=1e-6,
                              lm=1.0, lrt=1.0, p_value=0.0, delta_aicc=-20.0, at_bound=[], stderr={},
                              accepted=accepted)

    base, after = ModelState(KV), ModelState(KV, {"top_mount_compliance": {"compliance": 1.7e-7}})
    found = SelectionResult(
        outcome="named", named=("top_mount_compliance",), state=after, baseline_state=base, baseline_fit=None,
        candidates=(score("top_mount_compliance", True), score("gas_polytropic", True)), steps=(), gap=True,
        chi2_train_before=9000.0, chi2_test_before=4000.0, epsilon_before=3e-4, reduced_chi2_test_before=40.0,
        epsilon_noise=3e-6, chi2_train_after=100.0, chi2_test_after=90.0, epsilon_after=2e-6, n_train=100,
        n_test=100)
    lib = {n: SimpleNamespace(name=n, effect=n) for n in ("top_mount_compliance", "gas_polytropic")}
    amb = unconfirmed(found, lib)
    assert amb.outcome == "ambiguous" and amb.named == () and amb.state is base
    assert amb.ambiguous == ("top_mount_compliance", "gas_polytropic")
    assert (amb.epsilon_after, amb.chi2_test_after) == (3e-4, 4000.0)
    # nothing held out and the fitted data within NO_HOLD_OUT_RED_CHI2 (10) of the noise: `none`
    assert unconfirmed(replace(found, reduced_chi2_test_before=8.0), lib).outcome == "none"
    # a rival that leaves the gap open (reduced χ² 3 > 2) is no look-alike: the first name alone
    open_rival = replace(score("gas_polytropic", True), chi2_test=300.0)
    one = unconfirmed(replace(found, candidates=(score("top_mount_compliance", True), open_rival)), lib)
    assert one.outcome == "ambiguous" and one.ambiguous == ("top_mount_compliance",)
    assert found.outcome == "named" and found.state is after  # the selector's own result is untouched
    with pytest.raises(FrozenInstanceError):
        found.outcome = "none"
    assert replace(found, outcome="partial").reduced_chi2_test_after == pytest.approx(0.9)
