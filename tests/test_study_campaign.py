"""The `campaign` task of `his study`: virtual-rig decays and sweeps, fit-free, fit-forced, diagnose."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from test_study import write_study

CAMPAIGN = """design:
  grid:
    hydraulics.components.cylinder_valve.loss_coefficient: VALUES
seed: 5
task:
  kind: campaign
  free_decay_mass_configs: [1]
  sweep_pressures: [15 bar, 25 bar]
  f_min: 1 Hz
  f_max: 6 Hz
  f_step: 0.5 Hz
  diagnose: DIAGNOSE
chunk: 1
"""


@pytest.mark.slow
def test_campaigns_recover_the_valve_loss_coefficient_of_each_point(run_his, tmp_path):
    """Two points with k_v 2.2e9 and 3.1e9 hidden in the virtual rig: Theory 1 (decays) returns each within
    3 % and Theory 2 (sweeps, linear gas law) within 5 %; the roll damps more at the larger k_v."""
    study = write_study(tmp_path, CAMPAIGN.replace("VALUES", "[2.2e9 kg/s/m^4, 3.1e9 kg/s/m^4]")
                        .replace("DIAGNOSE", "false"))
    code, out, err = run_his("study", study, "--serial", "--out", tmp_path / "o")
    assert code == 0, err
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["points"] == 2 and s["failed"] == 0 and s["task"]["kind"] == "campaign"
    t = pd.read_parquet(tmp_path / "o" / "table.parquet")
    truth = t["hydraulics.components.cylinder_valve.loss_coefficient"].to_numpy()
    np.testing.assert_allclose(t.theory1_k_v_cyl, truth, rtol=0.03)
    np.testing.assert_allclose(t.theory2_k_v, truth, rtol=0.05)
    assert t.roll_zeta[0] < t.roll_zeta[1]
    assert np.all(t.theory2_k_v_lo95 < t.theory2_k_v) and np.all(t.theory2_k_v < t.theory2_k_v_hi95)


@pytest.mark.slow
def test_a_nominal_campaign_diagnoses_nothing(run_his, tmp_path):
    study = write_study(tmp_path, CAMPAIGN.replace("VALUES", "[2.665e9]").replace("DIAGNOSE", "true"))
    code, out, err = run_his("study", study, "--serial", "--out", tmp_path / "o")
    assert code == 0, err
    t = pd.read_parquet(tmp_path / "o" / "table.parquet")
    assert t.status[0] == "ok", t.error[0]
    assert t.diagnose_outcome[0] == "none" and t.diagnose_named[0] == ""
    assert np.isfinite(t.diagnose_epsilon_before[0])
