"""Power of `his diagnose` on fresh virtual-rig campaigns (new seeds, never the committed ones).

For each effect of specs/effects.md at three strengths (weak, moderate, strong), and for nominal controls,
run the paper's test programme on the virtual rig with new seeds (3 free decays, mass configs 1-3, and 6
stepped sines, mass config 4, both arrangements, 15/20/25 bar: the layout of `rig_data/`), diagnose it with
the truth sidecars deleted, and tabulate:
- the confusion matrix (truth x first named effect or outcome);
- correct names at moderate strength (target >= 90 %), confidently wrong names (target <= 5 %), and any
  name on a nominal campaign (target <= 5 %).
Strengths are set in data terms: the effect's parameter is chosen (by bisection on the frequency-domain
model at the sweeps' +-2.6 mm, describing functions included) so that the RMS over the six sweeps of its
change of |T|, divided by the measurement noise sigma of |T| (from the committed nominal sweeps' harmonic
fits), is 1.5 (weak), 4 (moderate) or 10 (strong).

    python benchmarks/diagnose_power.py [--seeds 4] [--jobs 2] [--out benchmarks/results/diagnose_power.json]
    python benchmarks/diagnose_power.py --levels moderate --seeds 4 --first-seed 950000   # more seeds
    python benchmarks/diagnose_power.py --seeds 0 --controls 56 --first-seed 960000       # controls only
    python benchmarks/diagnose_power.py --report run1.json run2.json                      # merged tables

It prints the confusion matrix and each rate with its exact 95 % interval, and writes every campaign's
outcome to the JSON file.  About an hour on 2 cores at --seeds 4 (the virtual rig takes most of it; the
stiff mounts and fluid compliance of the weak levels need small time steps).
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
    "fluid_compliance": ("bulk_modulus", 1e11, 5e7, True),
}
FIXED = {"valve_nonlinearity": {"knee_flow": 9e-5}}
LEVELS = {"weak": 1.5, "moderate": 4.0, "strong": 10.0}
FIRST_SEED = 900_000  # far from the committed campaigns' seeds (crc32 of the name mod 1e5)


def strength(effect: str, value: float, cfg, sweeps, nominal: list) -> float:
    """RMS over the sweeps of (|T_effect| − |T_nominal|)/σ, from the frequency-domain model at 2.6 mm."""
    import numpy as np

    from hiscli.diagnosis.effects import with_effects
    from hiscli.model import halfcar_from_config

    param = FAMILIES[effect][0]
    eff = with_effects(cfg, {effect: {**FIXED.get(effect, {}), param: value}})
    r = []
    for d, a in zip(sweeps, nominal, strict=True):
        b = halfcar_from_config(eff, 4, d.arrangement, d.mean_pressure_Pa).transmissibility(
            d.omega, d.amplitude_m
        )
        r.append(((b.magnitudes() - a) / d.sigma).ravel())
    return float(np.sqrt(np.mean(np.concatenate(r) ** 2)))


def calibrate_effect(effect: str) -> dict:
    """The parameter value of `effect` at each level, by bisection on `strength`."""
    import numpy as np

    from hiscli.cli.common import load_forced
    from hiscli.config import load_config
    from hiscli.model import halfcar_from_config

    cfg = load_config(ROOT / "configs" / "uts-halfcar.yaml")
    sweeps = [load_forced(p) for p in sorted((ROOT / "rig_data" / "nominal").glob("stepped-sine_*.h5"))]
    nominal = [
        halfcar_from_config(cfg, 4, d.arrangement, d.mean_pressure_Pa)
        .transmissibility(d.omega, d.amplitude_m)
        .magnitudes()
        for d in sweeps
    ]
    param, null, strong, log = FAMILIES[effect]
    out = {}
    for level, target in LEVELS.items():
        lo, hi = (np.log(null), np.log(strong)) if log else (null, strong)
        for _ in range(16):  # from the null end to the strong end; strength grows along the way
            mid = 0.5 * (lo + hi)
            value = float(np.exp(mid)) if log else float(mid)
            if strength(effect, value, cfg, sweeps, nominal) < target:
                lo = mid
            else:
                hi = mid
        value = float(np.exp(0.5 * (lo + hi))) if log else float(0.5 * (lo + hi))
        out[level] = {"params": {**FIXED.get(effect, {}), param: value},
                      "strength": strength(effect, value, cfg, sweeps, nominal)}
    return out


def cases(n_seeds: int, levels: dict, first_seed: int = FIRST_SEED,
          n_controls: int | None = None) -> list[dict]:
    out = []
    seed = first_seed
    for effect, by_level in levels.items():
        for level, cal in by_level.items():
            for _ in range(n_seeds):
                out.append({"truth": effect, "level": level, "effects": {effect: cal["params"]},
                            "strength": cal["strength"], "seed": seed})
                seed += 100
    for _ in range(2 * n_seeds if n_controls is None else n_controls):
        out.append({"truth": "none", "level": "control", "effects": {}, "strength": 0.0, "seed": seed})
        seed += 100
    return out


def rate(hits: int, n: int) -> str:
    """`hits/n = p %` with its exact (Clopper–Pearson) 95 % interval."""
    from scipy.stats import binomtest

    if n == 0:
        return "no cases"
    ci = binomtest(hits, n).proportion_ci(0.95)
    return f"{hits}/{n} = {100 * hits / n:.0f} % (95 % CI {100 * ci.low:.0f}–{100 * ci.high:.0f} %)"


def report(results: list[dict]) -> dict:
    """Print the confusion matrix and the rates; return the rates."""
    outcomes = sorted({r["first"] for r in results} | {"none"})
    truths = list(FAMILIES) + ["none"]
    print("confusion matrix (rows: truth and strength; columns: first named effect or outcome)")
    print(f"{'':34s}" + "".join(f"{o[:14]:>16s}" for o in outcomes))
    for t in truths:
        for level in (*LEVELS, "control"):
            sel = [r for r in results if r["truth"] == t and r["level"] == level]
            if sel:
                c = Counter(r["first"] for r in sel)
                print(f"{t + ' ' + level:34s}" + "".join(f"{c.get(o, 0):16d}" for o in outcomes))
    mod = [r for r in results if r["level"] == "moderate"]
    eff = [r for r in results if r["truth"] != "none"]
    ctrl = [r for r in results if r["truth"] == "none"]
    k_mod = sum(r["first"] == r["truth"] for r in mod)
    k_wrong = sum(r["outcome"] == "named" and r["first"] != r["truth"] for r in eff)
    k_fp = sum(r["outcome"] == "named" for r in ctrl)
    print(f"\ncorrect names at moderate strength: {rate(k_mod, len(mod))} (target >= 90 %)")
    print(f"confidently wrong names:            {rate(k_wrong, len(eff))} (target <= 5 %)")
    print(f"any name on a nominal campaign:     {rate(k_fp, len(ctrl))} (target <= 5 %)")
    for level, target in LEVELS.items():
        sel = [r for r in results if r["level"] == level]
        if sel:
            hits = sum(r["first"] == r["truth"] for r in sel)
            print(f"  {level:8s} ({target:g} σ RMS): correct {rate(hits, len(sel))}")
    secs = [r["seconds"] - r.get("simulate_s", 0.0) for r in results]
    if secs:
        med = sorted(secs)[len(secs) // 2]
        print(f"diagnosis alone: median {med:.0f} s, longest {max(secs):.0f} s per campaign")
    return {"correct_moderate": k_mod / max(len(mod), 1), "confidently_wrong": k_wrong / max(len(eff), 1),
            "nominal_named": k_fp / max(len(ctrl), 1)}


def run_case(case: dict) -> dict:
    """Simulate one campaign (as `make rig-data` does, new seeds), delete the truth, diagnose it."""
    import shutil
    import tempfile

    from hiscli.config import load_config
    from hiscli.diagnosis.workflow import run_diagnosis
    from hiscli.rig import campaign

    cfg = load_config(ROOT / "configs" / "uts-halfcar.yaml")
    t0 = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(prefix="his-power-"))
    try:
        runs = [r for r in campaign.runs() if r["campaign"] == "nominal"]
        for k, r in enumerate(runs):
            r.update(campaign=f"seed{case['seed']}", seed=case["seed"] + k, effects=case["effects"])
            campaign.make_one(r, tmp)
        folder = tmp / f"seed{case['seed']}"
        for t in folder.glob("*.truth.json"):
            t.unlink()
        t_sim = time.perf_counter() - t0
        diag = run_diagnosis(cfg, sorted(folder.glob("*.h5")))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    first = diag.named[0] if diag.named else diag.outcome
    return {
        **case,
        "outcome": diag.outcome,
        "named": diag.named,
        "first": first,
        "ambiguous": diag.selection.get("ambiguous"),
        "reduced_chi2_test_before": diag.selection["reduced_chi2_test_before"],
        "epsilon_before": diag.selection["epsilon_before"],
        "epsilon_after": diag.selection["epsilon_after"],
        "simulate_s": t_sim,
        "seconds": time.perf_counter() - t0,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=4,
                    help="campaigns per effect and strength (nominal controls: twice as many)")
    ap.add_argument("--levels", nargs="+", choices=list(LEVELS), default=list(LEVELS))
    ap.add_argument("--controls", type=int, default=None, help="nominal controls (default: 2 × --seeds)")
    ap.add_argument("--first-seed", type=int, default=FIRST_SEED, help="seeds run from here in steps of 100")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "diagnose_power.json")
    ap.add_argument("--report", type=Path, nargs="+", metavar="JSON",
                    help="print the tables of earlier runs (merged) instead of running")
    args = ap.parse_args()
    if args.report:
        report([r for p in args.report for r in json.loads(p.read_text())["results"]])
        return 0
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        levels = dict(zip(FAMILIES, pool.map(calibrate_effect, FAMILIES), strict=True))
    for effect, by_level in levels.items():
        print(f"  {effect}: " + ", ".join(f"{lv} {c['params']} ({c['strength']:.3g} σ)"
                                          for lv, c in by_level.items()), file=sys.stderr)
    print(f"  strengths calibrated in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    chosen = {e: {lv: c for lv, c in by.items() if lv in args.levels} for e, by in levels.items()}
    todo = cases(args.seeds, chosen, args.first_seed, args.controls)
    t0 = time.perf_counter()
    results = []
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for r in pool.map(run_case, todo):
            results.append(r)
            print(
                f"  {r['truth']:22s} {r['level']:8s} seed {r['seed']}: {r['outcome']:11s} {r['named']} "
                f"(strength {r['strength']:.3g} σ, {r['seconds']:.0f} s)",
                file=sys.stderr,
            )
    print(f"{args.seeds} seeds per effect and strength, first seed {args.first_seed}\n")
    rates = report(results)
    print(f"\n{len(results)} campaigns in {time.perf_counter() - t0:.0f} s")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(
        json.dumps({"seeds": args.seeds, "first_seed": args.first_seed, "levels": levels,
                    "results": results, "rates": rates}, indent=2) + "\n"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
