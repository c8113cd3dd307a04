"""Issue 27, acceptance 3: `fit-forced` on roll and pitch sweeps of the virtual four-post rig (the nonlinear
time-domain rig, independent of the frequency-domain model that fits them) at 15, 20 and 25 bar gives the
valve k_v within 1 % of the config's value, with a 95 % interval that covers it, on eight steps per sweep
(the campaigns' 79 through `his simulate` run in `make all`'s `fullcar` target)."""

from __future__ import annotations

import json

from hiscli.config.topology import load_vehicle_config
from hiscli.io import drive_pattern, station_positions, write_recording

FULLCAR = "configs/vehicles/fullcar-roll-his.yaml"
KV = 3e9  # the config's damper_valve
PRESSURES_BAR = (15, 20, 25)


def _check(summary: dict) -> None:
    t2 = summary["theory2"]
    lo, hi = t2["k_v_ci95"]
    assert abs(t2["k_v"] / KV - 1) < 0.01 and lo < KV < hi, t2
    assert t2["verdict"] == "ok"
    for r in summary["recordings"]:
        lo, hi = r["k_v_ci95"]
        assert abs(r["k_v"] / KV - 1) < 0.01 and lo < KV < hi, r["setup"]
    assert sorted(r["setup"] for r in summary["recordings"]) == sorted(
        f"{p}, {b} bar" for p in ("pitch", "roll") for b in PRESSURES_BAR)


def test_kv_from_post_rig_sweeps(run_his, tmp_path):
    """Eight steps per sweep (0.8–15 Hz), started from half the config's k_v (--kv)."""
    from hiscli.rig.post.experiments import post_stepped_sines
    from hiscli.rig.settings import SineSteps

    cfg = load_vehicle_config(FULLCAR)
    pos = station_positions(cfg)
    steps = SineSteps(frequencies_hz=[0.8, 1.2, 1.7, 2.5, 4.0, 6.0, 10.0, 15.0], min_record_s=1.5,
                      min_cycles=6.0)
    paths = []
    for bar in PRESSURES_BAR:
        sweeps = post_stepped_sines(cfg, [drive_pattern("roll", pos), drive_pattern("pitch", pos)],
                                    dict.fromkeys(cfg.circuits, bar * 1e5), steps=steps, seed=bar, fs=200.0)
        for (rec, _), name in zip(sweeps, ("roll", "pitch"), strict=True):
            paths.append(tmp_path / f"{name}_{bar}bar.h5")
            write_recording(rec, paths[-1])
    out = tmp_path / "fit"
    # the numbers only: a vehicle fit's figures are test_fit_forced_vehicle's
    code, _, err = run_his("fit-forced", FULLCAR, *paths, "--kv", "1.5e9 kg/s/m^4", "--no-figures",
                           "--out", out)
    assert code == 0, err
    _check(json.loads((out / "summary.json").read_text()))
