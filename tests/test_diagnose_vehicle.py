"""Issue 27, acceptance 4: `his diagnose VEHICLE.yaml REC...` on synthetic campaigns of the virtual four-post
rig (the nonlinear time-domain rig, independent of the frequency-domain model the diagnosis fits) of
`fullcar-roll-his.yaml`: bounce, roll, pitch and warp sweeps (20 steps, 0.5–19.5 Hz, ±2.6 mm), the warp
sweep held out.  (a) Coulomb friction hidden in every strut is named, its force within 15 % of the rig's;
(b) without it the outcome is `none`; (c) a corner's spring stiffness 10 % below the config's (declared
uncertain, with a second corner's as a rival) is named as that station's recalibration; (d) config_out.yaml
carries the named friction in its `effects:` block, and diagnosed again the campaign is `none`.  The friction
campaign's sweeps are sampled at 1 kHz (the others at 200 Hz, `FS_NO_FRICTION`): at 200 Hz friction's odd
harmonics (the rig's accelerometers have no anti-alias filter) alias onto the fundamental, 0.5–0.8 % of |T|
on the wheels at 4–5 Hz (benchmarks/diagnose_vehicle.py's docstring; the rig's step plan, once one 5 ms
ETDRK4 step missing the friction by 1–1.5 % at 10 N, now follows friction's slope: hiscli.rig.stepping)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hiscli.config.topology import load_vehicle_config
from hiscli.io import drive_pattern, station_positions, write_recording

FULLCAR = "configs/vehicles/fullcar-roll-his.yaml"
PATTERNS = ("bounce", "roll", "pitch", "warp")
FRICTION_N = 10.0  # per strut (the benchmark names 10, 20 and 40 N on 79-step sweeps)
FS = 1000.0  # Hz (the module docstring)
# the campaigns without friction at rig_data's 200 Hz: nothing there aliases as friction does (the nominal one
# `none`, held-out χ² 0.74 against 0.52 at 1 kHz; the spring named, 0.002 % off against 0.03 %) for a third
# of the CPU of their simulation and diagnosis
FS_NO_FRICTION = 200.0
K_CONFIG = 18e3  # N/m, the config's fl spring
K_TRUE = K_CONFIG / 1.1  # the rig's: the config's value is 10 % high
UNCERTAIN = ["uncertain.stations.fl.spring.stiffness=±20 %", "uncertain.stations.rr.spring.stiffness=±20 %"]


def _campaign(folder, sets=(), effects=None, fs=FS) -> list:
    """Four sweeps of the post rig (one staggered batch) sampled at `fs`, written as format-3 recordings."""
    from hiscli.rig.post.experiments import post_stepped_sines
    from hiscli.rig.settings import SineSteps

    cfg = load_vehicle_config(FULLCAR, sets)
    pos = station_positions(cfg)
    steps = SineSteps(f_start=0.5, f_stop=19.5, f_step=1.0, min_record_s=2.0, min_cycles=8.0)
    sweeps = post_stepped_sines(cfg, [drive_pattern(p, pos) for p in PATTERNS], steps=steps, seed=3,
                                fs=fs, effects=effects)
    folder.mkdir()
    paths = [folder / f"{p}.h5" for p in PATTERNS]
    for (rec, _), path in zip(sweeps, paths, strict=True):
        write_recording(rec, path)
    return paths


CAMPAIGNS = {  # name -> (the truth's --set overrides, its hidden effects, the sampling rate)
    "friction": ((), {"coulomb_friction": {"force": FRICTION_N}}, FS),
    "nominal": ((), None, FS_NO_FRICTION),
    "spring": ([f"stations.fl.spring.stiffness={K_TRUE} N/m"], None, FS_NO_FRICTION),
}


class _Campaigns(dict):
    """The module's campaigns, each simulated when a test first asks for it (`make check` leaves out the
    slow friction tests, and so the friction campaign)."""

    def __init__(self, root: Path):
        super().__init__()
        self.root = root

    def __missing__(self, name: str) -> list:
        sets, effects, fs = CAMPAIGNS[name]
        self[name] = _campaign(self.root / name, sets, effects, fs)
        return self[name]


@pytest.fixture(scope="module")
def campaigns(tmp_path_factory):
    return _Campaigns(tmp_path_factory.mktemp("vehicle_campaigns"))


def _diagnose(paths, overrides=()):
    from hiscli.api import diagnose

    return diagnose(FULLCAR, paths, overrides=overrides)


@pytest.fixture(scope="module")
def friction_diagnosis(campaigns, tmp_path_factory):
    r = _diagnose(campaigns["friction"])
    out = tmp_path_factory.mktemp("friction_diagnosis") / "diag"
    r.write(out, figures=False)
    return r, out / "config_out.yaml"


@pytest.mark.slow
def test_friction_in_every_strut_is_named(friction_diagnosis):
    r, _ = friction_diagnosis
    assert r.outcome == "named" and r.named_effects == ["coulomb_friction"], r.candidates
    force = r.effects["coulomb_friction"]["force"]
    print(f"coulomb_friction: fitted {force:.3f} N per strut, rig {FRICTION_N:g} N; held-out reduced χ² "
          f"{r.reduced_chi2_test_before:.3g} -> {r.reduced_chi2_test_after:.3g}")
    assert abs(force / FRICTION_N - 1) < 0.15
    assert r.reduced_chi2_test_after < 2.0 < r.reduced_chi2_test_before
    assert r.epsilon_after < r.epsilon_before
    assert "warp" in r.hold_out and [s.split for s in r.splits] == ["train"] * 3 + ["test"]


@pytest.mark.slow
def test_config_out_carries_the_friction_and_rediagnosed_is_none(campaigns, friction_diagnosis):
    """config_out.yaml's effects: block is the named friction (the fitted force, SI), and as the starting
    model of a second diagnosis of the same campaign it leaves the gap at the noise: `none`."""
    first, config_out = friction_diagnosis
    after = load_vehicle_config(config_out)
    assert after.effects.coulomb_friction.force == pytest.approx(first.effects["coulomb_friction"]["force"])
    from hiscli.api import diagnose

    r = diagnose(config_out, campaigns["friction"])
    print(f"rediagnosed with config_out: {r.outcome}, held-out reduced χ² {r.reduced_chi2_test_before:.3g}")
    assert r.outcome == "none" and r.named_effects == []
    assert r.reduced_chi2_test_before < 2.0 < first.reduced_chi2_test_before


def test_config_effects_simulated_as_effect_option(tmp_path):
    """`his simulate` honours a vehicle config's effects: block: the same recording as --effect's."""
    from hiscli.api import simulate

    kw = dict(kind="free-decay", sample_rate=200.0, seed=5)
    by_cfg = simulate(FULLCAR, overrides=["effects.coulomb_friction.force=10 N"], **kw)
    by_opt = simulate(FULLCAR, effects=["coulomb_friction:force=10"], **kw)
    a, b = by_cfg.recording, by_opt.recording
    assert len(a.events) == len(b.events) > 0
    for ea, eb in zip(a.events, b.events, strict=True):
        np.testing.assert_array_equal(ea.acceleration, eb.acceleration)
    assert by_cfg.truth["effects_requested"]["coulomb_friction"]["force"] == 10.0


@pytest.mark.parametrize("command", ["predict", "ride", "fit-free", "fit-forced"])
def test_linear_commands_refuse_a_vehicle_effects_block(run_his, tmp_path, command):
    extra = {"ride": ["--road", "C", "--speed", "20 m/s"], "predict": []}.get(command, [tmp_path / "r.h5"])
    code, _, err = run_his(command, FULLCAR, "--set", "effects.coulomb_friction.force=10 N", *extra,
                           "--out", tmp_path / "o")
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "effects.coulomb_friction" in err and f"his {command}" in err, err
    assert not (tmp_path / "o").exists()


def test_nominal_campaign_is_none(campaigns):
    r = _diagnose(campaigns["nominal"])
    print(f"nominal: held-out reduced χ² {r.reduced_chi2_test_before:.3g}")
    assert r.outcome == "none" and r.named_effects == []
    assert r.reduced_chi2_test_before < 2.0


@pytest.mark.slow  # among make check's longest (2-6 CPU-s); make test runs it
def test_spring_recalibration_named_with_its_station(campaigns, run_his, tmp_path):
    """Through the CLI: summary.json's contract keys, and config_out.yaml a vehicle config with the value."""
    out = tmp_path / "diag"
    sets = [a for s in UNCERTAIN for a in ("--set", s)]
    code, stdout, err = run_his("diagnose", FULLCAR, *campaigns["spring"], *sets, "--out", out)
    assert code == 0, err
    s = json.loads((out / "summary.json").read_text())
    key = "recalibrate:stations.fl.spring.stiffness"
    assert s["outcome"] == "named" and s["named_effects"] == [key], s["candidates"]
    assert {"candidates", "epsilon_before", "epsilon_after", "remainder", "config_out"} <= set(s)
    value = s["effects"][key]["value"]
    print(f"fl spring: fitted {value:.1f} N/m, rig {K_TRUE:.1f} N/m; {s['effects'][key]['statement']}")
    assert abs(value / K_TRUE - 1) < 0.02
    assert "fl spring stiffness looks" in s["effects"][key]["statement"] and " high " in \
        s["effects"][key]["statement"]
    assert "fl spring stiffness" in stdout
    after = load_vehicle_config(s["config_out"])
    assert after.stations["fl"].spring.stiffness == pytest.approx(K_TRUE, rel=0.02)
    assert after.stations["rr"].spring.stiffness == K_CONFIG


