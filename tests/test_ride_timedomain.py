"""Acceptance 3 of issue 15: `his ride` against an independent time-domain simulation of the linear model.

The time-domain side (tests/ride_timedomain.py) builds its own state-space from the vehicle config
(mechanics M, C, K; chamber compliances V/β, 'rl' line resistance and inertance, valves, accumulator
compliances V_m/(n p_m)), drives it with a seeded sum-of-cosines ISO 8608 road evaluated at each station's
road position (so the rear wheels follow the front after the wheelbase delay), applies the ISO 2631-1
weightings as filters in the state-space, steps it exactly for a piecewise-linear input, and takes mean
squares over one road period.  Independent tracks: two runs whose right-track phases are the left's ± π/2,
their mean squares averaged (the left–right cross terms cancel).  The state-space has incompressible
lines, so both sides run with --set line_model=rl (the example cars' own line model; the override keeps
the assumption explicit should a config change it).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from ride_timedomain import road_inputs, simulate_rms, state_space, with_weighting

from hiscli.cli.main import main
from hiscli.config.topology import load_vehicle_config
from hiscli.model.road import BAND, CLASSES

CARS = ["configs/vehicles/fullcar-roll-his.yaml", "configs/vehicles/fullcar-roll-pitch-his.yaml"]
SPEED, FS, PERIOD = 20.0, 512.0, 64.0


def _time_domain(cfg, with_his: bool, coherent: bool = False) -> dict[str, float]:
    ss = with_weighting(state_space(cfg, with_his))
    runs = []
    for quadrature in (np.pi / 2, -np.pi / 2):
        xi, xid = road_inputs(cfg, CLASSES["C"], 2.0, SPEED, BAND, PERIOD, FS, seed=11, quadrature=quadrature,
                              coherent=coherent)
        runs.append(simulate_rms(ss, np.hstack([xi, xid]), FS))
    rms = {k: float(np.sqrt((runs[0][k] ** 2 + runs[1][k] ** 2) / 2)) for k in runs[0]}
    for i, name in enumerate(cfg.stations):  # tyre force (N) over the static load
        rms[f"tyre_load_{name}"] = rms.pop(f"tyre_force_{name}") / ss.static_tyre_load[i]
    return rms


@pytest.mark.slow
@pytest.mark.parametrize("car", CARS)
def test_ride_against_time_domain(car, tmp_path):
    out = tmp_path / "ride"
    assert main([ "ride", car, "--road", "C", "--speed", f"{SPEED} m/s", "--set", "line_model=rl",
                 "--no-figures", "--out", str(out)]) == 0
    table = pd.read_csv(out / "ride.csv").set_index("metric")
    cfg = load_vehicle_config(car, ["line_model=rl"])
    for with_his, column in ((True, "rms_his"), (False, "rms_conventional")):
        td = _time_domain(cfg, with_his)
        for metric, fd in table[column].items():
            assert td[metric] == pytest.approx(fd, rel=0.03), (car, column, metric)
        # the weighted accelerations, tyre loads and travels all took part
        assert {"bounce_acc_weighted", "roll_acc_weighted", "pitch_acc_weighted"} <= set(table.index)
    # and the two cars differ: the HIS changes the numbers by more than the check's tolerance
    assert (table.rms_his / table.rms_conventional - 1).abs().max() > 0.05


@pytest.mark.slow
def test_ride_against_time_domain_isotropic_tracks(tmp_path):
    """The same check on coherent tracks (isotropic surface), with the HIS: the coherence enters the time
    domain as the right track's mix of the left's lines and independent ones."""
    car = CARS[1]
    out = tmp_path / "ride"
    assert main(["ride", car, "--road", "C", "--speed", f"{SPEED} m/s", "--set", "line_model=rl",
                 "--coherence", "isotropic", "--no-figures", "--out", str(out)]) == 0
    table = pd.read_csv(out / "ride.csv").set_index("metric")
    td = _time_domain(load_vehicle_config(car, ["line_model=rl"]), True, coherent=True)
    for metric, fd in table.rms_his.items():
        assert td[metric] == pytest.approx(fd, rel=0.03), metric
