"""fit-free over three free-decay recordings (decay analysis + Theory 1), beside a bare modal-sum fit.

The baseline is one `scipy.optimize.least_squares` fit of a two-mode damped-sinusoid sum to one event's
bounce channel, timed in the same run; the ratio says how many such bare fits the whole analysis costs.
Target: the whole fit-free under 10 s on this machine.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import best_time, report  # noqa: E402

from hiscli.analysis.decay import analyse_free_decay  # noqa: E402
from hiscli.config import load_config  # noqa: E402
from hiscli.fitting.modal import ModalData, theory1  # noqa: E402
from hiscli.io.recording import read_recording  # noqa: E402

FILES = [ROOT / "rig_data" / "nominal" / f"free-decay_mc{m}_ao_10bar.h5" for m in (1, 2, 3)]


def whole() -> None:
    import pandas as pd

    rows = []
    for f in FILES:
        rec = read_recording(f)
        res = analyse_free_decay(rec, str(f))
        for mode in ("bounce", "roll"):
            rows.append(
                {
                    "mass_config": rec.mass_config,
                    "mode": mode,
                    "omega_n_rad_s": res.mean[mode]["omega_n"],
                    "zeta": res.mean[mode]["zeta"],
                }
            )
    theory1(
        load_config(ROOT / "configs" / "uts-halfcar.yaml"),
        ModalData(pd.DataFrame(rows), "anti-oppositional", 1e6),
    )


def bare() -> None:
    rec = read_recording(FILES[0])
    ev = rec.events[0]
    b, _ = rec.bounce_roll(ev.acceleration)
    fs = rec.sample_rate_Hz
    i0 = int((ev.impulse_time_s + 0.3) * fs)
    y = b[i0:].astype(float)
    t = np.arange(y.size) / fs

    def model(p):
        a1, s1, w1, f1, a2, s2, w2, f2 = p
        return a1 * np.exp(-s1 * t) * np.cos(w1 * t + f1) + a2 * np.exp(-s2 * t) * np.cos(w2 * t + f2)

    least_squares(lambda p: model(p) - y, [y.max(), 3.0, 7.0, 0.0, 0.1 * y.max(), 2.0, 12.0, 0.0])


def run() -> list[dict]:
    t_bare = best_time(bare, repeat=5)
    t0 = time.perf_counter()
    whole()
    t = time.perf_counter() - t0
    rows = [
        report("fit-free: 3 recordings, decays + Theory 1", t, "bare 2-mode fit of one event", t_bare, None)
    ]
    print(f"  fit-free took {t:.2f} s (target < 10 s){'  OK' if t < 10 else '  ABOVE TARGET'}")
    return rows


if __name__ == "__main__":
    run()
