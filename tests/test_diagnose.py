"""The discrepancy workflow on the committed virtual-rig campaigns, each with one hidden effect."""

from __future__ import annotations

import builtins
import io
import json
from contextlib import contextmanager
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
from _outcome_checks import assert_honest

from hiscli.cli.common import load_forced
from hiscli.diagnosis.effects import library, with_effects
from hiscli.fitting.forced import fit_theory2
from hiscli.model import halfcar_from_config

ROOT = Path(__file__).resolve().parents[1]
RIG = ROOT / "rig_data"
EFFECTS = ["top_mount_compliance", "valve_nonlinearity", "coulomb_friction", "gas_polytropic",
           "fluid_compliance"]


def recordings(campaign: str) -> list[Path]:
    return sorted((RIG / campaign).glob("*.h5"))


@contextmanager
def truth_reads():
    """The truth sidecars (*.truth.json) opened while inside, through open, io.open or pathlib."""
    seen, real = [], builtins.open

    def guarded(file, *args, **kwargs):
        if str(file).endswith(".truth.json"):
            seen.append(str(file))
        return real(file, *args, **kwargs)

    with mock.patch("builtins.open", guarded), mock.patch("io.open", guarded):
        yield seen


@pytest.fixture(scope="module")
def diagnosed(tmp_path_factory, config_path):
    """Run `his diagnose` once per campaign (in-process) and keep the summaries."""
    from hiscli.cli.main import main

    out = {}
    base = tmp_path_factory.mktemp("diag")

    def run(campaign: str, files=None, name=None):
        key = name or campaign
        if key not in out:
            d = base / key
            with truth_reads() as seen:
                code = main(["diagnose", str(config_path), *map(str, files or recordings(campaign)),
                             "--no-figures", "--out", str(d)])
            assert code == 0
            run.truth_reads[key] = seen
            out[key] = (json.loads((d / "summary.json").read_text()), d)
        return out[key]

    run.truth_reads = {}
    return run


def test_null_candidates_leave_the_model_untouched(cfg):
    omega = 2 * np.pi * np.arange(0.5, 20.01, 0.5)
    ref = halfcar_from_config(cfg, 4, "anti-oppositional", 20e5).transmissibility(omega, 2.6e-3).magnitudes()
    for cand in library(cfg):
        assert cand.to_effect(cand.null_values()) is None, cand.name
        c = with_effects(cfg, {cand.name: cand.to_effect(cand.null_values())})
        got = (
            halfcar_from_config(c, 4, "anti-oppositional", 20e5).transmissibility(omega, 2.6e-3).magnitudes()
        )
        np.testing.assert_array_equal(got, ref)


@pytest.mark.slow
def test_gas_law_describing_function_brings_theory2_to_the_noise_at_25_bar(cfg):
    sweeps = [load_forced(p) for p in recordings("nominal") if "25bar" in p.name]
    assert len(sweeps) == 2
    for d in sweeps:
        df = fit_theory2(cfg, [d], describing=True)
        lin = fit_theory2(cfg, [d], describing=False)
        assert df.k_v == pytest.approx(2.665e9, rel=0.005)
        assert df.epsilon < 3 * df.noise_epsilon  # at the noise level
        assert lin.epsilon > 30 * df.epsilon  # the linear model leaves ε far larger


@pytest.mark.slow
def test_nominal_campaign_gives_none(diagnosed):
    s, _ = diagnosed("nominal")
    assert s["outcome"] == "none" and s["named_effects"] == []
    assert s["unseen_decays"] == []  # no decay of mass configs 1-3 is off the model


@pytest.mark.slow
@pytest.mark.parametrize("effect", EFFECTS)
def test_hidden_effect_is_named_first_and_the_held_out_gap_halves(diagnosed, effect):
    s, d = diagnosed(effect)
    assert s["outcome"] == "named", s
    assert s["named_effects"][0] == effect
    assert s["epsilon_after"] <= 0.5 * s["epsilon_before"]
    # an effect every decay shares moves them together (friction in the linear modes: z to −3)
    assert s["unseen_decays"] == []
    assert (d / "config_out.yaml").exists() and (d / "report.md").read_text().startswith("# Diagnosis")


