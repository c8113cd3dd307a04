"""The selector in the open world: the measurement chain, failed candidates, quasi-likelihood, `partial`."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from _outcome_checks import assert_honest

from hiscli.diagnosis.instruments import inject_fault, instrument_library, measured_view

ROOT = Path(__file__).resolve().parents[1]
NOMINAL = ROOT / "rig_data" / "nominal"
# `_six_sweeps`' steps: at 1 Hz (0.5-19.5 Hz) the pairs are named as at 0.5 Hz (friction 4.25, 0.49, 10.07 N
# against 4.24, 0.50, 9.99; held-out χ² after 0.35, 0.83, 0.76 against 0.50, 0.96, 0.86), the tyre damping
# too, for ~15 % less CPU
F_STEP = 1.0


def _faulty_campaign(folder: Path, **fault) -> list[Path]:
    """The committed nominal campaign with one instrumentation fault in every recording (truth dropped)."""
    from hiscli.io.recording import read_recording, write_recording

    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for p in sorted(NOMINAL.glob("*.h5")):
        write_recording(inject_fault(read_recording(p), **fault), folder / p.name)
        out.append(folder / p.name)
    return out


def _diagnose(config_path, files, out: Path) -> dict:
    from hiscli.cli.main import main

    assert main(["diagnose", str(config_path), *map(str, files), "--no-figures", "--out", str(out)]) == 0
    return json.loads((out / "summary.json").read_text())


# ------------------------------------------------------------------------------------- measurement model
@pytest.mark.parametrize(("channel", "gain", "delay"), [
    ("wheel_right", 1.03, 0.0), ("wheel_left", 0.96, 0.0), ("sprung_left", 1.04, 0.0),
    ("sprung_right", 1.0, 3e-3), ("sprung_left", -1.0, 0.0), ("wheel_right", 1.0, 4e-3),
])
def test_measured_view_reproduces_the_analysis_of_a_faulty_channel(channel, gain, delay):
    """A fault injected into the time series and run through `process_stepped_sine` gives the T that
    `measured_view` predicts from the fault-free analysis (the second method: the analysis itself)."""
    from hiscli.analysis.stepped_sine import process_stepped_sine
    from hiscli.io.recording import read_recording

    rec = read_recording(NOMINAL / "stepped-sine_mc4_ao_20bar.h5")
    a = process_stepped_sine(rec)
    b = process_stepped_sine(inject_fault(rec, channel, gain, delay))
    Ta = np.column_stack([a.wheel_right, a.bounce, a.roll])
    Tb = np.column_stack([b.wheel_right, b.bounce, b.roll])
    lib = {c.name: c for c in instrument_library(rec.sprung_sensor_offset_m)}
    faults = {}
    if gain != 1.0:
        faults[lib[f"sensor_gain:{channel}"]] = {"gain": gain}
    if delay:
        # a delay on a wheel channel has no candidate (invisible in |T|): build one to check the equations
        cand = lib.get(f"sensor_delay:{channel}") or type(lib["sensor_delay:sprung_left"])(
            "sensor_delay", channel, lib["sensor_delay:sprung_left"].params, "", "")
        faults[cand] = {"delay": delay}
    pred = measured_view(Ta, a.omega, rec.sprung_sensor_offset_m, faults)
    # the spline delay (extrapolated over the first τ) is good to a few 1e-3; gains to float32
    tol = 5e-3 if delay else 1e-6
    np.testing.assert_allclose(np.abs(pred - Tb) / np.abs(Tb).max(axis=0), 0, atol=tol)
    if delay and channel.startswith("wheel"):  # a pure phase: invisible in |T|
        np.testing.assert_allclose((np.abs(Tb) - np.abs(Ta)) / np.abs(Ta).max(axis=0), 0, atol=tol)


def test_offset_error_scales_roll_only():
    T = np.array([[0.5 + 0.1j, 1.2 - 0.3j, 0.4 + 0.2j]])
    (c,) = [c for c in instrument_library(0.6) if c.effect == "sensor_offset_error"]
    out = measured_view(T, np.array([10.0]), 0.6, {c: {"offset": 0.66}})
    np.testing.assert_allclose(out, [[T[0, 0], T[0, 1], T[0, 2] * 1.1]], rtol=1e-12)


# ------------------------------------------------------------------------------------------ criteria
def test_quasi_likelihood_scales_lambda_by_the_overdispersion():
    from hiscli.diagnosis.selection import ALPHA, boundary_p, c_hat

    assert c_hat(50.0, 100, 1) == 1.0  # at the noise level: the plain likelihood
    assert c_hat(99_000.0, 100, 1) == pytest.approx(1000.0)
    # Λ = 5000 is overwhelming at the noise level but noise-sized when χ²/dof = 1000
    assert boundary_p(5000.0, 1) < 1e-100
    assert boundary_p(5000.0 / 1000.0, 1) > ALPHA / 14
    # the boundary mixture: half the χ²₁ tail for one parameter
    assert boundary_p(6.635, 1) == pytest.approx(0.005, rel=1e-3)


def test_a_candidate_the_validator_refuses_is_a_failed_candidate(cfg):
    """A fit that maps to a config the validator refuses is recorded as failed, with the reason."""
    from hiscli.cli.common import load_forced
    from hiscli.diagnosis.data import DiagnosisData
    from hiscli.diagnosis.effects import Candidate, CandidateParam
    from hiscli.diagnosis.selection import ModelState, Selector

    d = [load_forced(p) for p in sorted(NOMINAL.glob("stepped-sine_mc4_ao_*.h5"))[:2]]
    data = DiagnosisData(d, ["train", "test"])
    bad = Candidate("top_mount_compliance", (CandidateParam("compliance", 0.0, 0.0, 1e-5, 1e-7, 5e-8),),
                    lambda v: None if v["compliance"] <= 0 else {"stiffness": -1.0 / v["compliance"]},
                    "nowhere", "a mapping that leaves the validator's range")
    sel = Selector(cfg, data, [bad], jobs=1)
    state = ModelState(2.665e9)
    lm, start, why, _ = sel.safe_score(state, bad.name)
    assert lm == 0.0 and why.startswith("failed in screening") and "ValidationError" in why
    sc, new = sel.refit(state, bad.name, {"compliance": 1e-7}, 0.0, 1.0, 1.0, 1)
    assert new is None and sc.failed and not sc.accepted and "ValidationError" in sc.reasons[0]


def test_a_parameter_stepping_off_its_bound_is_held_there_and_the_others_scored(cfg):
    """One-sided score: on the gas_polytropic campaign (n = 1.35, no heat exchange) the heat-exchange rate
    would step below its bound 0; it is held at 0, and the score equals that of the candidate without it."""
    from dataclasses import replace

    from hiscli.cli.common import load_forced
    from hiscli.diagnosis.data import DiagnosisData
    from hiscli.diagnosis.selection import ModelState, Selector
    from hiscli.effects.gas_polytropic import candidate

    files = sorted((NOMINAL.parent / "gas_polytropic").glob("stepped-sine_mc4_ao_*.h5"))[:2]
    data = DiagnosisData([load_forced(p) for p in files], ["train", "test"])
    full = candidate(cfg)
    state = ModelState(2.665e9)
    lm, start, _ = Selector(cfg, data, [full], jobs=1).score(state, full.name)
    only_n = replace(full, params=full.params[:1])
    lm_n, start_n, _ = Selector(cfg, data, [only_n], jobs=1).score(state, full.name)
    assert start["thermal_rate"] == 0.0 and lm > 0.0
    assert lm == pytest.approx(lm_n, rel=1e-12) and start["n"] == pytest.approx(start_n["n"], rel=1e-12)
    assert 1.3 < start["n"] < 1.4  # toward the hidden n = 1.35


# ------------------------------------------------------------------------------------- whole diagnoses
@pytest.mark.parametrize(("effect", "channel", "param", "value", "tol"), [
    ("sensor_gain", "wheel_right", "gain", 1.03, 0.003),  # not top_mount_compliance
    ("sensor_delay", "sprung_left", "delay", 3e-3, 3e-4),
    ("sensor_gain", "sprung_left", "gain", -1.0, 0.003),  # polarity: |T| sees bounce and roll swap
    ("sensor_gain", "wheel_right", "gain", -1.0, 0.003),  # polarity: only the phase sees it
])
@pytest.mark.slow
def test_an_instrument_fault_is_named_as_the_instrument_with_its_channel(
        tmp_path, config_path, effect, channel, param, value, tol):
    files = _faulty_campaign(tmp_path / "rec", channel=channel, **{param: value})
    s = _diagnose(config_path, files, tmp_path / "out")
    assert s["outcome"] == "named", s["steps"]
    assert s["named_effects"] == [effect]
    p = s["effects"][effect]
    assert p["channel"] == channel
    assert p[param] == pytest.approx(value, abs=tol)
    assert s["reduced_chi2_test_after"] < 2.0


@pytest.mark.slow
def test_a_wheel_delay_invisible_in_magnitudes_is_named_from_the_phase(tmp_path, config_path):
    """3 ms on wheel_right changes no |T|; the phase error −ωτ of T_wr names it, with its channel."""
    files = _faulty_campaign(tmp_path / "rec", channel="wheel_right", delay=3e-3)
    s = _diagnose(config_path, files, tmp_path / "out")
    assert s["outcome"] == "named", s["steps"]
    assert s["named_effects"] == ["sensor_delay"]
    p = s["effects"]["sensor_delay"]
    assert p["channel"] == "wheel_right"
    assert p["delay"] == pytest.approx(3e-3, rel=0.05)


def _fixture_resonance(rec, channel: str, f_hz: float = 14.0, zeta: float = 0.03):
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from outside_effects import fixture_resonance

    return fixture_resonance(rec, channel, f_hz, zeta)


@pytest.mark.slow
def test_an_outside_effect_is_never_a_confident_name_and_its_remainder_is_located(tmp_path, config_path):
    """A 14 Hz fixture resonance (ζ 3 %) on the right-wheel accelerometer: no candidate holds it."""
    from hiscli.io.recording import read_recording, write_recording

    (tmp_path / "rec").mkdir()
    files = []
    for p in sorted(NOMINAL.glob("*.h5")):
        write_recording(_fixture_resonance(read_recording(p), "wheel_right"), tmp_path / "rec" / p.name)
        files.append(tmp_path / "rec" / p.name)
    s = _diagnose(config_path, files, tmp_path / "out")
    assert s["outcome"] in ("partial", "unexplained"), s["steps"]
    top = s["remainder"][0]
    assert (top["channel"], top["band"]) == ("wheel_right", "8-15 Hz")
    assert top["reduced_chi2"] > 2.0
    assert [r["reduced_chi2"] for r in s["remainder"]] == sorted((r["reduced_chi2"] for r in s["remainder"]),
                                                                 reverse=True)
    report = (tmp_path / "out" / "report.md").read_text()
    assert "the gap sits in wheel_right 8–15 Hz" in report
    # --no-figures: no PNG or PDF, and report.md links none
    assert "## Figures" not in report and not list((tmp_path / "out").glob("*.p[dn][gf]"))


@pytest.mark.slow
def test_parallel_candidates_give_the_serial_result(cfg, tmp_path):
    """Refits in forked processes start from the same warm starts as the serial loop: identical numbers."""
    from hiscli.cli.common import load_forced
    from hiscli.diagnosis.data import DiagnosisData, hold_out
    from hiscli.diagnosis.effects import library
    from hiscli.diagnosis.selection import Selector

    files = _faulty_campaign(tmp_path, channel="wheel_right", gain=1.03)
    d = [load_forced(p) for p in files if p.name.startswith("stepped-sine_mc4_ao")]
    split, _ = hold_out(d)
    lib = [c for c in library(cfg) if c.name == "gas_polytropic"]
    keep = ("sensor_gain:wheel_right", "sensor_gain:sprung_left")
    lib += [c for c in instrument_library(0.6) if c.name in keep]
    runs = [Selector(cfg, DiagnosisData(d, split, offsets=[0.6] * 3), lib, jobs=j).run() for j in (1, 2)]
    assert runs[0].named == runs[1].named == ("sensor_gain:wheel_right",)
    for a, b in zip(runs[0].candidates, runs[1].candidates, strict=True):
        assert (a.name, a.chi2_train, a.chi2_test, a.params) == (b.name, b.chi2_train, b.chi2_test, b.params)


PAIRS = {  # hidden together; the second pair's members are each outscored alone by look-alikes of their sum
    "valve+friction": ({"valve_nonlinearity": {"knee_flow": 9e-5, "slope_ratio": 0.5},
                        "coulomb_friction": {"force": 4.0}}, 97_000,
                       {"coulomb_friction": ("force", 4.0), "valve_nonlinearity": ("slope_ratio", 0.5)}),
    # friction 0.5 N is the weaker member: with the old uniform floor of 5e-4 (held-out χ²/n 0.66 at the
    # noise) refitting without it left 1.34, within the practical threshold, and the drop test dropped it;
    # with σ at the noise the held-out data need it (fitted 0.498 N)
    "friction+fluid": ({"coulomb_friction": {"force": 0.5}, "fluid_compliance": {"bulk_modulus": 8.5e9}},
                       98_000, {"coulomb_friction": ("force", 0.5),
                                "fluid_compliance": ("bulk_modulus", 8.5e9)}),
    # issue 24: a gas index with a strong friction (the pair was once rejected, its thermal rate "pinned")
    "gas+friction": ({"gas_polytropic": {"n": 1.3}, "coulomb_friction": {"force": 10.0}}, 71_000,
                     {"gas_polytropic": ("n", 1.3), "coulomb_friction": ("force", 10.0)}),
}


@pytest.mark.slow
@pytest.mark.parametrize("pair", list(PAIRS))
def test_a_pair_of_effects_is_named_without_a_third(tmp_path, config_path, cfg, pair):
    """Two effects hidden together (virtual rig, 6 sweeps at 1 Hz steps): those that matter on the
    held-out data named (the keys of the pair's values), nothing else.  Friction 0.5 N with fluid
    compliance B = 8.5e9 Pa ended `ambiguous` (gas index vs a wheel gain) before pairs were screened and
    refit together; both are named since σ is the noise's (the floors of `diagnosis.data`)."""

    effects, seed, values = PAIRS[pair]
    s = _diagnose(config_path, _six_sweeps(cfg, tmp_path, seed, effects), tmp_path / "out")
    assert s["outcome"] == "named", s["steps"]
    assert sorted(s["named_effects"]) == sorted(values)
    for name, (param, truth) in values.items():
        assert s["effects"][name][param] == pytest.approx(truth, rel=0.3), name
    assert_honest(s)


@pytest.mark.slow
def test_a_pair_whose_member_needs_its_law_shape_frees_it(tmp_path, config_path):
    """A top mount with 2 kg of hardware mass at each strut beside a sprung mass 1.9 % heavier than the
    config's (virtual rig, the rig's own mount law).  The pair is refit at today's massless mount, and the
    roll inertia was named for the mount's mass (2mb² of it), `partial` in roll at 15-20 Hz; the final
    model's held shapes are now tried (`Selector._final_shapes`): the truth's two named, at their values."""
    from hiscli.config.load import load_config

    rig = load_config(config_path, ["mass_configs.4.sprung_mass=611 kg"])
    effects = {"top_mount_compliance": {"stiffness": 8e6, "mass": 2.0}}
    s = _diagnose(config_path, _six_sweeps(rig, tmp_path, 53_000, effects), tmp_path / "out")
    assert s["outcome"] == "named", s["steps"]
    assert sorted(s["named_keys"]) == ["recalibrate:mass_configs.4.sprung_mass", "top_mount_compliance"]
    mount = s["effects"]["top_mount_compliance"]
    assert mount["mass"] == pytest.approx(2.0, rel=0.1) and mount["stiffness"] == pytest.approx(8e6, rel=0.05)
    assert s["effects"]["recalibrate:mass_configs.4.sprung_mass"]["value"] == pytest.approx(611.0, rel=2e-3)
    assert_honest(s)


def _six_sweeps(cfg, folder: Path, seed: int, effects: dict) -> list[Path]:
    """Virtual-rig sweeps (6, `F_STEP` apart) of both arrangements at 15, 20 and 25 bar (no truth file)."""
    from hiscli.io.recording import write_recording
    from hiscli.rig.experiments import simulate_stepped_sine

    files = []
    setups = [(a, b) for a in ("anti-oppositional", "anti-synchronous") for b in (15, 20, 25)]
    for k, (arr, bar) in enumerate(setups):
        rec, _ = simulate_stepped_sine(cfg, 4, arr, bar * 1e5, seed=seed + k, fs=200.0, noise_std=0.02,
                                       f_step=F_STEP, min_record_s=2.0, min_cycles=6.0, effects=effects)
        files.append(folder / f"ss_{arr[:6]}_{bar}.h5")
        write_recording(rec, files[-1])  # no truth sidecar is written
    return files


@pytest.mark.slow
def test_a_config_value_off_is_never_an_ambiguity_with_the_gap_open(tmp_path, config_path):
    """Issue 24: a tyre damping the config takes as zero (400 N s/m per side on the rig) once gave
    `ambiguous (sensor_gain vs sensor_gain)` with the held-out gap unchanged.  It now has candidates of its
    own (`structural_damping`, `recalibrate:mechanics.tyre_damping.right`; the driven left tyre is not seen
    by the sweeps): what is named, or each side of an ambiguity, is a tyre damping that closes the gap."""
    from hiscli.config.load import load_config

    rig = load_config(config_path, ["mechanics.tyre_damping.left=400 N*s/m",
                                    "mechanics.tyre_damping.right=400 N*s/m"])
    s = _diagnose(config_path, _six_sweeps(rig, tmp_path, 71_000, {}), tmp_path / "out")
    tyre = {"structural_damping", "recalibrate:mechanics.tyre_damping.right"}
    assert s["outcome"] in ("named", "ambiguous"), s["steps"]
    assert set(s["ambiguous"] or s["named_keys"]) <= tyre, s["steps"]
    assert_honest(s)


@pytest.mark.slow
def test_one_broadband_run_of_a_nominal_rig_is_none(tmp_path, config_path, cfg):
    """Issue 24: one random broadband run (nothing to hold out) of the nominal rig gave `ambiguous
    (gas_polytropic)`, n 1.408 (truth 1.4): its fitted-data gap (reduced χ² 2.6) is the noise level."""
    from hiscli.io.recording import write_recording
    from hiscli.rig.experiments import simulate_broadband

    rec, _ = simulate_broadband(cfg, 4, "anti-oppositional", 20e5, seed=1, duration_s=60.0, n_runs=1)
    write_recording(rec, tmp_path / "bb.h5")
    s = _diagnose(config_path, [tmp_path / "bb.h5"], tmp_path / "out")
    assert s["outcome"] == "none", s["steps"]
    assert s["named_effects"] == [] and s["ambiguous"] is None
    assert s["reduced_chi2_test_after"] == pytest.approx(s["reduced_chi2_test_before"])


def test_remainder_is_located_largest_first_with_the_amplitude_dependence_the_model_misses():
    """Two amplitudes of one setup; the data's right wheel grows 5 % in 8–15 Hz, the model does not."""
    from hiscli.diagnosis.data import MODEL_FLOOR, DiagnosisData
    from hiscli.diagnosis.diagnostics import amplitude_dependence, describe_remainder, remainder, residual_map
    from hiscli.fitting.forced import FRFData

    f = np.arange(0.5, 20.01, 0.25)
    mag = np.column_stack([np.ones_like(f), 0.5 * np.ones_like(f), 2 * np.ones_like(f)])
    big = mag.copy()
    big[(f > 8) & (f <= 15), 0] *= 1.05
    big[(f > 15), 1] *= 1.01
    a = FRFData(f, mag, "anti-oppositional", 4, 2e6, sigma=1e-3 * mag, amplitude_m=1.3e-3)
    b = FRFData(f, big, "anti-oppositional", 4, 2e6, sigma=1e-3 * big, amplitude_m=2.6e-3)
    data = DiagnosisData([a, b], ["train", "test"])
    model = [a.as_transmissibility(), a.as_transmissibility()]  # amplitude-independent
    rem = remainder(residual_map(data, model), 2.0, amplitude_dependence(data, model))
    assert [(r["channel"], r["band"], r["amplitude_mm"]) for r in rem] == [
        ("wheel_right", "8-15 Hz", 2.6), ("bounce", "15-20 Hz", 2.6)]
    # r = 0.05/√(σ² + floor²) with σ = 1e-3·1.05, floor ρ·1.05 (relative to the measured |T|)
    rho = MODEL_FLOOR
    assert rem[0]["reduced_chi2"] == pytest.approx((0.05 / (1.05 * np.hypot(1e-3, rho))) ** 2, rel=1e-9)
    amp = rem[0]["amplitude_dependence"]
    assert amp["mean_change_pct"] == pytest.approx(100 * np.log(1.05), rel=1e-9)
    text = describe_remainder(rem)
    assert text.startswith("the gap sits in wheel_right 8–15 Hz at anti-oppositional, 20 bar (held out)")
    assert "changing with amplitude" in text
    # the model that has the amplitude dependence leaves none
    assert remainder(residual_map(data, [a.as_transmissibility(), b.as_transmissibility()]), 2.0) == []


def test_a_sprung_lag_and_the_other_sprung_lead_look_alike_in_magnitudes():
    """Why sprung delays are lags only: h_sl = e^{−iωτ} and h_sr = e^{+iωτ} give the same |T|."""
    lib = {c.name: c for c in instrument_library(0.6)}
    T = np.array([[0.5 + 0.1j, 1.2 - 0.3j, 0.4 + 0.2j], [0.2 - 0.4j, 0.9 + 0.6j, -0.3 + 0.5j]])
    w = np.array([20.0, 60.0])
    lag = measured_view(T, w, 0.6, {lib["sensor_delay:sprung_left"]: {"delay": 3e-3}})
    lead = measured_view(T, w, 0.6, {lib["sensor_delay:sprung_right"]: {"delay": -3e-3}})
    np.testing.assert_allclose(np.abs(lag), np.abs(lead), rtol=1e-12)
    assert not np.allclose(np.abs(lag), np.abs(T))
    assert lib["sensor_delay:sprung_right"].params[0].lower == 0.0


@pytest.mark.slow
def test_a_named_fault_with_an_outside_effect_left_over_is_partial(tmp_path, config_path):
    """A 4 % gain on wheel_right (a candidate) plus the body's bending mode (none): `partial`, the gain
    named, the remainder at bounce 15–20 Hz, in words in report.md and boxed on the residual map."""
    from hiscli.io.recording import read_recording, write_recording

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from outside_effects import body_bending

    (tmp_path / "rec").mkdir()
    files = []
    for p in sorted(NOMINAL.glob("*.h5")):
        rec = body_bending(inject_fault(read_recording(p), "wheel_right", gain=1.04))
        write_recording(rec, tmp_path / "rec" / p.name)
        files.append(tmp_path / "rec" / p.name)
    s = _diagnose(config_path, files, tmp_path / "out")
    assert s["outcome"] == "partial", s["steps"]
    assert s["named_effects"] == ["sensor_gain"]
    assert s["effects"]["sensor_gain"]["channel"] == "wheel_right"
    assert s["effects"]["sensor_gain"]["gain"] == pytest.approx(1.04, abs=0.005)
    assert s["reduced_chi2_test_after"] > 2.0
    assert (s["remainder"][0]["channel"], s["remainder"][0]["band"]) == ("bounce", "15-20 Hz")
    report = (tmp_path / "out" / "report.md").read_text()
    assert "**Partial**" in report and "the gap sits in bounce 15–20 Hz" in report
    assert s["remainder_text"].startswith("the gap sits in bounce 15–20 Hz")


def test_forward_selection_goes_on_while_the_held_out_chi2_is_above_the_noise():
    """Below the practical threshold (reduced χ² 2) a further effect may still be asked for: the forward
    steps go on while P(χ²_n ≥ χ²_test) < α.  For n = 200 the 99 % point of χ²_n is 249.45 (tables)."""
    from types import SimpleNamespace

    from hiscli.diagnosis.selection import ALPHA, Selector

    assert ALPHA == 0.01
    sel = SimpleNamespace(n_test=200)
    assert not Selector.above_noise(sel, 200.0)  # at the noise
    assert not Selector.above_noise(sel, 249.0)  # just inside the 99 % point
    assert Selector.above_noise(sel, 250.0)  # just beyond it, though the reduced χ² is only 1.25


# ------------------------------------------------------------------------------------- honest outcomes
def test_outcome_rules_on_hand_values(cfg):
    """specs/effects.md's rules on values worked by hand: a physical-limit bound, one standard error of
    the null, the plausible range, the drop test (threshold G = 2: above it, and by more than G − 1)."""
    from hiscli.diagnosis.effects import library
    from hiscli.diagnosis.outcomes import at_null, drop_reasons, implausible, limits, value_reasons

    lib = {c.name: c for c in [*library(cfg), *instrument_library(0.6)]}
    gas, gain, mount = lib["gas_polytropic"], lib["sensor_gain:wheel_left"], lib["top_mount_compliance"]
    assert limits(gas, {"n": 1.33, "thermal_rate": 5e-5}) == {"thermal_rate": 0.0}  # the adiabatic gas
    assert limits(gas, {"n": 1.33, "thermal_rate": 100.0}) == {}  # the rate's top is no physical limit
    assert limits(gain, {"gain": 0.5}) == {}  # a gain on its bound is pinned, not a simpler law
    # the names at their null: n 1.392 ± 0.02 against 1.4; a gain 1.003 ± 0.005
    assert at_null("gas_polytropic", gas, {"n": 1.392, "thermal_rate": 0.0},
                   {"gas_polytropic.n": 0.02}, held=["thermal_rate"])
    assert not at_null("gas_polytropic", gas, {"n": 1.392, "thermal_rate": 0.0},
                       {"gas_polytropic.n": 0.002}, held=["thermal_rate"])
    assert value_reasons("sensor_gain:wheel_left", gain, {"gain": 1.003},
                         {"sensor_gain:wheel_left.gain": 0.005}) == ["within its standard error of the null"]
    assert value_reasons("sensor_gain:wheel_left", gain, {"gain": 1.03},
                         {"sensor_gain:wheel_left.gain": 0.005}) == []
    # a mount stiffer than steel (2e9 N/m: compliance 5e-10 m/N) is implausible; 2.7e7 N/m is not
    assert implausible(mount, {"compliance": 5e-10, "damping_time": 0.0, "mass": 0.0}) == [
        "compliance = 5e-10 outside 1e-09..1e-05"]
    assert implausible(mount, {"compliance": 1 / 2.7e7, "damping_time": 0.0, "mass": 0.0}) == []
    n = 444  # G = 1.3
    assert drop_reasons(1.0, 1.4, n) == [] and drop_reasons(1.2, 1.45, n)  # 1.45 − 1.2 = 0.25 < 0.3
    assert drop_reasons(0.9, 1.25, n) and drop_reasons(50.0, 64.0, n)  # within G; a partial's 28 % rise
    assert drop_reasons(50.0, 66.0, n) == []  # 16/50 > 0.3
    assert drop_reasons(1.0, 1.6, 50) and drop_reasons(1.0, 1.8, 50) == []  # 50 points: G = 1.73


def test_a_fit_on_a_physical_limit_is_held_there_and_refitted(cfg):
    """`Selector._at_limits`: the thermal rate stopped 5e-5 1/s off its limit 0 is held at exactly 0 and the
    rest refitted once; a rate fitted to exactly its null, or n on its bound, is left alone."""
    from types import SimpleNamespace

    from hiscli.diagnosis.effects import library
    from hiscli.diagnosis.selection import ModelState, Selector

    gas = next(c for c in library(cfg) if c.name == "gas_polytropic")
    calls = []

    def fit(state, names):
        calls.append((state, tuple(names)))
        return state, SimpleNamespace(at_bound=lambda: [])

    sel = SimpleNamespace(library={"gas_polytropic": gas}, fit=fit)
    rep = SimpleNamespace(at_bound=lambda: ["gas_polytropic.thermal_rate", "gas_polytropic.n"])
    near = ModelState(3e9, {"gas_polytropic": {"n": 1.0, "thermal_rate": 5e-5}})
    new, _, why = Selector._at_limits(sel, near, rep, ["gas_polytropic"])
    assert new.effects["gas_polytropic"] == {"n": 1.0, "thermal_rate": 0.0}
    assert new.held == {"gas_polytropic.thermal_rate"} and len(calls) == 1
    assert why == ["gas_polytropic.thermal_rate held at 0 (a physical limit: the simpler law)"]
    at_null = ModelState(3e9, {"gas_polytropic": {"n": 1.0, "thermal_rate": 0.0}})
    assert Selector._at_limits(sel, at_null, rep, ["gas_polytropic"])[0] is at_null and len(calls) == 1
    # the held parameter is not a free parameter of the next fit
    real = Selector.__new__(Selector)
    real.library = {"gas_polytropic": gas}
    assert [p.name for p in real._params(new, ["gas_polytropic"])] == ["k_v_cyl", "gas_polytropic.n"]
