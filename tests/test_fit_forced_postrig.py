"""Issue 27, acceptance 3: `fit-forced` on roll and pitch sweeps of the virtual four-post rig (the nonlinear
time-domain rig, independent of the frequency-domain model that fits them) at 15, 20 and 25 bar gives the
valve k_v within 1 % of the config's value, with a 95 % interval that covers it.  The fast test runs eight
steps per sweep; the slow one the campaigns' 79 (0.5–20 Hz in 0.25 Hz) through `his simulate`."""

from __future__ import annotations

import json

import pytest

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
    code, _, err = run_his("fit-forced", FULLCAR, *paths, "--kv", "1.5e9 kg/s/m^4", "--out", out)
    assert code == 0, err
    _check(json.loads((out / "summary.json").read_text()))


@pytest.mark.slow
def test_kv_from_post_rig_campaign_sweeps(run_his, tmp_path):
    """The campaigns' sweeps: `his simulate --kind stepped-sine --drive roll|pitch --pressure P`, 79 steps."""
    paths = []
    for bar in PRESSURES_BAR:
        for i, drive in enumerate(("roll", "pitch")):
            paths.append(tmp_path / f"{drive}_{bar}bar.h5")
            code, _, err = run_his("simulate", FULLCAR, "--kind", "stepped-sine", "--drive", drive,
                                   "--pressure", f"{bar} bar", "--sample-rate", "200", "--seed", str(bar + i),
                                   "--out", paths[-1])
            assert code == 0, err
    out = tmp_path / "fit"
    code, _, err = run_his("fit-forced", FULLCAR, *paths, "--out", out)
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    _check(summary)
    assert all(len(r["outputs"]) >= 5 for r in summary["recordings"])
