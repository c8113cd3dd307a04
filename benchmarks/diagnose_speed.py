"""Time `his diagnose` per campaign (3 free decays and 6 stepped sines, the layout of `rig_data/`; with
`--seventh`, a seventh sweep beside them) and check that a faster tree gives the answers of a baseline tree.

Campaigns: the committed ones (`rig_data/nominal` and one per effect of specs/effects.md) and three made
here once on the virtual rig, into `--campaigns` (default /tmp/his-diagnose-speed): two pairs of effects
and a 4 % gain fault on the sprung_left channel.  `--seventh` diagnoses each campaign with a seventh stepped
sine (mass config 4, anti-oppositional, 10 bar, the campaign's effects and fault, a seed of its own), made
here into `--campaigns`/NAME+7 beside links to the campaign's nine recordings (issue 24's acceptance 6
counts 3 decays and 7 sweeps).  Each diagnosis runs in its own process, one at a time,
with `--jobs` candidates in parallel (forked).  Per campaign it prints the wall time and the CPU time
(the process's own plus its forked children's): on a machine shared with other work the wall time is
inflated, the CPU time much less so.

With `--baseline ROOT` (a checkout of an earlier commit, e.g. `git worktree add /tmp/base 75925e6`) every
campaign is diagnosed by both trees in the same run; it prints the speed-up (baseline time / time) and the
answers' agreement: outcome, named effects, and the largest relative difference of the fitted values
(k_v and every named effect's parameters).  Targets (issue 11): median 20 s and at most 60 s per campaign
on 2 cores.  No wall-clock assert anywhere: this prints.

    python benchmarks/diagnose_speed.py [--baseline /tmp/base] [--only nominal pair_valve_friction]
    python benchmarks/diagnose_speed.py --json out.json     # every campaign's answer and times
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ("nominal", "coulomb_friction", "valve_nonlinearity", "top_mount_compliance", "gas_polytropic",
             "fluid_compliance")
MADE = {  # name: (effects, first seed, instrument fault (channel, gain) or None)
    "pair_valve_friction": ({"valve_nonlinearity": {"knee_flow": 9e-5, "slope_ratio": 0.5},
                             "coulomb_friction": {"force": 1.5}}, 1_300_000, None),
    "pair_mount_gas": ({"top_mount_compliance": {"stiffness": 6e6}, "gas_polytropic": {"n": 1.35}},
                       1_300_200, None),
    "gain_sprung_left": ({}, 1_300_400, ("sprung_left", 1.04)),
}


def make_campaign(name: str, out: Path) -> Path:
    """One campaign of `MADE` on the virtual rig (nominal programme, fresh seeds), truth files deleted."""
    from hiscli.diagnosis.instruments import inject_fault
    from hiscli.io.recording import read_recording, write_recording
    from hiscli.rig import campaign

    folder = out / name
    if folder.is_dir() and len(list(folder.glob("*.h5"))) == 9:
        return folder
    effects, seed, fault = MADE[name]
    runs = [r for r in campaign.runs() if r["campaign"] == "nominal"]
    for k, r in enumerate(runs):
        r.update(campaign=name, seed=seed + k, effects=effects)
        campaign.make_one(r, out)
    for t in folder.glob("*.truth.json"):
        t.unlink()
    if fault:
        for p in sorted(folder.glob("*.h5")):
            write_recording(inject_fault(read_recording(p), fault[0], gain=fault[1]), p)
    return folder


def with_seventh(name: str, folder: Path, out: Path) -> Path:
    """`folder`'s recordings (linked) and a seventh stepped sine (mc 4, anti-oppositional, 10 bar)."""
    import zlib

    from hiscli.diagnosis.instruments import inject_fault
    from hiscli.io.recording import read_recording, write_recording
    from hiscli.rig import campaign

    dest = out / f"{name}+7"
    if dest.is_dir() and len(list(dest.glob("*.h5"))) == 10:
        return dest
    effects, seed, fault = MADE.get(name, (campaign.EFFECTS.get(name, {}), 0, None))
    run = {"campaign": f"{name}+7", "name": "stepped-sine_mc4_ao_10bar", "kind": "stepped-sine",
           "mass_config": 4, "arrangement": "anti-oppositional", "pressure": 10e5,
           "seed": (seed or zlib.crc32(name.encode()) % 100_000) + 16, "effects": effects}
    path = campaign.make_one(run, out)
    for t in dest.glob("*.truth.json"):
        t.unlink()
    if fault:
        write_recording(inject_fault(read_recording(path), fault[0], gain=fault[1]), path)
    for p in sorted(folder.glob("*.h5")):
        link = dest / p.name
        if not link.exists():
            link.symlink_to(p.resolve())
    return dest


def diagnose_one(folder: Path, jobs: int) -> dict:
    """Diagnose one campaign in this process: the answer and the wall and CPU seconds."""
    import resource

    from hiscli.config import load_config
    from hiscli.diagnosis.workflow import run_diagnosis

    cfg = load_config(ROOT / "configs" / "uts-halfcar.yaml")
    paths = sorted(folder.glob("*.h5"))
    t0, c0 = time.perf_counter(), time.process_time()
    d = run_diagnosis(cfg, paths, jobs=jobs)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    sel = d.selection  # a SelectionResult (a dict in trees before the typed results)
    get = sel.get if isinstance(sel, dict) else lambda k: getattr(sel, k)
    state = get("state")
    return {"outcome": d.outcome, "named": list(d.named), "named_effects": d.named_effects,
            "k_v": state.k_v, "values": state.effects, "effects": d.effects,
            "reduced_chi2_test_before": get("reduced_chi2_test_before"),
            "reduced_chi2_test_after": get("chi2_test_after") / d.n_test,
            "wall_s": wall, "cpu_s": cpu + ch.ru_utime + ch.ru_stime}


