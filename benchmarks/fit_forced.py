"""fit-forced on one 79-step recording (extraction and Theory 2 fit), beside one model evaluation.

Target: extraction and fit together under 5 s on this machine.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import best_time, report  # noqa: E402

from hiscli.analysis.stepped_sine import process_stepped_sine  # noqa: E402
from hiscli.config import load_config  # noqa: E402
from hiscli.fitting.forced import FRFData, fit_theory2  # noqa: E402
from hiscli.io.recording import read_recording  # noqa: E402
from hiscli.model import halfcar_from_config  # noqa: E402

FILE = ROOT / "rig_data" / "nominal" / "stepped-sine_mc4_ao_20bar.h5"


def run() -> list[dict]:
    cfg = load_config(ROOT / "configs" / "uts-halfcar.yaml")
    rec = read_recording(FILE)
    data = FRFData.from_stepped_sine(rec, process_stepped_sine(rec))
    model = halfcar_from_config(cfg, 4, "anti-oppositional", 20e5)
    t_eval = best_time(lambda: model.transmissibility(data.omega), repeat=20)
    t0 = time.perf_counter()
    rec = read_recording(FILE)
    d = FRFData.from_stepped_sine(rec, process_stepped_sine(rec))
    fit_theory2(cfg, [d])
    t = time.perf_counter() - t0
    rows = [report("fit-forced: 79 steps, extraction + Theory 2", t, "one model evaluation", t_eval, None)]
    print(f"  fit-forced took {t:.2f} s (target < 5 s){'  OK' if t < 5 else '  ABOVE TARGET'}")
    return rows


if __name__ == "__main__":
    run()
