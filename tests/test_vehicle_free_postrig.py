"""Issue 27, acceptance 2: `his fit-free` on the virtual four-post rig's decays of fullcar-roll-his.yaml
(at 20 and at 12 bar; two pushes at each station, 300–900 N, accelerometer noise 0.002 m/s², about
0.2 mg): bounce, roll and pitch ω_n within 0.5 % of `his predict`'s at each pressure (the
frequency-domain vehicle model's, a second method: the rig integrates the chambers, lines and
accumulators in time and shares only the config), ζ within 3 %, each within 4 of its standard errors;
Theory 1's k_v (one fit over both recordings' six damping ratios) within 1 % of the config's
3e9 kg s⁻¹ m⁻⁴.

Bounce and pitch (ζ 0.37 and 0.43, 14 % apart in ω_n, coupled by the c.g. ahead of the middle) are the
hard pair: a front push hardly moves pitch, a rear push hardly bounce.  Measured over seeds 7–12 at 20 bar
and this noise: |ω_n error| ≤ 0.48 % (bounce; standard errors 0.03–0.55 %), |ζ error| ≤ 1.2 %.  At the rig's
default noise (0.02 m/s²) and its one push per station (`his simulate`), the joint fit's errors on bounce
and pitch were 3–10 %, the events' means stood in (with a warning) and were 0.3–1.7 % from `his predict`
(standard errors 0.3–0.9 %; seeds 1–6): the rig's default campaign now pushes four times at each
station, harder (`vehicle_pushes`; tests/test_vehicle_free_default.py).
"""

from __future__ import annotations

import json

import pytest

from hiscli.config.topology import load_vehicle_config
from hiscli.io.recording import write_recording

pytestmark = pytest.mark.slow  # its `summary` fixture: among make check's longest (3-4 CPU-s)

CONFIG = "configs/vehicles/fullcar-roll-his.yaml"


PRESSURES = {"20 bar": 7, "12 bar": 4}  # each campaign's circuit pressure and seed


def rig_decays(path, seed: int = 7, pressure: float | None = None):
    """The post rig's free decays (`hiscli.rig.post`) at `pressure` (Pa, every circuit; None: the
    config's), written as a version-3 recording (two rounds of the half-car rig's pushes, 300–900 N, at a
    tenth of the default noise; the CLI's default campaign is tests/test_vehicle_free_default.py's)."""
    from hiscli.rig.post.experiments import post_free_decay
    from hiscli.rig.settings import Pushes

    cfg = load_vehicle_config(CONFIG)
    rec, _ = post_free_decay(cfg, {c: pressure for c in cfg.circuits} if pressure else None, seed=seed,
                             noise_std=0.002, pushes=Pushes(n_events=8))
    write_recording(rec, path)
    return path


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    """One fit-free of both campaigns: each recording's modes, Theory 1 over all six damping ratios."""
    from hiscli.cli.main import main
    from hiscli.units import parse_quantity

    d = tmp_path_factory.mktemp("postrig")
    recs = [str(rig_decays(d / f"decays-{p.replace(' ', '')}.h5", seed, parse_quantity(p, "pressure")))
            for p, seed in PRESSURES.items()]
    assert main(["fit-free", CONFIG, *recs, "--out", str(d / "ff"), "--no-figures"]) == 0
    return json.loads((d / "ff" / "summary.json").read_text())


def test_rig_decays_give_the_predicted_modes(summary):
    from hiscli.api import predict

    for rec, p in zip(summary["recordings"], PRESSURES, strict=True):
        sets = [f"circuits.{c}.mean_pressure={p}" for c in load_vehicle_config(CONFIG).circuits]
        predicted = {m.name: m for m in predict([CONFIG], overrides=sets).modes}
        for name in ("bounce", "roll", "pitch"):
            got, want = rec["modes"][name], predicted[name]
            assert got["omega_n_rad_s"] == pytest.approx(want.omega_n_rad_s, rel=0.005), (p, name)
            assert got["zeta"] == pytest.approx(want.zeta, rel=0.03), (p, name)
            assert abs(got["omega_n_rad_s"] - want.omega_n_rad_s) < 4 * got["omega_n_std"], (p, name)
            assert abs(got["zeta"] - want.zeta) < 4 * got["zeta_std"], (p, name)
            assert got["n_events"] >= 2, (p, name)


def test_theory1_gives_the_config_valve(summary):
    """k_v within 1 % of the config's.  Its 95 % interval (±0.3 %) is narrower than its error can be: the
    rig's decays hold a weak roll-coupled pole near 20 rad/s (ζ ≈ 0.4; not among the model's seven modes)
    that the fit keeps at 1e-5 m/s² noise and prunes at 2e-4 and above, which raises roll's ζ by 0.15 %
    (2 of its standard errors here; measured over seeds 7–12) and k_v by 0.3–0.5 %."""
    t1 = summary["theory1"]
    kv, (lo, hi) = t1["k_v"]["damper_valve"], t1["ci95"]["damper_valve"]
    assert kv == pytest.approx(3e9, rel=0.01) and hi - lo < 0.02 * kv, t1
    assert t1["verdict"] == "ok" and len(t1["modes_used"]) == 6
