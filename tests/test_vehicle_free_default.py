"""Issue 27, acceptance 2 on the default campaign, as a new user runs it: `his simulate
configs/vehicles/fullcar-roll-his.yaml --kind free-decay --pressure "20 bar"` (the rig's default noise,
0.02 m/s², and its default pushes: four at each station, 560–1680 N, `vehicle_pushes`) then `his fit-free`:
bounce, roll and pitch ω_n within 0.5 % of the frequency-domain vehicle model's modes
(`vehicle_from_config(cfg).modes()`, a second method: the rig integrates the chambers, lines and
accumulators in time and shares only the config), ζ within 3 %, at two seeds.

Measured (synthetic) at 20 bar over seeds 1–20: |ω_n error| ≤ 0.30 % (bounce), 0.18 % (roll), 0.45 %
(pitch), |ζ error| ≤ 1.3 %; at 12 bar over seeds 21–40: ≤ 0.39, 0.33, 0.46 %, |ζ error| ≤ 1.3 %.  ζ is
biased +0.2–0.4 % on average (roll's 95 % interval covers the model's in 45 % of the seeds at 20 bar): a
weak pole the events' fits leave out.

"""

from __future__ import annotations

import json

import pytest

from hiscli.cli.main import main
from hiscli.config.topology import load_vehicle_config
from hiscli.fitting.vehicle_free import with_setup
from hiscli.model.vehicle import vehicle_from_config

CONFIG = "configs/vehicles/fullcar-roll-his.yaml"


@pytest.mark.slow  # among make check's longest (2-6 CPU-s); make test runs it
@pytest.mark.parametrize("seed", [3, 11])
def test_default_campaign_meets_acceptance_2(tmp_path, seed):
    rec = tmp_path / "d.h5"
    assert main(["simulate", CONFIG, "--kind", "free-decay", "--pressure", "20 bar", "--seed", str(seed),
                 "--out", str(rec)]) == 0
    truth = json.loads(rec.with_suffix(".truth.json").read_text())
    assert len(truth["events"]) == 16 and all(560 <= e["peak_force_N"] <= 1680 for e in truth["events"])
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
