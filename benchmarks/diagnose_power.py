"""Power of `his diagnose` on fresh virtual-rig campaigns, run as a study (hiscli/study/power.py).

The study file (`benchmarks/diagnose_power.yaml`, `--study`) defines the test programme of every campaign
(that of rig_data/: 3 free decays, mass configs 1-3, and 6 stepped sines, mass config 4, both arrangements,
15/20/25 bar), how strengths are set, and the classes:
- `single`: each effect of specs/effects.md alone at three strengths (weak, moderate, strong: the RMS over
  the six sweeps of its change of |T| is 1.5, 4 or 10 times the noise σ of |T|); `control`: nominal;
- `pairs`: two effects together at moderate strength (both named; no third name);
- `damped_mount`: the moderate top mount with damping (loss 0.1 at 10 Hz; the mount is named);
- `outside`: effects the library does not hold, only in `benchmarks/outside_effects.py` (a 14 Hz fixture
  resonance on the right-wheel accelerometer; the body's 17 Hz bending mode on the sprung sensors):
  never a confident `named`, otherwise `partial`/`unexplained` with the right channel and band first;
- `gain`: a gain fault of 2-5 % (either sign) on one channel; `delay`: 1-5 ms on one channel; the
  instrument must be named with its channel;
- `pressures`: a top mount or a fluid compliance at a marginal strength (2.5 σ of |T|), the sweeps also
  recording the circuit pressures (`pressure_A`, `pressure_B`, further outputs of the diagnosis); the right
  one is named first; `pressures_blind`: the same without them; `pressures_control`: nominal campaigns with
  the pressure channels (nothing named);
- issue 24's real world: `recalibration` (a wrong config value of `uncertain:` at 4 σ and 8 σ, in the truth's
  config only: `recalibrate:<key>` first, or `sensor_offset_error` for the sensors' offset); `outside_laws`
  (benchmarks/outside_laws.py's laws on the virtual rig: the effect first); `structural` (structural damping:
  named first); `gas_loss` (one circuit's gas -30 %, -50 %: its `recalibrate:` key among the names);
  `error_plus_effect` (a wrong value with an effect: both named).  Their report lists every case.
Each campaign is a point of the study: simulated, diagnosed (truth never shown) and scored on a worker.
It runs on a dask LocalCluster (one worker per core; `--workers`), on an existing cluster (`--scheduler`,
`--scheduler-file`) or in-process (`--serial`), with the same table on any of them.  Points are cached
beside `--out` (`.NAME.study/`), so a killed run resumes where it stopped.

    python benchmarks/diagnose_power.py [--seeds 4] [--out benchmarks/results/diagnose_power.json]
    python benchmarks/diagnose_power.py --classes pairs damped_mount outside gain delay --seeds 4
    python benchmarks/diagnose_power.py --classes gain --seeds 1 --out /tmp/smoke.json     # a smoke run
    python benchmarks/diagnose_power.py --scheduler tcp://host:8786 --seeds 8               # on a cluster
    python benchmarks/diagnose_power.py --report run1.json run2.json                       # merged tables
    python benchmarks/diagnose_power.py --classes gain --seeds 1 --compare-serial 2        # speed-up

`--report` prints per class its definition, the counts, each issue-11 target's rate with its exact
(Clopper-Pearson) 95 % interval, and the median and longest time per campaign (whole, simulation,
diagnosis).  `--compare-serial N` runs N campaigns spread over the selection serially and on the
LocalCluster, prints both wall times and the speed-up, and checks the scored tables are identical.
At --seeds 4, all classes make 88 campaigns of 5-15 s CPU each (simulation 3-7 s, diagnosis 2-9 s).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hiscli.study import power  # noqa: E402

STUDY = ROOT / "benchmarks" / "diagnose_power.yaml"
OPEN_CLASSES = ("pairs", "damped_mount", "outside", "gain", "delay", "pressures", "pressures_blind",
                "pressures_control", "recalibration", "outside_laws", "structural", "gas_loss",
                "error_plus_effect")
CLASSES = ("single", "weak", *OPEN_CLASSES)  # single: the `single` and `control` classes of the study;
# weak: the `weak` class and the controls


# --- the selection of cases -----------------------------------------------------------------------------
def select(study, args) -> None:
    """Keep the chosen classes (in place), with --seeds/--levels/--controls applied."""
    keep = {}
    for name, c in study.classes.items():
        group = name if name in CLASSES else "single" if c.kind in ("single", "control") else name
        if group not in args.classes and not (c.kind == "control" and "weak" in args.classes):
            continue
        if args.seeds is not None:
            c.seeds = (args.controls if args.controls is not None else 2 * args.seeds) \
                if c.kind == "control" else args.seeds
        elif c.kind == "control" and args.controls is not None:
            c.seeds = args.controls
        if name == "single" and args.levels:
            c.levels = [lv for lv in c.levels if lv in args.levels]
        keep[name] = c
    study.classes = keep


def families(study) -> list[str]:
    need = set()
    for c in study.classes.values():
        if c.kind == "single" and c.seeds:
            need |= set(c.effects or study.strengths.effects)
        need |= {e for p in c.pairs[: c.seeds] for e in p} if c.kind == "pairs" else set()
        if c.kind == "damped_mount" and c.seeds:
            need.add("top_mount_compliance")
        if c.seeds:
            need |= power.law_families(c) | {e for _, e in c.errors}
    return [f for f in study.strengths.effects if f in need]


def wrong_values(study) -> dict:
    """Each wrong config value to calibrate: key -> (direction, levels, relative changes)."""
    out = {}
    for c in study.classes.values():
        if not c.seeds:
            continue
        for key, toward in c.keys.items() if c.kind == "recalibration" else ():
            d, lv, ch = out.get(key, (toward, set(), set()))
            out[key] = (toward, lv | set(c.levels), ch)
        for key, _ in c.errors:
            d, lv, ch = out.get(key, ("up", set(), set()))
            out[key] = (d, lv | {"moderate"}, ch)
        for x in c.circuits if c.kind == "gas_loss" else ():
            d, lv, ch = out.get(power.gas_key(x), ("down", set(), set()))
            out[power.gas_key(x)] = (d, lv, ch | set(c.changes))
    return out


def calibrate(study, task, engine, study_path: Path) -> dict:
    """Each needed effect's parameter per level (one task per effect), cached with the points."""
    from hiscli.study.engine import Shared

    fams, wrong = families(study), wrong_values(study)
    if not fams and not wrong:
        return {}
    sweeps = power.noise_reference(study, study_path.parent / study.noise_reference)
    levels = study.strengths.levels
    engine.share("base", task["base"])
    jobs = [(f, (Shared("base"), f, study.strengths.effects[f].model_dump(), levels, sweeps)) for f in fams]
    out = {}
    for f, res in engine.run(power.calibrate, jobs):
        if isinstance(res, Exception):
            raise SystemExit(f"diagnose_power: calibrating {f} failed: {res}")
        out[f] = res
        print(f"  {f}: " + ", ".join(f"{lv} {c['params']} ({c['strength']:.3g} σ)" for lv, c in res.items()),
              file=sys.stderr)
    jobs = [(f"value:{k}", (Shared("base"), k, d, {v: levels[v] for v in sorted(lv)}, sweeps, sorted(ch)))
            for k, (d, lv, ch) in wrong.items()]
    for f, res in engine.run(power.calibrate_value, jobs):
        if isinstance(res, Exception):
            raise SystemExit(f"diagnose_power: calibrating {f} failed: {res}")
        out[f] = res
        print(f"  {f}: " + ", ".join(f"{lv} {c['value']:.6g} ({c['strength']:.3g} σ)"
                                     for lv, c in res.items()), file=sys.stderr)
    return {f: out[f] for f in [*fams, *(f"value:{k}" for k in wrong)]}