@pytest.mark.slow
def test_config_out_reproduces_the_augmented_model(diagnosed, config_path):
    from hiscli.config import load_config

    s, d = diagnosed("top_mount_compliance")
    from _results_helpers import load_checked

    from hiscli.diagnosis.results import DiagnosisResult

    res = load_checked(d / "summary.json", DiagnosisResult,
                       {"outcome": None, "remainder": None, "named_effects": None, "epsilon_before": None,
                        "epsilon_after": None, "config_out": None,
                        "candidates": ("name", "params", "epsilon", "delta_aicc")})
    assert res.outcome == "named" and res.config_out == str(d / "config_out.yaml")
    cfg_out = load_config(d / "config_out.yaml")
    k = cfg_out.effects.top_mount_compliance.stiffness
    assert k == pytest.approx(s["effects"]["top_mount_compliance"]["stiffness"])
    assert k == pytest.approx(6e6, rel=0.1)  # the hidden mount, recovered


@pytest.mark.slow
def test_truth_files_are_never_read(diagnosed):
    """The valve campaign's recordings sit beside their truth sidecars; its diagnosis opens none of them
    (and the guard does see a sidecar opened by each route)."""
    sidecars = sorted((RIG / "valve_nonlinearity").glob("*.truth.json"))
    assert len(sidecars) == len(recordings("valve_nonlinearity"))
    with truth_reads() as seen:
        sidecars[0].read_text()
        with open(sidecars[0]) as f, io.open(sidecars[0]) as g:  # noqa: UP020 - the io route
            f.read(), g.read()
    assert seen == [str(sidecars[0])] * 3
    diagnosed("valve_nonlinearity")
    assert diagnosed.truth_reads["valve_nonlinearity"] == []


@pytest.mark.slow
@pytest.mark.parametrize("campaign", ["nominal", *EFFECTS])
def test_outcomes_are_honest(diagnosed, campaign):
    """specs/effects.md: no `ambiguous` whose candidates leave the held-out gap open, no name whose drop
    leaves the held-out reduced χ² within the threshold (`_outcome_checks.assert_honest`)."""
    s, _ = diagnosed(campaign)
    assert_honest(s)
    assert all(not c["reasons"] or not c["accepted"] for c in s["candidates"])


@pytest.mark.slow
def test_one_sweep_is_never_a_confident_name(diagnosed):
    one = [p for p in recordings("top_mount_compliance") if p.name == "stepped-sine_mc4_ao_20bar.h5"]
    s, _ = diagnosed("top_mount_compliance", one, name="one-sweep")
    assert s["outcome"] in ("ambiguous", "none")
    assert s["named_effects"] == []
    assert s["recommendation"]
    assert_honest(s)


def test_amplitude_dependence_measures_a_known_change():
    from hiscli.diagnosis.data import DiagnosisData
    from hiscli.diagnosis.diagnostics import amplitude_dependence
    from hiscli.fitting.forced import FRFData

    f = np.arange(0.5, 20.01, 0.25)
    mag = np.column_stack([np.ones_like(f), 0.5 * np.ones_like(f), 2 * np.ones_like(f)])
    sig = 1e-3 * mag
    big = mag.copy()
    big[(f > 8) & (f <= 15), 0] *= 1.05  # the right wheel grows by 5 % in 8–15 Hz at the larger amplitude
    a = FRFData(f, mag, "anti-oppositional", 4, 2e6, sigma=sig, amplitude_m=1.3e-3)
    b = FRFData(f, big, "anti-oppositional", 4, 2e6, sigma=sig, amplitude_m=2.6e-3)
    t = amplitude_dependence(DiagnosisData([a, b], ["train", "train"])).set_index(["channel", "band"])
    assert t.loc[("wheel_right", "8-15 Hz"), "mean_change_pct"] == pytest.approx(100 * np.log(1.05), rel=1e-6)
    assert t.loc[("bounce", "8-15 Hz"), "chi2_per_point"] == 0.0
    assert t.loc[("wheel_right", "8-15 Hz"), "chi2_per_point"] > 100


