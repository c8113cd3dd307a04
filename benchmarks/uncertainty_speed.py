"""`his predict --uncertainty`'s Monte Carlo (`hiscli.study.uncertainty.propagate`), stacked draws against
the same draws one by one (each draw's own model, `fast_modes`, then |T|), timed in the same run.

Targets: the modes of 400 k_v draws at ≤ 0.35 of the per-draw time; with |T| on the default 800
frequencies (numeric work per point that stacking does not cut) at ≤ 0.8.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import best_time, report  # noqa: E402

from hiscli.config import load_config  # noqa: E402
from hiscli.fitting.params import with_params  # noqa: E402
from hiscli.model import halfcar_from_config  # noqa: E402
from hiscli.study.tasks import fast_modes  # noqa: E402
from hiscli.study.uncertainty import parameters_from_summary, propagate  # noqa: E402
from hiscli.units import hz_to_rad  # noqa: E402

SETUP = (4, "anti-oppositional", 20e5)
DRAWS = 400
FIT = {"command": "fit-forced", "theory2": {"k_v": 2.665e9, "k_v_ci95": [2.6e9, 2.73e9]}}


def one_by_one(cfg, params, omega=None) -> None:
    ref = halfcar_from_config(with_params(cfg, params.values), *SETUP).modes()
    for x in params.draw(DRAWS, 0):
        values = dict(zip(params.names, map(float, x), strict=True))
        model = halfcar_from_config(with_params(cfg, values), *SETUP)
        fast_modes(model, ref) or model.modes()
        if omega is not None:
            model.transmissibility(omega).magnitudes()


def run() -> list[dict]:
    cfg = load_config(ROOT / "configs" / "uts-halfcar.yaml")
    params = parameters_from_summary(FIT, "fit")
    omega = hz_to_rad(np.linspace(0.0, 20.0, 801)[1:])
    rows = []
    for what, om, target in (("modes", None, 0.35), ("modes and |T|", omega, 0.8)):
        t_base = best_time(lambda om=om: one_by_one(cfg, params, om), repeat=3)
        t = best_time(lambda om=om: propagate(cfg, *SETUP, params, DRAWS, 0, om), repeat=3)
        rows.append(report(f"propagate {DRAWS} draws, {what}", t, "one by one", t_base, target))
    return rows


if __name__ == "__main__":
    run()