def run(task, engine, store: Path, cases: list[dict]) -> list[dict]:
    def progress(case, res):
        sim = res.get("simulate_s", float("nan"))
        print(f"  {case['class']:12s} {case['truth']:40s} {case['level']:8s}: exit {res['exit_code']} "
              f"{res.get('outcome', res.get('error', ''))} {res.get('named', '')} "
              f"({sim:.0f} s + {res['diagnose_s']:.0f} s)", file=sys.stderr)

    return power.execute(task, cases, engine, store, progress)


# --- the report ----------------------------------------------------------------------------------------
def rate(hits: int, n: int) -> str:
    """`hits/n = p %` with its exact (Clopper–Pearson) 95 % interval."""
    from scipy.stats import binomtest

    if n == 0:
        return "no cases"
    ci = binomtest(hits, n).proportion_ci(0.95, method="exact")
    return f"{hits}/{n} = {100 * hits / n:.0f} % (95 % CI {100 * ci.low:.0f}–{100 * ci.high:.0f} %)"


def _times(sel: list[dict], key: str) -> str:
    import numpy as np

    v = [r[key] for r in sel if r.get(key) is not None]
    return f"median {np.median(v):.1f} s, longest {max(v):.1f} s" if v else "-"


def _kind(r: dict) -> str:
    k = r.get("kind", r.get("class", "single"))
    return "control" if k == "single" and r.get("truth") == "none" else k


