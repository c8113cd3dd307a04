"""`his import` speed: a 30-minute, 4-channel, 1 kHz record (7.2 M samples) in CSV and TDMS, against the
bare reader (pandas.read_csv, nptdms.TdmsFile.read) of the same file, timed in the same run.

The record: 180 synthetic downward pushes (two damped modes) 10 s apart, in g, with offset and noise.
The import (read, map to SI, checks, segmentation, offset/drift removal, the HDF5 recording written) must
take under 10 s on this machine; the ratio says how many bare reads it costs.

    .venv/bin/python benchmarks/import_speed.py [--minutes 30]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import best_time, report  # noqa: E402

from hiscli.io.importer import run_import  # noqa: E402
from hiscli.io.importmap import load_map  # noqa: E402
from hiscli.io.recording import write_recording  # noqa: E402

FS = 1000.0
G0 = 9.80665
NAMES = ["AI0 body L", "AI1 body R", "AI2 wheel L", "AI3 wheel R"]
RIG = ["sprung_left", "sprung_right", "wheel_left", "wheel_right"]


def record(minutes: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.arange(int(minutes * 60 * FS)) / FS
    x = 0.02 * rng.standard_normal((t.size, 4))
    n_ev = int(10 * FS)
    tau = np.arange(int(6 * FS)) / FS
    b = -3.0 * np.exp(-3.0 * tau) * np.sin(7.8 * tau)
    r = -2.0 * np.exp(-2.2 * tau) * np.sin(12.4 * tau)
    for i, i0 in enumerate(range(int(3 * FS), t.size - tau.size, n_ev)):
        s = 1.0 if i % 2 == 0 else -1.0
        x[i0:i0 + tau.size] += np.column_stack([b + s * r, b - s * r, 0.3 * b, 0.3 * b])
    return t, x / G0 + 0.003


def write_map(path: Path, fmt: str) -> Path:
    src = {"format": fmt, **({"time_column": "Time [s]"} if fmt == "csv" else {})}
    m = {"source": src, "channels": {r: {"from": n, "unit": "g"} for r, n in zip(RIG, NAMES, strict=True)},
         "setup": {"kind": "free-decay", "arrangement": "anti-oppositional", "mass_config": 1,
                   "mean_pressure": "10 bar", "sprung_sensor_offset": "0.6 m"}}
    path.write_text(yaml.safe_dump(m))
    return path


def run(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=30.0)
    args = ap.parse_args([] if argv is None else argv)
    from nptdms import ChannelObject, TdmsFile, TdmsWriter

    t, x = record(args.minutes)
    rows = []
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        csv, tdms = d / "rec.csv", d / "rec.tdms"
        pd.DataFrame({"Time [s]": t, **dict(zip(NAMES, x.T, strict=True))}).to_csv(csv, index=False)
        with TdmsWriter(str(tdms)) as w:
            w.write_segment([ChannelObject("Rig", n, x[:, j], properties={"wf_increment": 1 / FS,
                                                                          "unit_string": "g"})
                             for j, n in enumerate(NAMES)])
        bare = {"csv": lambda: pd.read_csv(csv), "tdms": lambda: TdmsFile.read(tdms)}
        for fmt, path in (("csv", csv), ("tdms", tdms)):
            m = load_map(write_map(d / f"{fmt}.yaml", fmt))
            t_bare = best_time(bare[fmt], repeat=3)
            t0 = time.perf_counter()
            res = run_import(m, [path], str(d / f"{fmt}.yaml"))
            write_recording(res.recording, d / f"{fmt}.h5")
            t_imp = time.perf_counter() - t0
            label = f"import {fmt}: {args.minutes:g} min, 4 channels, 1 kHz ({len(res.members)} events)"
            rows.append(report(label, t_imp, f"bare {fmt} reader", t_bare, None))
            print(f"  import took {t_imp:.2f} s (target < 10 s){'  OK' if t_imp < 10 else '  ABOVE TARGET'}")
    return rows


if __name__ == "__main__":
    run(sys.argv[1:])