def run_in(root: Path, folder: Path, jobs: int) -> dict:
    """`diagnose_one` in a fresh process on the code of `root`."""
    code = (f"import json, sys; sys.path.insert(0, {str(root)!r}); sys.path.insert(1, {str(ROOT)!r});"
            "from benchmarks.diagnose_speed import diagnose_one; from pathlib import Path;"
            f"print('@@' + json.dumps(diagnose_one(Path({str(folder)!r}), {jobs})))")
    env = {**os.environ, "PYTHONPATH": str(root)}
    out = subprocess.run([sys.executable, "-c", code], cwd=root, env=env, capture_output=True, text=True,
                         check=False)
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("@@")]
    if out.returncode or not line:
        raise SystemExit(f"diagnosis of {folder} in {root} failed:\n{out.stderr[-3000:]}")
    return json.loads(line[-1][2:])


def flat_values(r: dict) -> dict[str, float]:
    out = {"k_v": r["k_v"]}
    for n, vals in r["values"].items():
        out |= {f"{n}.{k}": float(v) for k, v in vals.items()}
    return out


def agreement(new: dict, old: dict) -> dict:
    """Same outcome and names; the largest relative difference of the fitted values (NaN: names differ)."""
    same = new["outcome"] == old["outcome"] and new["named"] == old["named"]
    a, b = flat_values(new), flat_values(old)
    rel = max((abs(a[k] - b[k]) / max(abs(b[k]), 1e-300) for k in a if k in b), default=0.0)
    chi = abs(new["reduced_chi2_test_after"] / old["reduced_chi2_test_after"] - 1)
    return {"same_answer": same, "max_rel_value": rel if a.keys() == b.keys() else float("nan"),
            "rel_chi2_after": chi}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", type=Path, help="a checkout of the baseline commit to time and compare")
    ap.add_argument("--only", nargs="+", choices=[*COMMITTED, *MADE], help="these campaigns only")
    ap.add_argument("--campaigns", type=Path, default=Path("/tmp/his-diagnose-speed"))
    ap.add_argument("--jobs", type=int, default=2, help="candidates in parallel within each diagnosis")
    ap.add_argument("--baseline-json", type=Path,
                    help="the baseline's answers and times: read if it exists (its campaigns are not rerun), "
                         "else written")
    ap.add_argument("--json", type=Path, help="write every answer and time here")
    ap.add_argument("--seventh", action="store_true", help="each campaign with a seventh sweep (10 bar)")
    args = ap.parse_args()
    names = args.only or [*COMMITTED, *MADE]
    folders = {}
    for n in names:
        folders[n] = ROOT / "rig_data" / n if n in COMMITTED else make_campaign(n, args.campaigns)
        if args.seventh:
            folders[n] = with_seventh(n, folders[n], args.campaigns)
    saved = {}
    if args.baseline_json and args.baseline_json.exists():
        saved = json.loads(args.baseline_json.read_text())
    rows = []
    for n in names:
        row = {"campaign": n, "new": run_in(ROOT, folders[n], args.jobs)}
        if args.baseline or n in saved:
            row["old"] = saved.get(n) or run_in(args.baseline.resolve(), folders[n], args.jobs)
            saved[n] = row["old"]
            row["agreement"] = agreement(row["new"], row["old"])
            if args.baseline_json:
                args.baseline_json.write_text(json.dumps(saved, indent=2) + "\n")
        rows.append(row)
        r = row["new"]
        line = (f"{n:22s} {r['outcome']:9s} {r['named_effects']}: wall {r['wall_s']:6.1f} s, "
                f"cpu {r['cpu_s']:6.1f} s")
        if "old" in row:
            o, ag = row["old"], row["agreement"]
            line += (f" | baseline wall {o['wall_s']:6.1f} s, cpu {o['cpu_s']:6.1f} s; speed-up (cpu) "
                     f"{o['cpu_s'] / r['cpu_s']:.2f}; same answer {ag['same_answer']}, fitted values within "
                     f"{100 * ag['max_rel_value']:.2g} %, held-out χ²/n within "
                     f"{100 * ag['rel_chi2_after']:.2g} %")
        print(line, flush=True)
    for key in ("new", "old") if all("old" in r for r in rows) else ("new",):
        wall = [r[key]["wall_s"] for r in rows]
        cpu = [r[key]["cpu_s"] for r in rows]
        print(f"{'this tree' if key == 'new' else 'baseline'}: wall median {statistics.median(wall):.1f} s, "
              f"max {max(wall):.1f} s; cpu median {statistics.median(cpu):.1f} s, max {max(cpu):.1f} s "
              f"({len(rows)} campaigns of 3 decays and {7 if args.seventh else 6} sweeps, --jobs {args.jobs};"
              " "
              "targets: issue 11 median 20 s, max 60 s; issue 24 median 10 s, max 40 s)")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