def report(results: list[dict], definitions: dict | None = None) -> dict:
    """Per class: definition, counts, the targets' rates with exact 95 % intervals, times per campaign."""
    for r in results:  # runs of the earlier benchmark (before the study) carry no score
        if "correct" not in r:
            r |= power.score(r)
        r.setdefault("class", "control" if r.get("truth") == "none" else "single")
        r.setdefault("exit_code", 0)
        if "seconds" in r:
            r.setdefault("diagnose_s", r["seconds"] - r.get("simulate_s", 0.0))
    rates = {}
    for cls in dict.fromkeys(r["class"] for r in results):
        sel = [r for r in results if r["class"] == cls]
        kind = _kind(sel[0])
        d = (definitions or {}).get(cls, {})
        print(f"\n== {cls} ({kind}): {len(sel)} campaigns")
        if d:
            print("   definition: " + ", ".join(f"{k} = {v}" for k, v in d.items() if k not in ("target",)))
            print(f"   target: {d.get('target', '')}")
        print("   outcomes: " + ", ".join(f"{k} {v}" for k, v in Counter(r.get("outcome", "error")
                                                                          for r in sel).items()))
        k1 = sum(r["exit_code"] == 1 for r in sel)
        rates[cls] = {"n": len(sel), "correct": sum(r["correct"] for r in sel),
                      "wrong": sum(r["wrong"] for r in sel), "third": sum(r["third"] for r in sel),
                      "exit_1": k1}
        if kind == "single":
            mod = [r for r in sel if r["level"] == "moderate"]
            if mod:
                print(f"   correct at moderate strength:  {rate(sum(r['correct'] for r in mod), len(mod))}"
                      " (target >= 90 %)")
            for lv in dict.fromkeys(r["level"] for r in sel):
                s = [r for r in sel if r["level"] == lv]
                print(f"     {lv:8s}: correct {rate(sum(r['correct'] for r in s), len(s))}")
            print(f"   confidently wrong:             {rate(rates[cls]['wrong'], len(sel))} (target <= 5 %)")
            if any("told_apart" in r for r in sel):
                rates[cls]["told_apart"] = sum(bool(r.get("told_apart")) for r in sel)
                print(f"   told apart from its look-alike: {rate(rates[cls]['told_apart'], len(sel))}")
            _confusion(sel)
        elif kind == "control":
            print(f"   any name:                      {rate(rates[cls]['wrong'], len(sel))} (target <= 5 %)")
        else:
            print(f"   correct:                       {rate(rates[cls]['correct'], len(sel))}")
            print(f"   confidently wrong:             {rate(rates[cls]['wrong'], len(sel))}")
            if kind != "outside":
                print(f"   no extra name:                 {rate(len(sel) - rates[cls]['third'], len(sel))}")
            if kind in VALUE_KINDS:
                _cases(sel)
        print(f"   exit 1 (internal error):       {k1}")
        print(f"   time per campaign: whole {_times(sel, 'seconds')}; simulation {_times(sel, 'simulate_s')};"
              f" diagnosis {_times(sel, 'diagnose_s')}; CPU {_times(sel, 'cpu_s')}")
    weak_level(results)
    print(f"\nall classes, {len(results)} campaigns: whole {_times(results, 'seconds')}; diagnosis "
          f"{_times(results, 'diagnose_s')} (issue 11: median 20 s, longest 60 s); simulation "
          f"{_times(results, 'simulate_s')}")
    return rates


def false_name(r: dict) -> bool:
    """Any name but the truth (in any outcome: a `partial` one too); on a control, any name at all."""
    truth = set((r.get("truth") or "none").split("+")) - {"none"}
    return bool(set(r.get("named") or []) - truth)


