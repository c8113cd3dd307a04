"""`hiscli.api`: each of the nine functions returns its command's typed result, and that result is what
the CLI writes: on the same small inputs (the committed configs/, rig_data/ and data/), the api's summary
equals the CLI's summary.json key for key, bar the provenance's time and command line (and the paths of
the outputs themselves, which differ by design: two folders)."""

from __future__ import annotations

import functools
import json
import re
from pathlib import Path

import h5py
import numpy as np
import pytest
from _results_helpers import GRID_STUDY

from hiscli import api
from hiscli.diagnosis.results import DiagnosisResult
from hiscli.fitting.results import FitForcedResult, FitFreeResult
from hiscli.io.results import ImportResult
from hiscli.model.results import PredictResult, RideResult
from hiscli.report.results import ReportResult
from hiscli.results import read_summary
from hiscli.study.results import StudyResult

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "uts-halfcar.yaml"
VEHICLE = ROOT / "configs" / "vehicles" / "fullcar-roll-his.yaml"
SWEEP = ROOT / "rig_data" / "nominal" / "stepped-sine_mc4_ao_20bar.h5"
MOUNT = sorted((ROOT / "rig_data" / "top_mount_compliance").glob("*.h5"))  # the quickest named campaign
TABLE3 = ROOT / "data" / "paper-table3.csv"
VARYING = ("created", "command_line")  # the provenance's: when and how it was run


def comparable(summary: dict, drop=()) -> dict:
    """A summary as JSON holds it (the api's through the same writer), without what differs by run."""
    data = json.loads(json.dumps(summary, default=str)) if not isinstance(summary, str) else summary
    for key in VARYING:
        data.get("provenance", {}).pop(key, None)
    for key in drop:
        data.pop(key, None)
    return data


def same(result, folder: Path, tmp_path: Path, drop=()) -> None:
    """The api's result, written as a summary alone, equals the CLI's summary.json."""
    result.write(tmp_path / "api-summary.json")
    assert comparable(read_summary(tmp_path / "api-summary.json"), drop) == \
        comparable(read_summary(folder / "summary.json"), drop)


def test_predict(run_his, tmp_path):
    code, _, err = run_his("predict", CONFIG, "--mass-config", "1", "--pressure", "10 bar",
                           "--pressure", "15 bar", "--points", "60", "--measured-modes", TABLE3,
                           "--out", tmp_path / "cli")
    assert code == 0, err
    res = api.predict(CONFIG, mass_config=1, pressures=["10 bar", "15 bar"], points=60,
                      measured_modes=TABLE3)
    assert isinstance(res, PredictResult)
    res.write(tmp_path / "api")  # the file names of the curves go into the summary as it is written
    same(res, tmp_path / "cli", tmp_path)
    assert sorted(p.name for p in (tmp_path / "api").iterdir()) == \
        sorted(p.name for p in (tmp_path / "cli").iterdir())


def test_predict_vehicles(run_his, tmp_path):
    other = ROOT / "configs" / "vehicles" / "fullcar-roll-pitch-his.yaml"
    code, _, err = run_his("predict", VEHICLE, other, "--points", "60", "--out", tmp_path / "cli")
    assert code == 0, err
    res = api.predict([VEHICLE, other], points=60)
    assert isinstance(res, PredictResult) and res.kind == "vehicle" and len(res.vehicles) == 2
    same(res, tmp_path / "cli", tmp_path)


def test_fit_free(run_his, tmp_path):
    code, _, err = run_his("fit-free", CONFIG, TABLE3, "--no-figures", "--out", tmp_path / "cli")
    assert code == 0, err
    res = api.fit_free(CONFIG, [TABLE3])
    assert isinstance(res, FitFreeResult)
    same(res, tmp_path / "cli", tmp_path)


def test_fit_forced(run_his, tmp_path):
    code, _, err = run_his("fit-forced", CONFIG, SWEEP, "--no-figures", "--out", tmp_path / "cli")
    assert code == 0, err
    res = api.fit_forced(CONFIG, [SWEEP])
    assert isinstance(res, FitForcedResult)
    same(res, tmp_path / "cli", tmp_path)
    res.write(tmp_path / "api", figures=False)  # the whole folder: the same files, table4 the same numbers
    assert sorted(p.name for p in (tmp_path / "api").iterdir()) == \
        sorted(p.name for p in (tmp_path / "cli").iterdir())
    assert (tmp_path / "api" / "table4.csv").read_text() == (tmp_path / "cli" / "table4.csv").read_text()


@pytest.mark.slow  # among make check's longest (2-6 CPU-s); make test runs it
def test_diagnose(run_his, tmp_path, monkeypatch):
    """The CLI's diagnosis is api.diagnose(CONFIG, MOUNT) with the api's defaults, written: its one call is
    recorded with what it returned (the diagnosis once, not again by hand: 11 CPU-s each, deterministic)."""
    import inspect

    real, calls = api.diagnose, []

    def recorded(config, recordings, **kw):
        calls.append((config, list(recordings), kw, real(config, recordings, **kw)))
        return calls[-1][-1]

    monkeypatch.setattr(api, "diagnose", recorded)
    code, _, err = run_his("diagnose", CONFIG, *MOUNT, "--no-figures", "--out", tmp_path / "cli")
    assert code == 0, err
    ((config, recordings, kw, res),) = calls
    assert Path(config) == CONFIG and [Path(p) for p in recordings] == MOUNT
    defaults = {k: p.default for k, p in inspect.signature(real).parameters.items() if k in kw}
    assert {k: v for k, v in kw.items() if k != "progress"} == {k: v for k, v in defaults.items()
                                                              if k != "progress"}
    assert isinstance(res, DiagnosisResult)
    assert res.outcome == "named" and res.named_effects == ["top_mount_compliance"]  # the campaign's outcome
    same(res, tmp_path / "cli", tmp_path, drop=("config_out",))  # the folder's own path


