"""Virtual four-post rig speed (issue 27, acceptance 5: a full-car campaign simulated in ≤ 20 s): the default
free decays (four pushes per station) and four stepped sines of 79 steps (bounce, roll, pitch and warp,
0.5–20 Hz in 0.25 Hz), at the campaigns' sampling rate (200 Hz), wall and CPU time.  The four sweeps run
as one staggered batch (`post_stepped_sines`); the same sweeps one integration each are timed too, for
comparison.

    .venv/bin/python benchmarks/postrig.py [--config configs/vehicles/fullcar-roll-his.yaml] [--fs 200]
                                           [--friction 20]  (N of dry friction in every strut)
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from hiscli.config.topology import load_vehicle_config
from hiscli.io.vehicle_format import drive_pattern, station_positions
from hiscli.rig.post.experiments import post_free_decay, post_stepped_sine, post_stepped_sines

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 20.0


def timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "configs" / "vehicles" / "fullcar-roll-his.yaml"))
    ap.add_argument("--fs", type=float, default=200.0)
    ap.add_argument("--friction", type=float, default=0.0, help="dry friction in every strut (N)")
    ap.add_argument("--no-separate", action="store_true", help="skip the sweeps one integration each")
    a = ap.parse_args()
    cfg = load_vehicle_config(a.config)
    kw = dict(fs=a.fs, effects={"coulomb_friction": {"force": f"{a.friction:g} N"}} if a.friction else None)
    patterns = [drive_pattern(n, station_positions(cfg)) for n in ("bounce", "roll", "pitch", "warp")]
    (decay, _), wd, cd = timed(lambda: post_free_decay(cfg, seed=1, **kw))
    sweeps, ws, cs = timed(lambda: post_stepped_sines(cfg, patterns, seed=2, **kw))
    n_steps = sum(len(r.steps) for r, _ in sweeps)
    print(f"{cfg.name}, fs {a.fs:g} Hz" + (f", {a.friction:g} N friction per strut" if a.friction else ""))
    print(f"  free decays: {len(decay.events)} events, {wd:.2f} s wall, {cd:.2f} s CPU")
    integ = sweeps[0][1]["integrator"]
    print(f"  stepped sines: {len(sweeps)} sweeps, {n_steps} steps in one batch, {ws:.2f} s wall, "
          f"{cs:.2f} s CPU ({integ['method']}, {integ['substeps']} substeps)")
    total = wd + ws
    verdict = "OK" if total <= TARGET_S else "ABOVE TARGET"
    print(f"campaign: {total:.2f} s wall, {cd + cs:.2f} s CPU (target <= {TARGET_S:g} s wall)  {verdict}")
    if not a.no_separate:
        _, w1, c1 = timed(lambda: [post_stepped_sine(cfg, p, seed=2, **kw) for p in patterns])
        print(f"  (the four sweeps one integration each: {w1:.2f} s wall, {c1:.2f} s CPU)")


if __name__ == "__main__":
    main()
