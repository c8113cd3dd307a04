"""Shared timing helper for the benchmark scripts: best-of-N wall time, printed as a ratio."""

from __future__ import annotations

import time
from collections.abc import Callable


def best_time(fn: Callable[[], object], repeat: int = 7, number: int = 1) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def report(name: str, t: float, baseline_name: str, t_base: float, target: float | None) -> dict:
    ratio = t / t_base
    verdict = "" if target is None else ("  OK" if ratio <= target else f"  ABOVE TARGET {target:g}")
    print(f"{name}: {t * 1e3:.2f} ms; {baseline_name}: {t_base * 1e3:.2f} ms; ratio {ratio:.2f}"
          f"{'' if target is None else f' (target <= {target:g})'}{verdict}")
    return {"name": name, "seconds": t, "baseline": baseline_name, "baseline_seconds": t_base,
            "ratio": ratio, "target": target}
