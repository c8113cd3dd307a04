"""Power of `his diagnose` on fresh virtual-rig campaigns (new seeds, never the committed ones).

For each effect at three strengths (weak, moderate, strong) and for nominal controls, simulate the six
stepped sines of the paper's forced programme (mass config 4, both arrangements, 15/20/25 bar) with new
seeds, diagnose them, and tabulate:
- the confusion matrix (truth × outcome/first named effect);
- correct names at moderate strength (target ≥ 90 %), confidently wrong names (target ≤ 5 %), and any
  name on a nominal campaign (target ≤ 5 %).
The strength of each case is reported in data terms: the RMS over the campaign of the effect's change of
|T| divided by the measurement noise σ of |T| (from the nominal sweeps' harmonic fits).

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

STRENGTHS = {
    "top_mount_compliance": {
        "weak": {"stiffness": 1.2e7},
        "moderate": {"stiffness": 6e6},
        "strong": {"stiffness": 3e6},
    },
    "valve_nonlinearity": {
        "weak": {"knee_flow": 9e-5, "slope_ratio": 0.75},
        "moderate": {"knee_flow": 9e-5, "slope_ratio": 0.5},
        "strong": {"knee_flow": 7e-5, "slope_ratio": 0.4},
    },
    "coulomb_friction": {"weak": {"force": 0.75}, "moderate": {"force": 1.5}, "strong": {"force": 3.0}},
    "gas_polytropic": {"weak": {"n": 1.375}, "moderate": {"n": 1.35}, "strong": {"n": 1.3}},
}
SETUPS = [(arr, bar) for arr in ("anti-oppositional", "anti-synchronous") for bar in (15, 20, 25)]


def cases(n_seeds: int) -> list[dict]:
    out = []
    seed = 900_000  # far from the committed campaigns' seeds
    for effect, levels in STRENGTHS.items():
        for level, params in levels.items():
            for _ in range(n_seeds):
                out.append({"truth": effect, "level": level, "effects": {effect: params}, "seed": seed})
                seed += 10
    for _ in range(2 * n_seeds):
        out.append({"truth": "none", "level": "control", "effects": {}, "seed": seed})
        seed += 10
    return out


def run_case(case: dict) -> dict:
    import numpy as np

    from hiscli.analysis.stepped_sine import process_stepped_sine
    from hiscli.config import load_config
    from hiscli.diagnosis.workflow import run_diagnosis
    from hiscli.fitting.forced import FRFData
    from hiscli.io.recording import write_recording
    from hiscli.rig.experiments import simulate_stepped_sine

    cfg = load_config(ROOT / "configs" / "uts-halfcar.yaml")
    t0 = time.perf_counter()
    tmp = Path(f"/tmp/his-power-{case['seed']}")
    tmp.mkdir(exist_ok=True)
    paths, strength = [], []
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
        if case["effects"]:
            nom, _ = simulate_stepped_sine(cfg, 4, **{**kw, "noise_std": 0.0})
            eff, _ = simulate_stepped_sine(cfg, 4, effects=case["effects"], **{**kw, "noise_std": 0.0})
            a = FRFData.from_stepped_sine(nom, process_stepped_sine(nom), usable_only=False)
            b = FRFData.from_stepped_sine(eff, process_stepped_sine(eff), usable_only=False)
            sig = FRFData.from_stepped_sine(rec, process_stepped_sine(rec), usable_only=False).sigma
            strength.append(float(np.sqrt(np.mean(((b.magnitude - a.magnitude) / sig) ** 2))))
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
    todo = cases(args.seeds)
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
    truths = list(STRENGTHS) + ["none"]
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
    for level in ("weak", "moderate", "strong"):
        sel = [r for r in results if r["level"] == level]
        if sel:
            power = sum(r["first"] == r["truth"] for r in sel) / len(sel)
            s = sorted(r["strength_rms_sigma"] for r in sel)
            print(f"  {level:8s}: correct {100 * power:.0f} %, strength {s[0]:.3g}–{s[-1]:.3g} σ (RMS)")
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
