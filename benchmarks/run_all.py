"""Every benchmark's ratio in one table (each measures its own baseline in the same run)."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

MODULES = ["cli_start", "frf", "fullcar_frf", "rig", "fit_free", "fit_forced", "import_speed", "study_speed",
           "uncertainty_speed", "decay_noise", "fixed_point"]


def main() -> int:
    rows = []
    for name in MODULES:
        print(f"== {name}")
        mod = importlib.import_module(name)
        rows += mod.run() or []
    print("\n| benchmark | seconds | baseline | baseline seconds | ratio | target |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        tgt = "" if r.get("target") is None else f"≤ {r['target']:g}"
        print(
            f"| {r['name']} | {r['seconds']:.3g} | {r['baseline']} | {r['baseline_seconds']:.3g} | "
            f"{r['ratio']:.3g} | {tgt} |"
        )
    print("\n(benchmarks/diagnose_power.py is a separate, long run: python benchmarks/diagnose_power.py)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