@pytest.mark.slow
def test_free_decays_enter_the_likelihood_and_match_the_time_domain_rig(cfg):
    """The nominal rig's decays (time-domain simulation, k_v 2.665e9) sit within 3σ of the linear modes at
    the same k_v; 30 % off in k_v they do not, so the decays constrain the baseline's k_v."""
    from hiscli.analysis.decay import analyse_free_decay
    from hiscli.diagnosis.data import DiagnosisData, Evaluator, ModalTarget
    from hiscli.io.recording import read_recording

    targets = []
    for p in recordings("nominal"):
        if p.name.startswith("free-decay"):
            rec = read_recording(p)
            targets.append(ModalTarget.from_decay(rec, analyse_free_decay(rec, str(p))))
    ev = Evaluator(DiagnosisData([], [], modal=targets))
    r = ev.modal_residuals(cfg)
    assert r.size == ev.n_points("train") == 12  # 3 decays × bounce, roll × ω_n, ζ
    np.testing.assert_allclose(ev.residuals(cfg, "train"), r, rtol=0, atol=1e-9)  # warm-started Newton
    assert ev.n_points("test") == 0 and ev.residuals(cfg, "test").size == 0
    assert np.max(np.abs(r)) < 3.0
    off = ev.modal_residuals(with_effects(cfg, {}, 1.3 * 2.665e9))
    assert np.sum(off**2) > 10 * np.sum(r**2) + 100


@pytest.mark.slow
def test_diagnosis_tabulates_the_decays_against_the_model(diagnosed):
    import pandas as pd

    _, d = diagnosed("nominal")
    t = pd.read_csv(d / "free_decay_modes.csv")
    assert len(t) == 12 and set(t["mode"]) == {"bounce", "roll"}
    assert (t.z_before.abs() < 3).all()
    np.testing.assert_allclose(t.z_before, (t.baseline - t.measured) / t.sigma, rtol=1e-12)


def test_residual_map_tells_two_drive_amplitudes_apart():
    """Rows per setup, amplitude and channel; the map of a curve against itself is exactly zero."""
    from hiscli.diagnosis.data import DiagnosisData
    from hiscli.diagnosis.diagnostics import residual_map
    from hiscli.fitting.forced import FRFData

    f = np.arange(0.5, 20.01, 0.25)
    mag = np.column_stack([np.ones_like(f), 0.5 * np.ones_like(f), 2 * np.ones_like(f)])
    a = FRFData(f, mag, "anti-oppositional", 4, 2e6, sigma=1e-3 * mag, amplitude_m=1.3e-3)
    b = FRFData(f, 1.01 * mag, "anti-oppositional", 4, 2e6, sigma=1e-3 * mag, amplitude_m=2.6e-3)
    t = residual_map(DiagnosisData([a, b], ["train", "test"]), [a.as_transmissibility()] * 2)
    assert t.amplitude_mm.tolist() == [1.3] * 3 + [2.6] * 3
    bands = [c for c in t.columns if c.endswith("Hz")]
    assert (t[bands].iloc[:3].to_numpy() == 0).all()
    # the 1 % offset of b, against σ = 0.1 % (+ the floor ρ on 1.01|T|): r = 0.01/√(1e-6 + (1.01ρ)²)
    from hiscli.diagnosis.data import MODEL_FLOOR

    expect = (0.01 / np.hypot(1e-3, 1.01 * MODEL_FLOOR)) ** 2
    np.testing.assert_allclose(t[bands].iloc[3:].to_numpy(), expect, rtol=1e-9)


