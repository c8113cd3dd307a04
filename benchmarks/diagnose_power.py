"""Power of `his diagnose` on fresh virtual-rig campaigns (new seeds, never the committed ones).

For each effect at three strengths (weak, moderate, strong) and for nominal controls, simulate the six
stepped sines of the paper's forced programme (mass config 4, both arrangements, 15/20/25 bar) with new
seeds, diagnose them, and tabulate:
- the confusion matrix (truth × outcome/first named effect);
- correct names at moderate strength (target ≥ 90 %), confidently wrong names (target ≤ 5 %), and any
  name on a nominal campaign (target ≤ 5 %).
Strengths are set in data terms: the effect's parameter is chosen (by bisection on the frequency-domain
model at ±2.6 mm) so that the RMS over the campaign of its change of |T|, divided by the measurement noise
σ of |T| (from the committed nominal sweeps' harmonic fits), is 1.5 (weak), 4 (moderate) or 10 (strong).

    python benchmarks/diagnose_power.py [--seeds 3] [--jobs 2] [--out benchmarks/results/diagnose_power.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

# each effect's strength along one parameter (null at `null`), and the RMS change of |T| over the six
# sweeps, in units of the measurement noise σ of |T|, that defines weak / moderate / strong
FAMILIES = {
    "top_mount_compliance": ("stiffness", 1e10, 3e5, True),  # (param, null end, strong end, log scale)
    "valve_nonlinearity": ("slope_ratio", 1.0, 0.2, False),
    "coulomb_friction": ("force", 0.0, 20.0, False),
    "gas_polytropic": ("n", 1.4, 1.1, False),
}
FIXED = {"valve_nonlinearity": {"knee_flow": 9e-5}}
LEVELS = {"weak": 1.5, "moderate": 4.0, "strong": 10.0}
SETUPS = [(arr, bar) for arr in ("anti-oppositional", "anti-synchronous") for bar in (15, 20, 25)]


def strength(effect: str, value: float, cfg, sweeps) -> float:
    """RMS over the sweeps of (|T_effect| − |T_nominal|)/σ, from the frequency-domain model at 2.6 mm."""
    import numpy as np

    from hiscli.diagnosis.effects import with_effects
    from hiscli.model import halfcar_from_config

    param = FAMILIES[effect][0]
    eff = with_effects(cfg, {effect: {**FIXED.get(effect, {}), param: value}})
    r = []
    for d in sweeps:
        a = halfcar_from_config(cfg, 4, d.arrangement, d.mean_pressure_Pa).transmissibility(
            d.omega, d.amplitude_m
        )
        b = halfcar_from_config(eff, 4, d.arrangement, d.mean_pressure_Pa).transmissibility(
            d.omega, d.amplitude_m
        )
        r.append(((b.magnitudes() - a.magnitudes()) / d.sigma).ravel())
    return float(np.sqrt(np.mean(np.concatenate(r) ** 2)))


def calibrate(cfg) -> dict:
    """The parameter value of each effect at each level, by bisection on `strength`."""
    import numpy as np

    from hiscli.cli.common import load_forced

    sweeps = [load_forced(p) for p in sorted((ROOT / "rig_data" / "nominal").glob("stepped-sine_*.h5"))]
    out = {}
    for effect, (param, null, strong, log) in FAMILIES.items():
        out[effect] = {}
        for level, target in LEVELS.items():
            lo, hi = (np.log(null), np.log(strong)) if log else (null, strong)
            for _ in range(30):  # t in [0, 1] from null to strong end; strength grows with t
                mid = 0.5 * (lo + hi)
                value = float(np.exp(mid)) if log else float(mid)
                if strength(effect, value, cfg, sweeps) < target:
                    lo = mid
                else:
                    hi = mid
            value = float(np.exp(0.5 * (lo + hi))) if log else float(0.5 * (lo + hi))
            out[effect][level] = {**FIXED.get(effect, {}), param: value}
    return out


def cases(n_seeds: int, levels: dict) -> list[dict]:
    out = []
    seed = 900_000  # far from the committed campaigns' seeds
    for effect, by_level in levels.items():
        for level, params in by_level.items():
            for _ in range(n_seeds):
                out.append({"truth": effect, "level": level, "effects": {effect: params}, "seed": seed})
                seed += 10
    for _ in range(2 * n_seeds):
        out.append({"truth": "none", "level": "control", "effects": {}, "seed": seed})
        seed += 10
    return out


def run_case(case: dict) -> dict:

    from hiscli.config import load_config
    from hiscli.diagnosis.workflow import run_diagnosis
    from hiscli.io.recording import write_recording
    from hiscli.rig.experiments import simulate_stepped_sine

    cfg = load_config(ROOT / "configs" / "uts-halfcar.yaml")
    t0 = time.perf_counter()
    tmp = Path(f"/tmp/his-power-{case['seed']}")
    tmp.mkdir(exist_ok=True)
    paths = []
    for k, (arr, bar) in enumerate(SETUPS):
        kw = dict(
            arrangement=arr,
            mean_pressure=bar * 1e5,
            seed=case["seed"] + k,
            fs=200.0,
            noise_std=0.02,
            min_record_s=2.0,
            min_cycles=6.0,
        )
        rec, _ = simulate_stepped_sine(cfg, 4, effects=case["effects"] or None, **kw)
        p = tmp / f"{arr}_{bar}.h5"
        write_recording(rec, p)
        paths.append(p)
    diag = run_diagnosis(cfg, paths)
    for p in paths:
        p.unlink()
    tmp.rmdir()
    first = diag.named[0] if diag.named else diag.outcome
    return {
        **case,
        "outcome": diag.outcome,
        "named": diag.named,
        "first": first,
        "ambiguous": diag.selection.get("ambiguous"),
        "strength_rms_sigma": max(strength, default=0.0),
        "epsilon_before": diag.selection["epsilon_before"],
        "epsilon_after": diag.selection["epsilon_after"],
        "seconds": time.perf_counter() - t0,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "diagnose_power.json")
    args = ap.parse_args()
    from hiscli.config import load_config

    levels = calibrate(load_config(ROOT / "configs" / "uts-halfcar.yaml"))
    for effect, by_level in levels.items():
        print(f"  {effect}: " + ", ".join(f"{lv} {p}" for lv, p in by_level.items()), file=sys.stderr)
    todo = cases(args.seeds, levels)
    t0 = time.perf_counter()
    results = []
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for r in pool.map(run_case, todo):
            results.append(r)
            print(
                f"  {r['truth']:22s} {r['level']:8s} seed {r['seed']}: {r['outcome']:11s} {r['named']} "
                f"(strength {r['strength_rms_sigma']:.3g} σ, {r['seconds']:.0f} s)",
                file=sys.stderr,
            )
    outcomes = sorted({r["first"] for r in results} | {"none"})
    truths = list(FAMILIES) + ["none"]
    print(f"\nconfusion matrix (rows: truth; columns: first named effect or outcome), {args.seeds} seeds")
    print(f"{'':24s}" + "".join(f"{o[:14]:>16s}" for o in outcomes))
    for t in truths:
        c = Counter(r["first"] for r in results if r["truth"] == t)
        print(f"{t:24s}" + "".join(f"{c.get(o, 0):16d}" for o in outcomes))
    mod = [r for r in results if r["level"] == "moderate"]
    eff = [r for r in results if r["truth"] != "none"]
    ctrl = [r for r in results if r["truth"] == "none"]
    correct_mod = sum(r["first"] == r["truth"] for r in mod) / max(len(mod), 1)
    wrong = sum(r["outcome"] == "named" and r["first"] != r["truth"] for r in eff) / max(len(eff), 1)
    false_pos = sum(r["outcome"] == "named" for r in ctrl) / max(len(ctrl), 1)
    print(f"\ncorrect names at moderate strength: {100 * correct_mod:.0f} % (target >= 90 %)")
    print(f"confidently wrong names:            {100 * wrong:.0f} % (target <= 5 %)")
    print(f"any name on a nominal campaign:     {100 * false_pos:.0f} % (target <= 5 %)")
    for level, target in LEVELS.items():
        sel = [r for r in results if r["level"] == level]
        if sel:
            power = sum(r["first"] == r["truth"] for r in sel) / len(sel)
            print(f"  {level:8s} ({target:g} σ RMS): correct {100 * power:.0f} %")
    print(f"\n{len(results)} campaigns in {time.perf_counter() - t0:.0f} s")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(
        json.dumps(
            {
                "seeds": args.seeds,
                "results": results,
                "rates": {
                    "correct_moderate": correct_mod,
                    "confidently_wrong": wrong,
                    "nominal_named": false_pos,
                },
            },
            indent=2,
        )
        + "\n"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
