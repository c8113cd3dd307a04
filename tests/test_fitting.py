"""Theory 1, calibration and Theory 2 against the paper and against known truths."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hiscli.fitting.forced import FRFData, epsilon, fit_theory2
from hiscli.fitting.modal import ModalData, fit_modal, theory1
from hiscli.fitting.params import Param, get_param, with_params
from hiscli.io.csvdata import read_modal_csv
from hiscli.model import halfcar_from_config


@pytest.fixture(scope="module")
def paper(paper_csv):
    t = read_modal_csv(paper_csv)
    return ModalData(t.data, t.meta["arrangement"], float(t.meta["mean_pressure_Pa"]), t.source)


def test_epsilon_is_eq8_by_hand():
    model = np.array([[1.0, 0.5, 2.0], [0.2, 0.1, 1.0]])
    meas = np.array([[0.9, 0.5, 2.5], [0.4, 0.0, 1.0]])
    # (1/n) Σ_i [Δwr² + Δv² + Δθ²], n = 2
    by_hand = ((0.1**2 + 0 + 0.5**2) + (0.2**2 + 0.1**2 + 0)) / 2
    assert epsilon(model, meas) == pytest.approx(by_hand, rel=1e-12)


@pytest.mark.slow
def test_theory1_on_the_paper_table(cfg, paper):
    r = theory1(cfg, paper)
    assert r.joint.report.params["k_v_cyl"] == pytest.approx(2.665e9, rel=0.05)
    assert r.joint.report.params["k_v_acc"] < 0.01 * 2.665e9
    for fit in r.per_config.values():
        assert fit.report.params["k_v_cyl"] == pytest.approx(2.665e9, rel=0.05)
    t3 = r.table3()
    assert list(t3.mass_config) == [1, 2, 3]
    np.testing.assert_allclose(t3.roll_zeta_fitted_pct, [17.5, 19.7, 25.2], atol=0.1)


@pytest.mark.slow
def test_calibration_recovers_bore_and_gas_volume_from_table3(cfg, paper):
    start = [Param("cylinder.bore", 0.027, 0.01, 0.06), Param("accumulator.gas_volume", 200e-6, 1e-6, 320e-6)]
    fit = fit_modal(cfg, paper, start)
    assert fit.report.params["cylinder.bore"] == pytest.approx(0.0301, rel=0.03)
    assert fit.report.params["accumulator.gas_volume"] == pytest.approx(241e-6, rel=0.03)
    assert np.all(np.isfinite(fit.report.stderr)) and np.all(fit.report.stderr > 0)


@pytest.mark.slow
def test_theory1_recovers_a_known_truth_and_flags_the_bound(cfg):
    """Modal 'data' from the model at k_v,cyl = 3.1e9, k_v,acc = 4e8 are fitted back; with k_v,acc = 0
    in the truth the fit pins it at its lower bound and says so."""
    for kacc in (4e8, 0.0):
        truth = with_params(cfg, {"k_v_cyl": 3.1e9, "k_v_acc": kacc})
        rows = []
        for mc in (1, 2, 3):
            m = halfcar_from_config(truth, mc).modes()
            for name in ("bounce", "roll"):
                rows.append({"mass_config": mc, "mode": name, "omega_n_rad_s": m[name].omega_n,
                             "zeta": m[name].zeta, "omega_n_std": 0.01, "zeta_std": 0.002})
        data = ModalData(pd.DataFrame(rows), "anti-oppositional", 1e6)
        r = theory1(cfg, data)
        p = r.joint.report.params
        assert p["k_v_cyl"] == pytest.approx(3.1e9, rel=1e-3)
        if kacc:
            assert p["k_v_acc"] == pytest.approx(kacc, rel=1e-2)
            assert "k_v_acc" not in r.joint.report.at_bound()
        else:
            assert p["k_v_acc"] < 1e6
            assert "k_v_acc" in r.joint.report.at_bound()
            assert any("bound" in w for w in r.joint.report.warnings)


def test_theory2_recovers_kv_from_noisy_model_transmissibilities(cfg):
    rng = np.random.default_rng(3)
    f = np.arange(0.5, 20.01, 0.25)
    truth = with_params(cfg, {"k_v_cyl": 2.93e9})
    sets = []
    for arr in ("anti-oppositional", "anti-synchronous"):
        mag = halfcar_from_config(truth, 4, arr, 20e5).transmissibility(2 * np.pi * f).magnitudes()
        sig = np.full_like(mag, 0.004)
        sets.append(FRFData(f, mag + sig * rng.standard_normal(mag.shape), arr, 4, 20e5, sigma=sig))
    for d in sets:
        r = fit_theory2(cfg, [d])
        assert r.k_v == pytest.approx(2.93e9, rel=0.01)
        assert r.ci[0] < r.k_v < r.ci[1]
        # at the optimum ε is at the noise level; Theory 1's k_v leaves it far larger
        assert r.epsilon == pytest.approx(r.noise_epsilon, rel=0.35)
        assert r.epsilon_theory1 > 5 * r.epsilon
    joint = fit_theory2(cfg, sets)
    assert joint.k_v == pytest.approx(2.93e9, rel=0.01)
    assert get_param(cfg, "k_v_cyl") == 2.665e9  # the config itself is untouched


@pytest.mark.slow
def test_theory1_steps_back_from_a_trial_without_bounce_and_refuses_such_a_start(cfg, monkeypatch):
    """Past critical damping a mode's poles turn real and the solver finds no underdamped bounce.  A trial
    step there (here: the first trial, its bounce taken away) is stepped back from, not a crash, and the
    fit still lands on the truth (k_v,cyl = 3.1e9); a start without bounce is refused, naming it."""
    import hiscli.fitting.modal as modal
    from hiscli.errors import InputError

    truth = with_params(cfg, {"k_v_cyl": 3.1e9, "k_v_acc": 0.0})
    rows = []
    for mc in (1, 2, 3):
        m = halfcar_from_config(truth, mc).modes()
        rows += [{"mass_config": mc, "mode": name, "omega_n_rad_s": m[name].omega_n, "zeta": m[name].zeta,
                  "omega_n_std": 0.01, "zeta_std": 0.002} for name in ("bounce", "roll")]
    data = ModalData(pd.DataFrame(rows), "anti-oppositional", 1e6, "truth.csv")
    solve, calls, trials = modal.ModalModel.modes, [], []

    def losing_bounce(at):
        def modes(self, values):
            out = solve(self, values)
            calls.append(values)
            if len(calls) in at:
                for res in out.values():
                    res.modes = [x for x in res.modes if x.name != "bounce"]
            return out
        return modes

    real = modal.modal_residuals
    monkeypatch.setattr(modal, "modal_residuals", lambda *a: trials.append(real(*a)) or trials[-1])
    monkeypatch.setattr(modal.ModalModel, "modes", losing_bounce(at={4}))  # start, 2 Jacobian probes, trial
    params = [Param("k_v_cyl", 2.665e9, 0.0, 1e13, scale=1e9), Param("k_v_acc", 0.0, 0.0, 1e13, scale=1e9)]
    fit = fit_modal(cfg, data, params, targets=("zeta",))
    assert np.isnan(trials[3]).sum() == 3 and np.isfinite(trials[3]).sum() == 3  # bounce ζ of 3 configs
    assert fit.report.params["k_v_cyl"] == pytest.approx(3.1e9, rel=1e-3)
    calls.clear()
    monkeypatch.setattr(modal.ModalModel, "modes", losing_bounce(at={1}))
    with pytest.raises(InputError, match="truth.csv.*no underdamped bounce mode for mass config 1"):
        fit_modal(cfg, data, params, targets=("zeta",))


@pytest.mark.slow
def test_theory1_with_k_v_acc_on_its_bound_finds_the_one_dimensional_minimum(cfg):
    """Mass config 3 alone, the modes fit-free found in a simulated decay (the walkthrough's, seed 3): no
    k_v,acc ≥ 0 helps, so it sits at 0 and k_v,cyl must be the minimum of χ²(k_v,cyl, 0), found here a
    second way, by a bounded scalar search.  (Started on its bound, k_v,acc needs a Jacobian step floored
    in the scaled variables: scipy's relative step is ~1e-16 there, and the fit stalled at 2.675e9.)"""
    from scipy.optimize import minimize_scalar

    from hiscli.fitting.modal import ModalModel, modal_residuals

    rows = [{"mass_config": 3, "mode": "bounce", "omega_n_rad_s": 7.828983, "zeta": 0.4112493,
             "omega_n_std": 0.02479291, "zeta_std": 0.003099189},
            {"mass_config": 3, "mode": "roll", "omega_n_rad_s": 18.92998, "zeta": 0.2523202,
             "omega_n_std": 0.01420696, "zeta_std": 0.0006938599}]
    data = ModalData(pd.DataFrame(rows), "anti-oppositional", 1e6)
    fit = fit_modal(cfg, data, [Param("k_v_cyl", 2.665e9, 0.0, 1e13, scale=1e9),
                                Param("k_v_acc", 0.0, 0.0, 1e13, scale=1e9)], targets=("zeta",))
    mm = ModalModel(cfg, data)
    scan = minimize_scalar(lambda kv: float(np.sum(modal_residuals(
        data, mm.modes({"k_v_cyl": kv * 1e9, "k_v_acc": 0.0}), ("zeta",)) ** 2)),
        bounds=(2.6, 2.8), method="bounded", options={"xatol": 1e-7})
    assert "k_v_acc" in fit.report.at_bound()
    assert fit.report.params["k_v_cyl"] == pytest.approx(scan.x * 1e9, rel=1e-5)
    assert fit.report.chi2 <= scan.fun * (1 + 1e-6)
