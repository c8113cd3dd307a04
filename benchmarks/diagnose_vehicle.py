"""`his diagnose` on a full-car campaign of the virtual four-post rig (issue 27, acceptance 5: ≤ 60 s on
2 cores): one free decay per station and four stepped sines of 79 steps (bounce, roll, pitch and warp,
0.5–20 Hz in 0.25 Hz, ±2.6 mm) of `fullcar-roll-his.yaml`, made here (synthetic) with `--effect`'s effect
hidden in the rig (default Coulomb friction of 10 N in every strut; `--effect none` for none), then
diagnosed through `hiscli.api.diagnose` with the warp sweep held out (the decays are read and left out:
not yet modal targets of a vehicle diagnosis).  Prints the simulation's and the diagnosis' wall time, the
diagnosis' CPU time (its own and its forked workers'), the outcome and the named effects' values.
No wall-clock assert: this prints.

The sweeps are sampled at 1 kHz (`SWEEP_FS`).  At 200 Hz the full campaign's friction was `partial` (held-out
reduced χ² 2.29, the roll sweep's wheels at 3–8 Hz), and not for a limit of the describing function: on long
noise-free roll steps the rig's wheel |T| sat 1.0–1.5 % from the model's at 5–14 Hz with 10 N (25–53 % with 40
N), falling to ≤ 0.13 % (10 N) at 1 kHz.  Two causes, both the data's: (a) at 200 Hz the rig integrates one
ETDRK4 step of 5 ms per sample, its linear part the Jacobian at rest (with the stuck friction's slope F/v_ε),
which the slipping strut's friction leaves far from; RK4 at 10+ substeps converges (since
`hiscli.rig.stepping`'s accuracy rule h·ρ(J0 − A) ≤ 0.5 such runs take RK4: 5 substeps at 200 Hz, within 4e-4
of it); (b) the accelerometers have no anti-alias filter, so friction's odd harmonics k with (k ∓ 1) f = m fs
fall on the fundamental (k = 49, 51 at 4 Hz): 0.5–0.8 % of |T| at 4–5 Hz with 10 N and RK4 converged.  What
remains at 1 kHz is the first-harmonic limit itself: ≤ 0.1 % on the wheels at 10 N, 2 % in roll at 1 Hz where
the struts stick (relative velocity ≈ 4 v_ε); 0.2–2.6 % at 40 N.

    .venv/bin/python benchmarks/diagnose_vehicle.py [--effect coulomb_friction:force=10] [--jobs 2]
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

from hiscli.config.topology import load_vehicle_config
from hiscli.io import drive_pattern, station_positions, write_recording
from hiscli.rig.post.experiments import post_free_decay, post_stepped_sines

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 60.0
PATTERNS = ("bounce", "roll", "pitch", "warp")
SWEEP_FS = 1000.0  # Hz: at 200 Hz friction's odd harmonics alias onto the fundamental (no anti-alias filter)


def _effect(text: str) -> dict | None:
    """'name:param=value,...' as {name: {param: value}}; 'none': None."""
    if text == "none":
        return None
    name, _, rest = text.partition(":")
    return {name: {k: float(v) for k, v in (p.split("=") for p in rest.split(",") if p)}}


def cpu() -> float:
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "configs" / "vehicles" / "fullcar-roll-his.yaml"))
    ap.add_argument("--effect", default="coulomb_friction:force=10")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--fs", type=float, default=SWEEP_FS, help="the sweeps' sampling rate, Hz")
    a = ap.parse_args()
    os.environ["HIS_JOBS"] = str(a.jobs)
    from hiscli.api import diagnose

    cfg = load_vehicle_config(a.config)
    effects = _effect(a.effect)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        t0 = time.perf_counter()
        decay, _ = post_free_decay(cfg, seed=1, fs=200.0, effects=effects)
        sweeps = post_stepped_sines(cfg, [drive_pattern(p, station_positions(cfg)) for p in PATTERNS],
                                    seed=2, fs=a.fs, effects=effects)
        paths = [folder / "decays.h5", *(folder / f"{p}.h5" for p in PATTERNS)]
        write_recording(decay, paths[0])
        for (rec, _), path in zip(sweeps, paths[1:], strict=True):
            write_recording(rec, path)
        t_sim = time.perf_counter() - t0
        n_steps = sum(len(r.steps) for r, _ in sweeps)
        c0, t1 = cpu(), time.perf_counter()
        result = diagnose(a.config, paths)
        wall, used = time.perf_counter() - t1, cpu() - c0
    print(f"{cfg.name}: {len(decay.events)} decays, {len(sweeps)} sweeps of {n_steps // len(sweeps)} steps, "
          f"hidden {effects or 'nothing'}")
    print(f"  simulated in {t_sim:.1f} s wall")
    print(f"  diagnosis: {result.outcome} {result.named_effects} {result.effects}")
    for r in result.remainder[:3]:
        print(f"  remainder: {r.setup}, {r.channel}, {r.band}: reduced chi2 {r.reduced_chi2:.3g}")
    print(f"  held-out reduced chi2 {result.reduced_chi2_test_before:.3g} -> "
          f"{result.reduced_chi2_test_after:.3g} ({result.hold_out})")
    verdict = "OK" if wall <= TARGET_S else "ABOVE TARGET"
    print(f"diagnosis: {wall:.1f} s wall, {used:.1f} s CPU, {a.jobs} jobs (target <= {TARGET_S:g} s wall)  "
          f"{verdict}")


if __name__ == "__main__":
    main()