def test_vehicle_curve_is_the_linear_model_in_the_linear_limit(campaigns):
    """The adapter's post-rig response (no effect, a tiny drive amplitude: the gas law's describing
    function at 1) against fit-forced's linear projection H(jω) g of `Vehicle.frf` (a second path)."""
    from dataclasses import replace

    from hiscli.analysis.vehicle_sine import load_vehicle_frf
    from hiscli.diagnosis.vehicle import VehicleModels, VehicleState
    from hiscli.fitting.vehicle_forced import VehicleFRFModel

    cfg = load_vehicle_config(FULLCAR)
    d = load_vehicle_frf(campaigns["nominal"][1], station_positions(cfg))
    tiny = replace(d, amplitude_m=1e-9)
    c, _ = VehicleModels(cfg).curve(VehicleState(cfg, ()), tiny, d.omega, 1e-12, None)
    ref = VehicleFRFModel(cfg, d).transmissibility({})
    np.testing.assert_allclose(c.series(), ref, rtol=1e-6, atol=1e-9)


def test_half_car_recording_refused(run_his, tmp_path):
    code, _, err = run_his("diagnose", FULLCAR, "rig_data/nominal/stepped-sine_mc4_ao_15bar.h5", "--out",
                           tmp_path / "d")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "stepped-sine_mc4_ao_15bar.h5" in err, err
    assert not (tmp_path / "d").exists()


