"""Decay fits on proportional (multiplicative) noise, beside the same fits on additive noise.

The data are those of tests/test_coverage.py::test_decay_coverage (bounce + roll after a half-sine bump,
2 % noise, additive or following the decay's envelope with a floor of 0.2 % of the peak).  The baseline is
the additive case, timed in the same run.  Before the gains were judged in the window's own noise units
(hiscli.analysis.decay.varpro._noise_unit) the ratio was 5.7 (noise lines entered the fit as poles, to be
pruned again; measured at 35c3477); after, 2.5 (at 1d88488; both under load).  Target: ≤ 3.5.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(ROOT / "tests"))
from _common import best_time, report  # noqa: E402
from test_coverage import FS, decay_event  # noqa: E402

from hiscli.analysis.decay import fit_event  # noqa: E402

N_EVENTS = 10


def events(noise: str) -> list[np.ndarray]:
    rng = np.random.default_rng(np.random.SeedSequence([16, 3, noise == "additive"]))
    return [decay_event(rng, noise) for _ in range(N_EVENTS)]


def fits(data: list[np.ndarray]) -> None:
    for acc in data:
        fit_event(acc, FS, ["sprung_left", "sprung_right"], 0.5)


def run() -> list[dict]:
    prop, add = events("proportional"), events("additive")
    t_add = best_time(lambda: fits(add), repeat=3)
    t_prop = best_time(lambda: fits(prop), repeat=3)
    return [report(f"decay fits, {N_EVENTS} events, proportional noise", t_prop,
                   "the same on additive noise", t_add, 3.5)]


if __name__ == "__main__":
    run()