def test_simulate(run_his, tmp_path):
    opts = dict(kind="free-decay", mass_config=1, pressure="10 bar", seed=3, sample_rate=200.0)
    code, _, err = run_his("simulate", CONFIG, "--kind", "free-decay", "--mass-config", "1", "--pressure",
                           "10 bar", "--seed", "3", "--sample-rate", "200", "--out", tmp_path / "cli.h5")
    assert code == 0, err
    sim = api.simulate(CONFIG, **opts)
    sim.write(tmp_path / "api.h5")
    truth = [json.loads((tmp_path / f"{n}.truth.json").read_text()) for n in ("api", "cli")]
    assert truth[0] == truth[1]
    with h5py.File(tmp_path / "api.h5") as a, h5py.File(tmp_path / "cli.h5") as b:
        names, other = [], []
        a.visit(names.append)
        b.visit(other.append)
        assert names == other and len(names) > 3
        for n in names:
            if isinstance(a[n], h5py.Dataset):
                np.testing.assert_array_equal(a[n][()], b[n][()])


def test_import_recordings(run_his, tmp_path):
    daq = tmp_path / "test.csv"
    code, _, err = run_his("simulate", CONFIG, "--kind", "free-decay", "--mass-config", "1", "--pressure",
                           "10 bar", "--sample-rate", "200", "--daq", "csv", "--out", daq)
    assert code == 0, err
    mapping = tmp_path / "test.map.yaml"
    code, _, err = run_his("import", mapping, daq, "--out", tmp_path / "cli.h5")
    assert code == 0, err
    res = api.import_recordings(mapping, [daq])
    assert isinstance(res, ImportResult) and res.kind == "free-decay" and res.events
    res.write(tmp_path / "api.h5")
    assert comparable(read_summary(tmp_path / "api.h5.import.json"), ("recording",)) == \
        comparable(read_summary(tmp_path / "cli.h5.import.json"), ("recording",))
    assert (tmp_path / "api.h5.segmentation.png").stat().st_size > 0


def test_study(run_his, tmp_path):
    study = tmp_path / "grid.yaml"
    study.write_text(f"config: {CONFIG}\n" + GRID_STUDY, encoding="utf-8")
    code, _, err = run_his("study", study, "--serial", "--no-figures", "--out", tmp_path / "cli")
    assert code == 0, err
    res = api.study(study, serial=True, out=tmp_path / "api")
    assert isinstance(res, StudyResult) and res.points == 4 and res.failed == 0
    res.write(tmp_path / "api", figures=False)
    assert not (tmp_path / ".api.study").exists()  # written whole: the point cache is gone
    same(res, tmp_path / "cli", tmp_path, drop=("seconds",))
    assert (tmp_path / "api" / "table.csv").read_text() == (tmp_path / "cli" / "table.csv").read_text()


def test_ride(run_his, tmp_path):
    code, _, err = run_his("ride", VEHICLE, "--road", "C", "--speed", "20 m/s", "--points", "201",
                           "--no-figures", "--out", tmp_path / "cli")
    assert code == 0, err
    res = api.ride(VEHICLE, road_class="C", speed="20 m/s", points=201)
    assert isinstance(res, RideResult)
    same(res, tmp_path / "cli", tmp_path)


def test_report(run_his, tmp_path):
    tree = tmp_path / "results"
    code, _, err = run_his("fit-free", CONFIG, TABLE3, "--no-figures", "--out", tree / "fit-free")
    assert code == 0, err
    code, _, err = run_his("report", tree, "--out", tmp_path / "cli")
    assert code == 0, err
    res = api.report(tree, out=tmp_path / "cli")  # the same place: its links are relative to it
    assert isinstance(res, ReportResult) and [f.command for f in res.folders] == ["fit-free"]
    same(res, tmp_path / "cli", tmp_path)
    # the two reports were made apart in time: their stamps ("Generated 2026-...T07:36:00+00:00") may differ
    unstamped = functools.partial(re.sub, r"Generated \S+ by", "Generated - by")
    written = (tmp_path / "cli" / "report.md").read_text(encoding="utf-8")
    assert unstamped(res.work.markdown) == unstamped(written) and written.count("Generated ") == 1


def test_a_loaded_config_and_bad_input():
    """A RigConfig object serves as well as its file; bad input is an InputError, as the CLI's exit 2."""
    from hiscli.config import load_config
    from hiscli.errors import InputError

    a = api.predict(CONFIG, mass_config=4, pressures=["20 bar"], points=40)
    b = api.predict(load_config(CONFIG), mass_config=4, pressures=["20 bar"], points=40)
    assert a.modes == b.modes
    with pytest.raises(InputError, match="mass config"):
        api.predict(CONFIG, mass_config=99, points=40)
    with pytest.raises(AttributeError):
        api.no_such_command  # noqa: B018