def weak_level(results: list[dict]) -> None:
    """Issue 24's weak target: right first name >= 50 % at 1.5 σ, false names <= 5 % with the controls."""
    weak = [r for r in results if _kind(r) == "single" and r.get("level") == "weak"]
    if not weak:
        return
    ctrl = [r for r in results if _kind(r) == "control"]
    both = weak + ctrl
    print(f"\n== weak level (1.5 σ): {len(weak)} campaigns and {len(ctrl)} nominal controls")
    right = sum(r["correct"] for r in weak)
    print(f"   right first name:              {rate(right, len(weak))} (target >= 50 %)")
    print(f"   false names (controls in):     {rate(sum(map(false_name, both)), len(both))} (target <= 5 %)")
    print("   outcomes: " + ", ".join(f"{k} {v}" for k, v in Counter(r.get("outcome", "error")
                                                                      for r in weak).items()))


VALUE_KINDS = ("recalibration", "outside_laws", "gas_loss", "error_plus_effect")


def _cases(sel: list[dict]) -> None:
    """Each case: truth, level and strength; outcome, names (or the ambiguity), held-out reduced χ²."""
    for r in sel:
        s = f" ({r['strength']:.3g} σ)" if r.get("strength") is not None else ""
        amb = f" between {r['ambiguous']}" if r.get("ambiguous") else ""
        chi = r.get("reduced_chi2_test_after")
        mark = "right" if r["correct"] else "WRONG" if r["wrong"] else "miss"
        print(f"     {mark:5s} {r['truth']} {r.get('level', '')}{s}: {r.get('outcome', r.get('error'))}{amb} "
              f"{r.get('named', [])}; held-out χ²/n {chi if chi is None else f'{chi:.3g}'}")


def _confusion(sel: list[dict]) -> None:
    cols = sorted({r.get("first", r.get("outcome", "error")) for r in sel})
    print("   confusion (rows: truth and strength; columns: first name or outcome)")
    print(f"   {'':34s}" + "".join(f"{c[:14]:>16s}" for c in cols))
    for key in dict.fromkeys((r["truth"], r["level"]) for r in sel):
        c = Counter(r.get("first", r.get("outcome")) for r in sel if (r["truth"], r["level"]) == key)
        print(f"   {key[0] + ' ' + key[1]:34s}" + "".join(f"{c.get(o, 0):16d}" for o in cols))


def definitions(study) -> dict:
    out = {}
    for name, c in study.classes.items():
        d = {k: v for k, v in c.model_dump().items() if v not in ([], None, "")}
        keep = {"single": ("levels", "effects"), "pairs": ("pairs",), "damped_mount": ("loss", "at"),
                "outside": ("plugin", "effects"), "gain": ("channels", "magnitude"),
                "delay": ("channels", "magnitude"), "recalibration": ("keys", "levels"),
                "outside_laws": ("plugin", "laws"), "gas_loss": ("circuits", "changes"),
                "error_plus_effect": ("errors",)}.get(c.kind, ())
        out[name] = {"kind": c.kind, "seeds": c.seeds, **{k: d[k] for k in keep if k in d},
                     "target": c.target}
    return out


# --- main ----------------------------------------------------------------------------------------------
def _engine_args(args) -> dict:
    return dict(serial=args.serial, scheduler=args.scheduler, scheduler_file=args.scheduler_file,
                workers=args.workers)


def compare_serial(task, cases: list[dict], workers: int) -> None:
    """The cases serially, then on a LocalCluster: wall times (with and without the cluster's start-up),
    speed-up, and identical scored tables."""
    from hiscli.study.engine import open_engine

    tables, walls = [], []
    for kw in ({"serial": True}, {"workers": workers}):
        tmp = Path(tempfile.mkdtemp(prefix="power-compare-"))
        try:
            t0 = time.perf_counter()
            with open_engine(**kw) as engine:
                t1 = time.perf_counter()
                res = run(task, engine, tmp, [dict(c) for c in cases])
                name = f"{engine.name} ({engine.workers} worker{'s' * (engine.workers > 1)})"
            walls.append((name, time.perf_counter() - t0, t1 - t0, sum(r.get("cpu_s", 0.0) for r in res),
                          os.getloadavg()[0]))
            slow = max(res, key=lambda r: r.get("seconds", 0.0))
            sim = slow.get("simulate_s", float("nan"))
            print(f"  longest campaign on {name}: {slow.get('seconds', float('nan')):.1f} s "
                  f"({slow['class']} {slow['truth']}; simulation {sim:.1f} s)")
            tables.append(power.scored_table(res))
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    for name, wall, start, cpu, load in walls:
        print(f"{len(cases)} campaigns on {name}: {wall:.1f} s wall ({start:.1f} s to start the engine), "
              f"{cpu:.1f} s CPU in the campaigns; load average {load:.1f} on {os.cpu_count()} cores")
    (_, w1, s1, c1, _), (_, w2, s2, c2, _) = walls
    print(f"speed-up {w1 / w2:.2f} with the cluster's start-up, {(w1 - s1) / (w2 - s2):.2f} without "
          f"(target >= 1.8; other processes on the machine take their share); CPU per campaign serial "
          f"{c1 / len(cases):.1f} s, on the cluster {c2 / len(cases):.1f} s; "
          f"scored tables identical: {tables[0].equals(tables[1])}")