def test_hold_out_by_pressure_else_by_drive_pattern():
    """Whole sweeps: the middle of three pressures (the half-car's rule), else the last drive pattern."""
    from types import SimpleNamespace as NS

    from hiscli.diagnosis.vehicle import vehicle_hold_out

    by_p = [NS(mean_pressure_Pa=p * 1e5, arrangement=a) for p in (15, 20, 25) for a in ("roll", "pitch")]
    assert vehicle_hold_out(by_p)[0] == ["train", "train", "test", "test", "train", "train"]
    by_pattern = [NS(mean_pressure_Pa=20e5, arrangement=a) for a in ("roll", "pitch", "roll")]
    split, note = vehicle_hold_out(by_pattern)
    assert split == ["train", "test", "train"] and "pitch" in note
    assert vehicle_hold_out(by_pattern[:1])[0] == ["train"]


def test_bad_uncertain_key_of_a_vehicle_config_refused(run_his, tmp_path):
    code, _, err = run_his("diagnose", FULLCAR, tmp_path / "none.h5", "--set",
                           "uncertain.stations.fl.spring.stifness=±10 %", "--out", tmp_path / "d")
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "uncertain.stations.fl.spring.stifness" in err and "stiffness" in err, err
    assert not (tmp_path / "d").exists()
