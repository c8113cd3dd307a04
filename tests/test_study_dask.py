"""`his study` on Dask: a real `dask scheduler` and two `dask worker` processes on 127.0.0.1, against
`--serial` and the default LocalCluster.  The same table to the last bit on each."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from test_study import grid_study

BIN = Path(sys.executable).parent
HOST = "127.0.0.1"


def free_port() -> int:
    with socket.socket() as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


@pytest.fixture
def cluster(tmp_path):
    """A scheduler and two single-threaded workers on 127.0.0.1 (free ports); stopped at teardown."""
    port = free_port()
    sched_file = tmp_path / "scheduler.json"
    env_args = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    procs = [subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", HOST, "--port", str(port),
                               "--no-dashboard", "--scheduler-file", str(sched_file)], **env_args)]
    try:
        deadline = time.time() + 60
        while not sched_file.exists() and time.time() < deadline:
            time.sleep(0.1)
        for _ in range(2):
            procs.append(subprocess.Popen([str(BIN / "dask"), "worker", f"tcp://{HOST}:{port}",
                                           "--host", HOST, "--nthreads", "1", "--nworkers", "1",
                                           "--no-dashboard", "--no-nanny"], **env_args))
        from dask.distributed import Client

        with Client(f"tcp://{HOST}:{port}", timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        yield f"tcp://{HOST}:{port}", sched_file
    finally:  # the workers first, while their scheduler still answers (else each waits ~20 s to close)
        for group in (procs[1:], procs[:1]):
            for p in group:
                p.terminate()
            for p in group:
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()


@pytest.mark.slow
def test_scheduler_serial_and_local_cluster_give_the_same_table(run_his, tmp_path, cluster):
    address, sched_file = cluster
    study = grid_study(tmp_path, 20, 10, chunk=15)  # 200 points in 14 chunks
    runs = {"scheduler": ["--scheduler", address], "scheduler-file": ["--scheduler-file", sched_file],
            "serial": ["--serial"], "local": ["--workers", "2"]}
    tables = {}
    for name, args in runs.items():
        code, out, err = run_his("study", study, *args, "--no-figures", "--out", tmp_path / name)
        assert code == 0, (name, err)
        s = json.loads((tmp_path / name / "summary.json").read_text())
        assert s["points"] == 200 and s["failed"] == 0 and s["computed"] == 200
        assert s["engine"] == {"scheduler": address, "scheduler-file": address, "serial": "serial",
                               "local": "local"}[name]
        assert s["workers"] == (1 if name == "serial" else 2)
        tables[name] = pd.read_parquet(tmp_path / name / s["table"])
    for name in ("scheduler-file", "serial", "local"):
        pd.testing.assert_frame_equal(tables["scheduler"], tables[name], check_exact=True)


@pytest.mark.slow
def test_an_unreachable_scheduler_exits_2(run_his, tmp_path):
    code, _, err = run_his("study", grid_study(tmp_path, 2, 2), "--scheduler", f"tcp://{HOST}:{free_port()}",
                           "--out", tmp_path / "o")
    assert code == 2 and "--scheduler" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_engine_options_are_checked_before_any_work(run_his, tmp_path):
    study = grid_study(tmp_path, 2, 2)
    out = tmp_path / "o"
    code, _, err = run_his("study", study, "--scheduler-file", tmp_path / "none.json", "--out", out)
    assert code == 2 and "none.json" in err and "no such scheduler file" in err
    code, _, err = run_his("study", study, "--serial", "--scheduler", "tcp://127.0.0.1:1", "--out", out)
    assert code == 2 and "at most one" in err
    assert not (tmp_path / "o").exists() and not (tmp_path / ".o.study").exists()