def spread(cases: list[dict], n: int) -> list[dict]:
    """n cases spread evenly over the selection (every class and strength in its share)."""
    return [cases[int(i * len(cases) / n)] for i in range(min(n, len(cases)))]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", type=Path, default=STUDY, help="the study file (default: %(default)s)")
    ap.add_argument("--classes", nargs="+", choices=CLASSES, default=["single"],
                    help="single: the effects alone at three strengths and nominal controls; the rest: "
                         "the open-world classes of the docstring")
    ap.add_argument("--seeds", type=int, default=None,
                    help="campaigns per class (single: per effect and strength; controls: twice as many)")
    ap.add_argument("--levels", nargs="+", default=None, help="strengths of the single class")
    ap.add_argument("--controls", type=int, default=None, help="nominal controls (default: 2 × --seeds)")
    ap.add_argument("--first-seed", type=int, default=None, help="the seed of the single and control classes")
    ap.add_argument("--open-first-seed", type=int, default=None, help="the seed of the other classes")
    ap.add_argument("--serial", action="store_true", help="run in this process")
    ap.add_argument("--scheduler", default=None, help="an existing dask cluster, tcp://host:8786")
    ap.add_argument("--scheduler-file", default=None, help="the cluster a scheduler file names")
    ap.add_argument("--workers", "--jobs", type=int, default=None,
                    help="worker processes of the LocalCluster (default: one per core)")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "diagnose_power.json")
    ap.add_argument("--report", type=Path, nargs="+", metavar="JSON",
                    help="print the tables of earlier runs (merged) instead of running")
    ap.add_argument("--compare-serial", type=int, default=None, metavar="N",
                    help="time N campaigns spread over the selection serially and on the LocalCluster; "
                         "print the speed-up")
    args = ap.parse_args()
    from hiscli.errors import InputError
    from hiscli.study.engine import open_engine

    try:
        study, task = power.load_power_study(args.study)
    except InputError as exc:
        print(f"diagnose_power: error: {exc.where}: {exc.what}", file=sys.stderr)
        return 2
    if args.report:
        runs = [json.loads(p.read_text()) for p in args.report]
        defs = {k: v for r in runs for k, v in r.get("definitions", {}).items()} or definitions(study)
        report([r for run_ in runs for r in run_["results"]], defs)
        return 0
    select(study, args)
    seeds = {n: args.first_seed if c.kind in ("single", "control") else args.open_first_seed
             for n, c in study.classes.items()}
    seeds = {n: s for n, s in seeds.items() if s is not None}
    t0 = time.perf_counter()
    with open_engine(**(_engine_args(args) if args.compare_serial is None else {"serial": True})) as engine:
        levels = calibrate(study, task, engine, args.study)
        print(f"  strengths calibrated in {time.perf_counter() - t0:.0f} s on {engine.name}", file=sys.stderr)
        cases = power.make_cases(study, task, levels, seeds)
        if args.compare_serial is None:
            store = args.out.parent / f".{args.out.name}.study"
            t0 = time.perf_counter()
            results = run(task, engine, store, cases)
            wall, name, workers = time.perf_counter() - t0, engine.name, engine.workers
    if args.compare_serial is not None:
        compare_serial(task, spread(cases, args.compare_serial), args.workers or 2)
        return 0
    defs = definitions(study)
    rates = report(results, defs)
    print(f"\n{len(results)} campaigns in {wall:.0f} s on {name} ({workers} workers)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_name(f".{args.out.name}.tmp")
    tmp.write_text(json.dumps({"study": str(args.study), "seed": study.seed, "seeds": seeds,
                               "definitions": defs, "levels": levels, "engine": name, "workers": workers,
                               "seconds": wall, "results": results, "rates": rates}, indent=2) + "\n")
    os.replace(tmp, args.out)
    shutil.rmtree(store, ignore_errors=True)  # the run is whole: its point cache has done its job
    return 0


if __name__ == "__main__":
    sys.exit(main())