def test_nominal_held_out_chi2_is_the_noise(cfg):
    """The nominal campaign's sweeps against the rig's own config (its truth), σ as the diagnosis takes it
    (noise and floors): the held-out χ²/n (20 bar) within the 95 % interval of χ²_n/n (0.88); with the old
    uniform floor of 5e-4 it was 0.66, hiding weak effects under the practical threshold, and with κ = 3 %
    after the gas springs' mean volume was modelled 0.85.  The training sweeps at 25 bar, where the
    first-harmonic model is furthest off the rig, are near 1 too (0.85 and 1.01; 0.93 and 1.12 with the
    noise alone, 2.3 and 1.8 before the mean volume)."""
    from hiscli.diagnosis.data import DiagnosisData, Evaluator, describing_change, hold_out
    from hiscli.diagnosis.workflow import load_inputs
    from hiscli.distributions import chi2_isf

    frf, processed, *_ = load_inputs([p for p in recordings("nominal") if p.name.startswith("stepped")])
    split, _ = hold_out(frf)
    ev = Evaluator(DiagnosisData(frf, split, processed, describing=describing_change(cfg, frf)))
    r = ev.residuals(cfg, "test")
    n = r.size
    assert n == 2 * 74 * 3
    assert chi2_isf(0.975, n) / n < np.sum(r**2) / n < chi2_isf(0.025, n) / n
    at25 = [i for i, d in enumerate(frf) if round(d.mean_pressure_Pa) == 25e5]
    for i in at25:
        r = (ev.outputs(i, ev.curves(cfg, "all")[i]) - frf[i].outputs()) / ev.data.output_sigma(i)
        assert np.mean(r**2) < chi2_isf(0.025, r.size) / r.size + 0.2  # 0.85-1.01 (noise alone: 0.93-1.12)


def test_the_describing_floor_bounds_the_first_harmonic_models_error(cfg):
    """Reference: the noise-free virtual rig (nonlinear gas law in time) at 25 bar, where the describing
    functions matter most.  The model's error there is a small fraction of what the describing functions
    change (|T(A)| − |T(A → 0)|) over these steps: 0.4 % anti-oppositional, 5 % anti-synchronous (at its
    3.5 Hz peak), κ = DF_FLOOR = 2 % between them; the median step's change is over 50 times its error: the
    floor scales with the nonlinearity, not with |T|.  Before the gas springs' mean volume was modelled the
    anti-oppositional error was 8.7 %."""
    from hiscli.analysis.stepped_sine import process_stepped_sine
    from hiscli.diagnosis.data import DF_FLOOR, describing_change, solve_describing
    from hiscli.fitting.forced import FRFData
    from hiscli.rig.experiments import simulate_stepped_sine
    from hiscli.rig.settings import RigRun, SineSteps

    f = np.array([2.5, 3.5, 4.5, 7.0, 11.0])
    ratio = {}
    for arr in ("anti-oppositional", "anti-synchronous"):
        rec, _ = simulate_stepped_sine(cfg, 4, arr, 25e5, steps=SineSteps(frequencies_hz=f),
                                       run=RigRun(seed=1, fs=200.0, noise_std=0.0))
        rig = FRFData.from_stepped_sine(rec, process_stepped_sine(rec))
        change = describing_change(cfg, [rig])[0]
        model = halfcar_from_config(cfg, 4, arr, 25e5)
        err = solve_describing(model, rig.omega, rig.amplitude_m, 1e-9).transmissibility.magnitudes()
        err = err - rig.magnitude
        ratio[arr] = np.linalg.norm(err) / np.linalg.norm(change)
        assert np.median(np.abs(change) / np.abs(err)) > 50
    assert ratio["anti-oppositional"] < DF_FLOOR < ratio["anti-synchronous"] < 10 * DF_FLOOR, ratio
