"""The committed virtual-rig campaigns in `rig_data/` (`make rig-data`), regenerated deterministically.

A campaign is the paper's test programme on the virtual rig:
- free decay, mass configs 1–3, 10 bar, anti-oppositional;
- stepped sine, mass config 4, anti-oppositional and anti-synchronous, 15, 20 and 25 bar.

`nominal/` holds it with no effect; one folder per effect of specs/effects.md holds it with that effect
hidden, at a strength that moves some transmissibility by a few per cent.  Every recording is synthetic
(`synthetic: true`) and its `.truth.json` sidecar says how it was made; no analysis reads the sidecar.

    python -m hiscli.rig.campaign rig_data [--jobs 2]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import zlib
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from hiscli.config import load_config
from hiscli.config.setup import ABBREVIATIONS
from hiscli.io.recording import write_recording
from hiscli.output.provenance import jsonable, sha256_file
from hiscli.rig.settings import RigRun, SineSteps

CONFIG = Path(__file__).resolve().parents[2] / "configs" / "uts-halfcar.yaml"
FS = 200.0  # Hz: 10 samples per cycle at 20 Hz keeps the committed data small
NOISE = 0.02  # m/s², accelerometer noise per channel
STEPPED = dict(min_record_s=2.0, min_cycles=6.0)

# hidden effects and their strengths (chosen with the frequency-domain model to move the largest
# transmissibility change to a few per cent of its peak at ±2.6 mm)
EFFECTS: dict[str, dict] = {
    "nominal": {},
    "top_mount_compliance": {"top_mount_compliance": {"stiffness": 6e6}},
    "valve_nonlinearity": {"valve_nonlinearity": {"knee_flow": 9e-5, "slope_ratio": 0.5}},
    "coulomb_friction": {"coulomb_friction": {"force": 1.5}},
    "gas_polytropic": {"gas_polytropic": {"n": 1.35}},
    "fluid_compliance": {"fluid_compliance": {"bulk_modulus": 6e8}},
}


def runs() -> list[dict]:
    """Every recording of every campaign: folder, file name, kind, setup and seed."""
    out = []
    for campaign, effects in EFFECTS.items():
        base = zlib.crc32(campaign.encode()) % 100_000  # each campaign its own noise
        for i, mc in enumerate((1, 2, 3)):
            out.append(dict(campaign=campaign, name=f"free-decay_mc{mc}_ao_10bar", kind="free-decay",
                            mass_config=mc, arrangement="anti-oppositional", pressure=10e5,
                            seed=base + i, effects=effects))
        for j, arr in enumerate(("anti-oppositional", "anti-synchronous")):
            for k, bar in enumerate((15, 20, 25)):
                out.append(dict(campaign=campaign, name=f"stepped-sine_mc4_{ABBREVIATIONS[arr]}_{bar}bar",
                                kind="stepped-sine", mass_config=4, arrangement=arr, pressure=bar * 1e5,
                                seed=base + 10 + 3 * j + k, effects=effects))
    return out


def make_one(run: dict, out_dir: Path) -> Path:
    from hiscli.rig.experiments import simulate_free_decay, simulate_stepped_sine

    cfg = load_config(CONFIG)
    setup = (cfg, run["mass_config"], run["arrangement"], run["pressure"])
    rig = RigRun(seed=run["seed"], fs=FS, noise_std=NOISE, effects=run["effects"] or None)
    if run["kind"] == "free-decay":
        rec, truth = simulate_free_decay(*setup, run=rig)
    else:
        rec, truth = simulate_stepped_sine(*setup, run=rig, steps=SineSteps(**STEPPED))
    rec.attrs.pop("created", None)  # keep the files byte-for-byte reproducible
    rec.attrs["description"] = (f"{rec.attrs.get('description', '')}; campaign {run['campaign']}").strip("; ")
    for ev in rec.events:  # float32 is ample for accelerometer data and halves the size
        ev.acceleration = ev.acceleration.astype("float32")
    for st in rec.steps:
        st.acceleration = st.acceleration.astype("float32")
    folder = out_dir / run["campaign"]
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{run['name']}.h5"
    write_recording(rec, path)
    truth = {**truth, "campaign": run["campaign"], "config": {"file": "configs/uts-halfcar.yaml",
                                                                "sha256": sha256_file(CONFIG)}}
    truth.pop("created", None)
    (folder / f"{run['name']}.truth.json").write_text(json.dumps(jsonable(truth), indent=2, sort_keys=True)
                                                      + "\n", encoding="utf-8")
    return path


README = """# rig_data: virtual-rig campaigns (synthetic)

**Every file here is synthetic.** The recordings come from `his`'s virtual rig (`hiscli/rig/`), a nonlinear
time-domain simulation of the UTS half-car and its HIS that shares only `configs/uts-halfcar.yaml` with the
frequency-domain model. Each recording carries the root attribute `synthetic: true`. The only real measured
data of the project are the paper's Table 3 (`data/paper-table3.csv`).

Regenerate with `make rig-data` (deterministic: the same bytes every time; `python -m hiscli.rig.campaign`).

## Campaigns
Each folder holds the paper's test programme:
- free decay, mass configs 1–3, 10 bar, anti-oppositional: 8 pushes on the sprung mass (4 left, 4 right), each
  a half-sine force of 300–900 N over 0.05–0.25 s drawn from the seed, 0.5 s pre-trigger, decay to rest;
- stepped sine, mass config 4, anti-oppositional and anti-synchronous at 15, 20 and 25 bar: left wheel driven
  at ±2.6 mm from 0.5 to 20 Hz in 0.25 Hz steps, each step recorded in steady state (≥ 2 s and ≥ 6 cycles).

Sampling {fs:g} Hz, accelerometer noise {noise:g} m/s² (white, per channel), float32 samples, k_v = 2.665e9.

| folder | hidden effect (specs/effects.md) |
|---|---|
{rows}

Strengths were chosen with the frequency-domain model so that the largest change of a transmissibility is a
few per cent of its peak. Seeds differ between campaigns, so each has its own noise.

Each `X.h5` has a sidecar `X.truth.json` with how it was made (seed, effects, rig options, pushes). No
analysis command reads a sidecar; the tests delete them and get identical results.
"""


def write_readme(out_dir: Path) -> None:
    rows = "\n".join(f"| `{k}/` | " + (", ".join(f"`{n}`: " + ", ".join(f"{p} = {v:g}" for p, v in ps.items())
                                                for n, ps in v.items()) or "none") + " |"
                     for k, v in EFFECTS.items())
    (out_dir / "README.md").write_text(README.format(fs=FS, noise=NOISE, rows=rows), encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--only", default=None, help="only this campaign (folder name)")
    args = ap.parse_args(argv)
    todo = [r for r in runs() if args.only in (None, r["campaign"])]
    tmp = args.out.with_name(f".{args.out.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for path in pool.map(make_one, todo, [tmp] * len(todo)):
            print(f"  {path.relative_to(tmp)}", file=sys.stderr)
    write_readme(tmp)
    if args.only is None:
        shutil.rmtree(args.out, ignore_errors=True)
        os.replace(tmp, args.out)
    else:
        args.out.mkdir(parents=True, exist_ok=True)
        shutil.rmtree(args.out / args.only, ignore_errors=True)
        os.replace(tmp / args.only, args.out / args.only)
        shutil.rmtree(tmp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
