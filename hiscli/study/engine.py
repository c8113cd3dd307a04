"""Where a study runs: in-process (`--serial`), on a dask.distributed LocalCluster (default), or on an
existing cluster (`--scheduler ADDRESS`, `--scheduler-file FILE`, as dask-jobqueue and dask-mpi write).

The LocalCluster is made here, inside the command, never at import: one worker process per core, one
thread per worker, BLAS on one thread.  Workers must run the client's hiscli: the same version
(`client.get_versions(check=True)` for dask's own packages) and the same sources (a fingerprint).
Chunks are submitted as futures and yielded as they complete (`as_completed`); the client alone writes.
"""

from __future__ import annotations

import json
import logging
import os
import socket
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from hiscli import __version__
from hiscli.errors import InputError

log = logging.getLogger("hiscli")

BLAS_ENV = {k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                             "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")}


QUIET_WORKERS = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.tick.limit": "30s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.scheduler.work-stealing": False,  # tasks wait on the scheduler (queuing): nothing to steal
}


@dataclass
class Engine:
    """Runs `fn(*args)` for each argument tuple; `run` yields (tag, result or exception) as they finish."""

    name: str  # serial | local | the scheduler's address
    workers: int
    client: object | None = None
    shared: dict = field(default_factory=dict)

    def share(self, name: str, value) -> None:
        """A large argument every task takes: scattered once to all workers."""
        self.shared[name] = value if self.client is None else self.client.scatter(value, broadcast=True)

    def run(self, fn: Callable, jobs: list[tuple[object, tuple]]) -> Iterator[tuple[object, object]]:
        if self.client is None:
            for tag, args in jobs:
                try:
                    yield tag, fn(*self._resolve(args))
                except Exception as exc:  # noqa: BLE001 - reported per chunk, as a worker's failure is
                    yield tag, exc
            return
        from dask.distributed import as_completed

        futures = {self.client.submit(fn, *self._resolve(args), pure=False): tag for tag, args in jobs}
        for fut in as_completed(futures):
            try:
                yield futures[fut], fut.result()
            except Exception as exc:  # noqa: BLE001 - a lost worker or a crash: those points fail
                yield futures[fut], exc
            fut.release()

    def _resolve(self, args: tuple) -> tuple:
        return tuple(self.shared[a.name] if isinstance(a, Shared) else a for a in args)


@dataclass(frozen=True)
class Shared:
    name: str


@contextmanager
def open_engine(serial: bool = False, scheduler: str | None = None, scheduler_file: str | None = None,
                workers: int | None = None) -> Iterator[Engine]:
    if sum(map(bool, (serial, scheduler, scheduler_file))) > 1:
        raise InputError("--serial/--scheduler/--scheduler-file", "give at most one of them")
    if serial:
        yield Engine("serial", 1)
        return
    from dask.distributed import Client, LocalCluster

    _quiet_dask()

    if scheduler or scheduler_file:
        where = "--scheduler" if scheduler else "--scheduler-file"
        if scheduler_file and not os.path.isfile(scheduler_file):
            raise InputError(str(scheduler_file), "no such scheduler file")
        try:
            _refuses_at_once(scheduler or _file_address(scheduler_file))
            client = Client(scheduler, scheduler_file=scheduler_file, timeout="15s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(where, f"cannot connect to {scheduler or scheduler_file} "
                             f"({type(exc).__name__})") from None
        try:
            try:
                client.wait_for_workers(1, timeout=30)
            except TimeoutError:
                raise InputError(where, "the cluster has no workers (waited 30 s)") from None
            n = check_workers(client, where)
            yield Engine(client.scheduler.address, n, client)
        finally:
            client.close()
        return
    import dask

    n = workers or os.cpu_count() or 1
    # our own workers run one long task at a time: no statistical profiler (a stack sample every 10 ms)
    # and slower housekeeping timers (the event-loop tick every 20 ms, the system and memory monitors),
    # whose wake-ups take the GIL from the task (CPU per power-study campaign 8.98 s -> 8.29 s, serial 8.2 s);
    # the scheduler and its HTTP routes on 127.0.0.1 only, on a free port (never 8787 taken or 0.0.0.0)
    with dask.config.set(QUIET_WORKERS), \
            LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                         dashboard_address="127.0.0.1:0", scheduler_kwargs={"dashboard": False},
                         silence_logs=logging.ERROR, env=BLAS_ENV) as cluster, Client(cluster) as client:
        check_workers(client, "LocalCluster")
        yield Engine("local", n, client)


def _file_address(path: str | None) -> str | None:
    """The scheduler's address in a scheduler file (JSON, as dask writes it), or None."""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))["address"] if path else None
    except (OSError, ValueError, KeyError, TypeError):
        return None  # dask's Client reads it itself and says what is wrong


def _refuses_at_once(address: str | None) -> None:
    """Raise ConnectionRefusedError if nothing listens at a tcp:// address: dask's Client would retry
    that for its whole timeout (15 s) before giving up.  Any other outcome is left to the Client."""
    from urllib.parse import urlsplit

    if not address or not address.startswith("tcp://"):
        return
    try:
        url = urlsplit(address)
        host, port = url.hostname, url.port or 8786
    except ValueError:
        return
    try:
        with socket.create_connection((host, port), timeout=5):
            pass
    except ConnectionRefusedError:
        raise
    except OSError:
        return


def _quiet_dask() -> None:
    """dask's logging config sets its loggers to INFO: on our stderr only warnings and errors (-v: all)."""
    level = logging.WARNING if log.getEffectiveLevel() > logging.INFO else logging.INFO
    for name in list(logging.root.manager.loggerDict):
        if name.split(".")[0] in ("distributed", "dask", "bokeh", "tornado"):
            logging.getLogger(name).setLevel(level)


def check_workers(client, where: str) -> int:
    """Every worker runs the client's dask, python and hiscli (version and source fingerprint)."""
    from hiscli.study.store import code_fingerprint

    try:
        versions = client.get_versions(check=True, packages=["hiscli"])
    except (ValueError, RuntimeError) as exc:
        raise InputError(where, f"workers' packages differ from the client's: {exc}") from None
    mine = code_fingerprint()
    prints = client.run(code_fingerprint)
    for w, info in versions["workers"].items():
        theirs = info.get("packages", {}).get("hiscli")
        if theirs != __version__:
            raise InputError(where, f"worker {w} runs hiscli {theirs}, this client {__version__}")
        if prints.get(w) != mine:
            raise InputError(where, f"worker {w} runs other hiscli sources (fingerprint "
                             f"{str(prints.get(w))[:12]}, this client {mine[:12]})")
    return len(versions["workers"])
