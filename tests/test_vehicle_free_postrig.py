"""Issue 27, acceptance 2: `his fit-free` on the virtual four-post rig's decays of fullcar-roll-his.yaml
(two pushes at each station, 300–900 N, accelerometer noise 0.002 m/s², about 0.2 mg): bounce, roll and
pitch ω_n within 0.5 % of `his predict`'s (the frequency-domain vehicle model's, a second method: the rig
integrates the chambers, lines and accumulators in time and shares only the config), ζ within 3 %, each
within 4 of its standard errors; Theory 1's k_v near the config's 3e9 kg s⁻¹ m⁻⁴, its interval covering it.

Bounce and pitch (ζ 0.37 and 0.43, 14 % apart in ω_n, coupled by the c.g. ahead of the middle) are the
hard pair: a front push hardly moves pitch, a rear push hardly bounce.  Measured over seeds 7–12 at this
noise: |ω_n error| ≤ 0.36 % (standard errors 0.1–0.4 %), |ζ error| ≤ 0.84 %.  At the rig's default noise
(0.02 m/s²) the standard errors of bounce and pitch ω_n are 0.5–2 % from eight pushes: 0.5 % then needs a
quieter sensor or many more pushes."""

from __future__ import annotations

import json

import pytest

from hiscli.config.topology import load_vehicle_config
from hiscli.io.recording import write_recording

CONFIG = "configs/vehicles/fullcar-roll-his.yaml"


def rig_decays(path, seed: int = 7):
    """The post rig's free decays (`hiscli.rig.post`), written as a version-3 recording (the CLI pushes once
    per station; these are two rounds, for the precision the tolerances need)."""
    from hiscli.rig.post.experiments import post_free_decay
    from hiscli.rig.settings import Pushes

    rec, _ = post_free_decay(load_vehicle_config(CONFIG), seed=seed, noise_std=0.002,
                             pushes=Pushes(n_events=8))
    write_recording(rec, path)
    return path


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    from hiscli.cli.main import main

    d = tmp_path_factory.mktemp("postrig")
    rec = rig_decays(d / "fullcar-decays.h5")
    assert main(["fit-free", CONFIG, str(rec), "--out", str(d / "ff"), "--no-figures"]) == 0
    return json.loads((d / "ff" / "summary.json").read_text())


def test_rig_decays_give_the_predicted_modes(summary):
    from hiscli.api import predict

    predicted = {m.name: m for m in predict([CONFIG]).modes}
    (rec,) = summary["recordings"]
    for name in ("bounce", "roll", "pitch"):
        got, want = rec["modes"][name], predicted[name]
        assert got["omega_n_rad_s"] == pytest.approx(want.omega_n_rad_s, rel=0.005), name
        assert got["zeta"] == pytest.approx(want.zeta, rel=0.03), name
        assert abs(got["omega_n_rad_s"] - want.omega_n_rad_s) < 4 * got["omega_n_std"], name
        assert abs(got["zeta"] - want.zeta) < 4 * got["zeta_std"], name
        assert got["n_events"] >= 2, name


def test_theory1_gives_the_config_valve(summary):
    t1 = summary["theory1"]
    kv, (lo, hi) = t1["k_v"]["damper_valve"], t1["ci95"]["damper_valve"]
    assert kv == pytest.approx(3e9, rel=0.05) and lo < 3e9 < hi, t1
    assert t1["verdict"] == "ok" and len(t1["modes_used"]) == 3
