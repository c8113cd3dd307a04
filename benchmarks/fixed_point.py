"""The describing functions' fixed point as a diagnosis's fits call it (`diagnosis.data.solve_describing`,
tol `DF_TOL`, each solve warm-started from the last): a fit's moves and finite-difference columns (steps of
1e-3, the selection's `diff_step`) over a smooth valve's and a dry friction's parameters at three drive
amplitudes on an 18-step axis, with the Anderson-mixed iteration against the plain relaxation
(`ANDERSON_DEPTH` = 0), measured in the same run.  Target ratio: <= 0.8 (0.66 when written; 0.5 the aim)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import best_time, report  # noqa: E402

from hiscli.config import load_config  # noqa: E402
from hiscli.diagnosis.data import DF_TOL, solve_describing  # noqa: E402
from hiscli.diagnosis.effects import with_effects  # noqa: E402
from hiscli.model import halfcar_from_config, vehicle_effects  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OMEGA = 2 * np.pi * np.arange(0.5, 19.6, 1.0)  # the outside-law campaigns' sweep steps
EFFECTS = {"valve_nonlinearity": {"knee_flow": 9e-5, "slope_ratio": 0.5, "sharpness": 0.5},
           "coulomb_friction": {"force": 1.5}}
STEPS = [("valve_nonlinearity", "knee_flow"), ("valve_nonlinearity", "slope_ratio"),
         ("valve_nonlinearity", "sharpness"), ("coulomb_friction", "force")]


def models(cfg) -> list:
    """The nominal state, each parameter stepped by a relative 1e-3 (a Jacobian's columns), then a fit's
    move of 5 % in every parameter and its columns again."""
    out = []
    for move in (1.0, 1.05):
        base = {eff: {k: x * move for k, x in p.items()} for eff, p in EFFECTS.items()}
        out.append(base)
        for eff, key in STEPS:
            out.append({**base, eff: {**base[eff], key: base[eff][key] * (1 + 1e-3)}})
    return [halfcar_from_config(with_effects(cfg, e), 4, "anti-oppositional", 20e5) for e in out]


def sweep(cars: list) -> list:
    """Every model at every amplitude, warm-started as the Evaluator does (from the last solve)."""
    out = []
    for amp in (1e-3, 2.6e-3, 5e-3):
        start = None
        for car in cars:
            res = solve_describing(car, OMEGA, amp, DF_TOL, start)
            start = res.info
            out.append(res.y)
    return out


def run() -> list[dict]:
    cars = models(load_config(ROOT / "configs" / "uts-halfcar.yaml"))
    depth = vehicle_effects.ANDERSON_DEPTH
    try:
        vehicle_effects.ANDERSON_DEPTH = 0
        t_base = best_time(lambda: sweep(cars), repeat=5)
        plain = sweep(cars)
    finally:
        vehicle_effects.ANDERSON_DEPTH = depth
    t = best_time(lambda: sweep(cars), repeat=5)
    err = max(float(np.max(np.abs(a - b) / np.abs(b))) for a, b in zip(sweep(cars), plain, strict=True))
    print(f"largest relative difference of y from the plain iteration's: {err:.1e}")
    return [report("describing-function fixed point (a fit's solves)", t, "plain relaxation", t_base, 0.8)]


if __name__ == "__main__":
    run()
