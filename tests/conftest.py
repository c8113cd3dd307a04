from __future__ import annotations

import os
from pathlib import Path

import pytest

# make test runs one xdist worker per core: BLAS on one thread in each (and in every `his` or dask process
# a test starts, which inherit this), else its threads spin against the other workers' (test_rig_stiff
# under load: 47 s on two BLAS threads, 8 s on one).  Set before numpy loads; an explicit setting wins.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
# likewise the selector refits its candidates in this process alone (HIS_JOBS, hiscli.diagnosis.selection):
# the workers already fill the cores, and a fork per diagnosis only adds its copy-on-write (about 4 % of a
# diagnosis' CPU).  test_selection.py's parallel test passes jobs=2 itself.
os.environ.setdefault("HIS_JOBS", "1")


def pytest_configure(config):
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=int(os.environ["OPENBLAS_NUM_THREADS"]), user_api="blas")  # if loaded before

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "uts-halfcar.yaml"


def _shared() -> Path:
    for cand in (ROOT.parent / "shared", ROOT.parent.parent / "shared"):
        if (cand / "specs").is_dir():
            return cand
    raise FileNotFoundError("../shared not found next to the repository")


@pytest.fixture(scope="session")
def config_path() -> Path:
    return CONFIG


@pytest.fixture(scope="session")
def cfg():
    from hiscli.config import load_config

    return load_config(CONFIG)


@pytest.fixture(scope="session")
def shared() -> Path:
    try:
        return _shared()
    except FileNotFoundError:
        pytest.skip("../shared (the specs and references) is not next to this checkout")


@pytest.fixture(scope="session")
def paper_csv() -> Path:
    """The paper's Table 3 as committed (a copy of shared/reference/paper-tables.csv)."""
    return ROOT / "data" / "paper-table3.csv"


@pytest.fixture
def run_his(capsys):
    """Run `his` in-process; returns (exit status, stdout, stderr)."""
    from hiscli.cli.main import main

    def run(*args: str):
        code = main([str(a) for a in args])
        out = capsys.readouterr()
        return code, out.out, out.err

    return run


@pytest.fixture
def broken_copy():
    """copy(src, dst, fn): a copy of an HDF5 recording with `fn(h5py.File)` applied to break it."""
    import shutil

    import h5py

    def copy(src: Path, dst: Path, fn) -> Path:
        shutil.copy(src, dst)
        with h5py.File(dst, "r+") as f:
            fn(f)
        return dst

    return copy


# `make test` hands whole files to the workers (--dist loadfile --no-loadscope-reorder) in collection order:
# the longest files first (75 down to 2 CPU-s each: measured file by file, and from whole runs under load,
# 24 Dec 2026 after the coverage surrogate's fix: about 550 CPU-s in all), so that no long file starts last
# while the other worker idles.  Only the order changes (a stable sort: the tests of a file keep theirs, and a
# file not listed runs after these).
LONGEST_FIRST = ("test_docs.py", "test_outside_laws.py", "test_selection.py",
                 "test_recalibration_acceptance.py", "test_docs_readme.py", "test_diagnose.py",
                 "test_robustness.py", "test_import_roundtrip.py",
                 "test_coverage.py", "test_pressure_outputs.py", "test_diagnose_vehicle.py",
                 "test_effect_plugin.py", "test_import_backtoback.py", "test_study.py", "test_gates.py",
                 "test_api.py", "test_broadband.py", "test_rig.py", "test_study_dask.py",
                 "test_study_uncertainty.py", "test_recording_v2.py", "test_cli_free.py", "test_rig_stiff.py",
                 "test_outputs.py", "test_study_power.py", "test_vehicle_free_default.py", "test_effects.py",
                 "test_stepped_sine.py", "test_rig_stagger.py", "test_postrig_accuracy.py", "test_decay.py",
                 "test_vehicle_free.py", "test_study_campaign.py", "test_vehicle_free_postrig.py",
                 "test_report_browser.py", "test_import_polarity.py", "test_fit_forced_postrig.py",
                 "test_first_contact.py", "test_warnings_travel.py", "test_import_pressure.py",
                 "test_cli_predict.py", "test_fit_forced_vehicle.py", "test_report.py", "test_ride_cli.py",
                 "test_ride_timedomain.py", "test_fitting.py", "test_postrig.py", "test_layers.py",
                 "test_import_no_internal_error.py", "test_vehicle_free_cli.py", "test_cli_rig.py")


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))
