"""Transmissibility at 10,000 frequencies against a bare batched numpy.linalg.solve of 10,000 4×4
complex systems, measured in the same run.  Target ratio: <= 5 (rig-of-record line model)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import best_time, report  # noqa: E402

from hiscli.config import load_config  # noqa: E402
from hiscli.model import halfcar_from_config  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
N = 10_000


def run() -> list[dict]:
    rng = np.random.default_rng(0)
    A = rng.standard_normal((N, 4, 4)) + 1j * rng.standard_normal((N, 4, 4))
    b = rng.standard_normal((N, 4, 1)) + 0j
    t_base = best_time(lambda: np.linalg.solve(A, b))
    omega = np.linspace(0.1, 2 * np.pi * 20, N)
    rows = []
    for model, target in (("rl", 5.0), ("lumped", None), ("distributed", None)):
        cfg = load_config(ROOT / "configs" / "uts-halfcar.yaml", [f"hydraulics.line_model={model}"])
        hc = halfcar_from_config(cfg, 4, "anti-oppositional", 20e5)
        t = best_time(lambda hc=hc: hc.transmissibility(omega))
        rows.append(report(f"transmissibility x{N} ({model} lines)", t, "np.linalg.solve 4x4 x10000",
                           t_base, target))
    return rows


if __name__ == "__main__":
    run()
