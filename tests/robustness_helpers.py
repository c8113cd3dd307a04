"""Helpers of tests/test_robustness.py: run `his`, check the exit contract, build and mutate small inputs."""

from __future__ import annotations

import hashlib
import io
import json
import re
import signal
import sys
import warnings
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "uts-halfcar.yaml"
PAPER_CSV = ROOT / "data" / "paper-table3.csv"
HIS = Path(sys.executable).with_name("his")  # the console script (main.py has no __main__ guard)

# the small stepped-sine recording: 8 steps, 2 s at 200 Hz, left wheel driven at 2.6 mm
FS = 200.0
DURATION = 2.0
AMPLITUDE = 2.6e-3
OFFSET = 0.45
STEP_FREQS = (1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 6.0, 9.0)
TR_FREQS = (0.8, 1.0, 1.3, 1.6, 2.0, 2.4, 2.8, 3.3, 4.0, 6.0, 9.0, 12.0)


@dataclass
class Run:
    code: int
    out: str
    err: str
    args: tuple

    def describe(self) -> str:
        return f"$ his {' '.join(map(str, self.args))}\nexit {self.code}\n--- stderr ---\n{self.err}"


class Hung(BaseException):
    """Raised by SIGALRM in a run that takes too long (a BaseException: `main` does not catch it)."""


def _alarm(signum, frame):
    raise Hung


def run_his(*args, timeout: float = 120.0) -> Run:
    """Run `his` in-process.  Python warnings are added to stderr, where a shell run would print them.

    A run still going after `timeout` seconds is stopped and reported as exit code -1 ("hung")."""
    from hiscli.cli.main import main

    out, err = io.StringIO(), io.StringIO()
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, timeout)
    try:
        with warnings.catch_warnings(record=True) as caught, redirect_stdout(out), redirect_stderr(err):
            warnings.simplefilter("default")
            code = main([str(a) for a in args])
    except Hung:
        code = -1
        err.write(f"(hung: stopped after {timeout:g} s)\n")
        caught = []
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    shown = "".join(warnings.formatwarning(w.message, w.category, w.filename, w.lineno, w.line)
                    for w in caught)
    return Run(code, out.getvalue(), err.getvalue() + shown, args)


def leftovers(out: Path) -> list[Path]:
    """Hidden temporary or old siblings of an output folder (`.NAME.tmp-*`, `.NAME.old-*`)."""
    return sorted(out.parent.glob(f".{out.name}.*"))


def assert_complete(out: Path, command: str | None = None) -> dict:
    """`out` is a finished output folder: summary.json readable (and of `command`)."""
    assert out.is_dir(), f"{out} is missing"
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    if command is not None:
        assert summary.get("command") == command, summary.get("command")
    return summary


def assert_error_lines(err: str, msg: str = "") -> list[str]:
    """Bad input on stderr: one line `his: error: WHERE: WHAT`; or, for several problems of one input,
    `his: error: WHERE: N problems` and then each problem on an indented line of its own (at most 20,
    then `... and K more`).  Returns the problems."""
    lines = err.strip("\n").splitlines()
    assert lines and lines[0].startswith("his: error: "), msg
    if len(lines) == 1:
        return [lines[0]]
    m = re.search(r": (\d+) problems$", lines[0])
    assert m, f"several lines, but the first does not count the problems\n{msg}"
    n, rest = int(m.group(1)), lines[1:]
    assert all(x.startswith("  ") and x.strip() for x in rest), msg
    shown = n if n <= 20 else 21
    assert len(rest) == shown and n > 1, msg
    return rest


def assert_contract(run: Run, out: Path | None = None, context: str = "") -> None:
    """Exit 0 with a complete folder, or exit 2 with one stderr line and no folder; never exit 1."""
    msg = f"{context}\n{run.describe()}"
    assert "Traceback" not in run.err, msg
    assert run.code in (0, 2), msg
    if run.code == 2:
        assert_error_lines(run.err, msg)
    if out is not None:
        if run.code == 0:
            assert_complete(out)
        else:
            assert not out.exists(), msg
        assert not leftovers(out), f"{msg}\nleft over: {leftovers(out)}"


def sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def fingerprint(*paths: Path) -> dict:
    """sha256 and mtime of each file (every file below a folder), to show inputs stay untouched."""
    files = []
    for p in map(Path, paths):
        files += sorted(q for q in p.rglob("*") if q.is_file()) if p.is_dir() else [p]
    return {str(f): (sha256(f), f.stat().st_mtime_ns) for f in files}


def model_transmissibility(freqs, mass_config: int = 4, arrangement: str = "anti-oppositional",
                           pressure: float = 1.0e6):
    from hiscli.config import load_config
    from hiscli.model import halfcar_from_config
    from hiscli.units import hz_to_rad

    model = halfcar_from_config(load_config(CONFIG), mass_config, arrangement, pressure)
    return model.transmissibility(hz_to_rad(np.asarray(freqs, dtype=float)))


def write_sine_recording(path: Path) -> Path:
    """A small valid stepped-sine recording: the model's response to a sinusoidal left-wheel drive."""
    from hiscli.io.recording import write_recording
    from hiscli.io.types import CHANNELS, Recording, Step
    from hiscli.units import hz_to_rad

    tr = model_transmissibility(STEP_FREQS)
    t = np.arange(int(FS * DURATION)) / FS
    rng = np.random.default_rng(0)
    steps = []
    for i, f in enumerate(STEP_FREQS):
        w = hz_to_rad(f)

        def acc(T, w=w):
            return np.real(-(w**2) * AMPLITUDE * T * np.exp(1j * w * t))

        bounce, roll = acc(tr.bounce[i]), acc(tr.roll[i])
        data = np.column_stack([bounce + OFFSET * roll, bounce - OFFSET * roll, acc(1.0),
                                acc(tr.wheel_right[i])])
        steps.append(Step(data + rng.normal(scale=0.01, size=data.shape), float(f), AMPLITUDE))
    rec = Recording(kind="stepped-sine", arrangement="anti-oppositional", dampers_installed=True,
                    mass_config=4, mean_pressure_Pa=1.0e6, sample_rate_Hz=FS, channels=list(CHANNELS),
                    sprung_sensor_offset_m=OFFSET, steps=steps,
                    attrs={"synthetic": True, "rig": "UTS half-car", "created": "2024-05-01T10:00:00+00:00"})
    write_recording(rec, path)
    return path


def write_transmissibility(path: Path) -> Path:
    """A small valid transmissibility CSV (12 frequencies) from the model."""
    from hiscli.io.csvdata import write_transmissibility_csv

    tr = model_transmissibility(TR_FREQS)
    write_transmissibility_csv(path, TR_FREQS, np.abs(tr.wheel_right), np.abs(tr.bounce), np.abs(tr.roll),
                               {"arrangement": "anti-oppositional", "mass_config": 4,
                                "mean_pressure_Pa": 1.0e6, "amplitude_m": AMPLITUDE})
    return path


# ------------------------------------------------------------------------------------- nested data


def tree_paths(node, prefix: tuple = ()) -> list[tuple]:
    """Every key path below a nested dict/list, parents before children."""
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    out = []
    for k, v in items:
        out.append((*prefix, k))
        out += tree_paths(v, (*prefix, k))
    return out


def get_path(node, path: tuple):
    for k in path:
        node = node[k]
    return node


def set_path(node, path: tuple, value) -> None:
    get_path(node, path[:-1])[path[-1]] = value


def del_path(node, path: tuple) -> None:
    parent = get_path(node, path[:-1])
    if isinstance(parent, list):
        parent.pop(path[-1])
    else:
        del parent[path[-1]]
