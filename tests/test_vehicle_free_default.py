"""Issue 27, acceptance 2 on the default campaign, as a new user runs it: `his simulate
configs/vehicles/fullcar-roll-his.yaml --kind free-decay --pressure "20 bar"` (the rig's default noise,
0.02 m/s², and its default pushes: three at each station, 560–1680 N, `vehicle_pushes`) then `his fit-free`:
bounce, roll and pitch ω_n within 0.5 % of the frequency-domain vehicle model's modes
(`vehicle_from_config(cfg).modes()`, a second method: the rig integrates the chambers, lines and
accumulators in time and shares only the config), ζ within 3 %, at two seeds.

Measured over seeds 1–20 (synthetic): |ω_n error| ≤ 0.24 % (bounce), 0.16 % (roll), 0.27 % (pitch);
|ζ error| ≤ 0.95 %; ζ biased +0.2–0.4 % on average (a weak pole the events' fits leave out).
"""

from __future__ import annotations

import json

import pytest

from hiscli.cli.main import main
from hiscli.config.topology import load_vehicle_config
from hiscli.fitting.vehicle_free import with_setup
from hiscli.model.vehicle import vehicle_from_config

CONFIG = "configs/vehicles/fullcar-roll-his.yaml"


@pytest.mark.parametrize("seed", [3, 11])
def test_default_campaign_meets_acceptance_2(tmp_path, seed):
    rec = tmp_path / "d.h5"
    assert main(["simulate", CONFIG, "--kind", "free-decay", "--pressure", "20 bar", "--seed", str(seed),
                 "--out", str(rec)]) == 0
    truth = json.loads(rec.with_suffix(".truth.json").read_text())
    assert len(truth["events"]) == 12 and all(560 <= e["peak_force_N"] <= 1680 for e in truth["events"])
    assert main(["fit-free", CONFIG, str(rec), "--out", str(tmp_path / "ff"), "--no-figures"]) == 0
    got = json.loads((tmp_path / "ff" / "summary.json").read_text())["recordings"][0]["modes"]
    cfg = load_vehicle_config(CONFIG)
    model = {m.name: m for m in vehicle_from_config(with_setup(cfg, None, [20e5] * len(cfg.circuits))).modes()
             .modes}
    for name in ("bounce", "roll", "pitch"):
        assert got[name]["omega_n_rad_s"] == pytest.approx(model[name].omega_n, rel=0.005), name
        assert got[name]["zeta"] == pytest.approx(model[name].zeta, rel=0.03), name


def test_events_option(tmp_path):
    """`--events N` pushes N times (stations in turn); the half-car rig refuses it (exit 2)."""
    rec = tmp_path / "d.h5"
    assert main(["simulate", CONFIG, "--kind", "free-decay", "--events", "5", "--out", str(rec)]) == 0
    stations = [e["station"] for e in json.loads(rec.with_suffix(".truth.json").read_text())["events"]]
    assert stations == ["fl", "fr", "rl", "rr", "fl"]
    assert main(["simulate", "configs/uts-halfcar.yaml", "--kind", "free-decay", "--mass-config", "1",
                 "--events", "5", "--out", str(tmp_path / "h.h5")]) == 2
    assert not (tmp_path / "h.h5").exists()
