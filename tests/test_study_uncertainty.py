"""`his predict --uncertainty`: draws from a fit's parameters, intervals on the modes, their coverage."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hiscli.errors import InputError
from hiscli.fitting.forced import FRFData, fit_theory2
from hiscli.fitting.params import with_params
from hiscli.model import halfcar_from_config
from hiscli.model.modes import MODE_NAMES
from hiscli.study.stack import ModelStack
from hiscli.study.tasks import fast_modes, fast_modes_many
from hiscli.study.uncertainty import parameters_from_summary, propagate
from hiscli.units import hz_to_rad

KV = 2.665e9
SETUP = (4, "anti-oppositional", 20e5)


def test_draws_follow_the_interval_and_the_covariance():
    p = parameters_from_summary({"command": "fit-forced", "theory2": {"k_v": KV, "k_v_ci95": [2.5e9, 2.8e9]}},
                                "s.json")
    x = p.draw(2000, seed=3)[:, 0]
    assert np.mean((x > 2.5e9) & (x < 2.8e9)) == pytest.approx(0.95, abs=0.01)  # LHS: nearly exact
    assert np.median(x) == pytest.approx(KV, rel=2e-3)  # centred on the fit
    assert np.mean(x < 2.5e9) == pytest.approx(0.025, abs=0.002)  # each tail its own σ
    rep = {"params": {"a": 1.0, "b": 2.0}, "stderr": {"a": 0.1, "b": 0.2},
           "correlation": [[1, -0.8], [-0.8, 1]]}
    q = parameters_from_summary({"command": "fit-free", "calibration": rep}, "f.json")
    y = q.draw(4000, seed=1)
    assert np.std(y, axis=0) == pytest.approx([0.1, 0.2], rel=0.05)
    assert np.corrcoef(y.T)[0, 1] == pytest.approx(-0.8, abs=0.03)
    with pytest.raises(InputError, match="predict"):
        parameters_from_summary({"command": "predict"}, "p.json")


def _synthetic_fit(cfg, rng, f_hz, truth, sigma):
    data = FRFData(frequency_hz=f_hz, magnitude=truth + rng.normal(0.0, sigma, truth.shape),
                   arrangement=SETUP[1], mass_config=SETUP[0], mean_pressure_Pa=SETUP[2], synthetic=True)
    return fit_theory2(cfg, [data], KV)


@pytest.mark.slow
def test_roll_interval_covers_the_truth_at_95_percent(cfg):
    """Synthetic sweeps (the model at k_v = 2.665e9 plus white noise σ = 0.03 on every |T|) fitted by
    Theory 2 many times: the propagated 95 % interval of roll ω_n holds the true ω_n in 95 % of the fits
    (within the binomial margin), and its half-width matches the scatter of the fitted ω_n."""
    f_hz = np.linspace(0.5, 6.0, 23)
    model = halfcar_from_config(with_params(cfg, {"k_v_cyl": KV}), *SETUP)
    truth = model.transmissibility(hz_to_rad(f_hz)).magnitudes()
    true_roll = model.modes()["roll"].omega_n
    rng = np.random.default_rng(20261215)
    n_fits, covered, centres, halves = 80, 0, [], []
    for i in range(n_fits):
        fit = _synthetic_fit(cfg, rng, f_hz, truth, 0.03)
        summary = {"command": "fit-forced", "theory2": {"k_v": fit.k_v, "k_v_ci95": list(fit.ci)}}
        # 100 draws: the 2.5 and 97.5 % quantiles of 40 scatter enough to lose coverage (69 of 80)
        unc = propagate(cfg, *SETUP, parameters_from_summary(summary, f"fit {i}"), draws=100, seed=i)
        med, lo, hi = unc.interval("roll", "omega_n_rad_s")
        covered += lo <= true_roll <= hi
        centres.append(med)
        halves.append((hi - lo) / 2)
    # binomial: P(X ≤ 69 | n = 80, p = 0.95) ≈ 1e-3
    assert covered >= 70, covered
    assert np.mean(halves) / (1.96 * np.std(centres, ddof=1)) == pytest.approx(1.0, abs=0.3)


@pytest.mark.slow
def test_predict_uncertainty_writes_intervals_and_bands(run_his, tmp_path, config_path):
    fit = tmp_path / "fit.json"
    fit.write_text(json.dumps({"command": "fit-forced", "theory2": {"k_v": KV, "k_v_ci95": [2.6e9, 2.73e9]}}))
    out = tmp_path / "p"
    code, stdout, err = run_his("predict", config_path, "--mass-config", "4", "--pressure", "20 bar",
                                "--points", "101", "--uncertainty", fit, "--draws", "100", "--out", out)
    assert code == 0, err
    s = json.loads((out / "summary.json").read_text())
    u = s["uncertainty"][0]
    roll = next(m for m in u["modes"] if m["name"] == "roll")["omega_n_rad_s"]
    assert roll["lo95"] < roll["median"] < roll["hi95"]
    # the interval's ends are the modes at (about) the interval's ends of k_v: ω_n is monotone in k_v
    cfg = _cfg(config_path)
    ends = sorted(halfcar_from_config(with_params(cfg, {"k_v_cyl": k}), *SETUP).modes()["roll"].omega_n
                  for k in (2.6e9, 2.73e9))
    width = ends[1] - ends[0]
    assert width > 0
    assert [roll["lo95"], roll["hi95"]] == pytest.approx(ends, abs=0.15 * width)
    assert "95 %" in stdout and "roll" in stdout
    assert (out / "uncertainty.csv").stat().st_size > 0
    code, _, err = run_his("predict", config_path, "--uncertainty", out / "summary.json",
                           "--out", tmp_path / "q")
    assert code == 2 and "fit-forced or fit-free" in err


def _cfg(path):
    from hiscli.config import load_config

    return load_config(path)


# --- the stacked draws (hiscli.study.stack) against each draw's own model ----------------------------------
KV_ONLY = {"command": "fit-forced", "theory2": {"k_v": KV, "k_v_ci95": [2.5e9, 2.8e9]}}
# a calibration of valves, gas volume and sprung mass, correlated: every kind of quantity a stack varies
CALIBRATION = {"command": "fit-free", "calibration": {
    "params": {"k_v_cyl": KV, "k_v_acc": 3e8, "accumulator.gas_volume": 2.41e-4,
               "mass_configs.4.sprung_mass": 599.6},
    "stderr": {"k_v_cyl": 2e8, "k_v_acc": 5e7, "accumulator.gas_volume": 2e-5,
               "mass_configs.4.sprung_mass": 20.0},
    "correlation": [[1, 0.5, -0.3, 0], [0.5, 1, 0, 0.2], [-0.3, 0, 1, 0], [0, 0.2, 0, 1]]}}


def _models(cfg, params, n, seed):
    return [halfcar_from_config(with_params(cfg, dict(zip(params.names, map(float, x), strict=True))), *SETUP)
            for x in params.draw(n, seed)]


@pytest.mark.parametrize("summary", [KV_ONLY, CALIBRATION], ids=["k_v", "calibration"])
def test_stacked_draws_have_each_draws_own_modes_and_transmissibilities(cfg, summary):
    """One evaluation for all draws gives each draw what its own model gives: the modes of `fast_modes`
    (same iterations: to rounding) and of the full search `model.modes()` (another algorithm, 1e-9)."""
    params = parameters_from_summary(summary, "s.json")
    ref = halfcar_from_config(with_params(cfg, params.values), *SETUP).modes()
    models = _models(cfg, params, 6, seed=2)
    stack = ModelStack.of(models)
    assert stack is not None
    if "calibration" in summary:  # the masses and the accumulator vary along the stacked axis
        assert stack.M.ndim == 3 and set(stack.accumulator) == {"gas_volume", "valve_loss"}
    for many, model in zip(fast_modes_many(stack, ref), models, strict=True):
        alone, full = fast_modes(model, ref), model.modes()
        assert many is not None and [m.name for m in many.modes] == list(MODE_NAMES)
        for m in many.modes:
            for other, rel in ((alone, 1e-12), (full, 1e-9)):
                assert m.omega_n == pytest.approx(other[m.name].omega_n, rel=rel)
                assert m.zeta == pytest.approx(other[m.name].zeta, rel=rel)
    omega = hz_to_rad(np.linspace(0.1, 20.0, 300))
    alone = np.array([m.transmissibility(omega).magnitudes() for m in models])
    assert stack.magnitudes(omega, np.arange(6)) == pytest.approx(alone, rel=1e-12)


def _per_draw(cfg, params, draws, seed, omega):
    """What `propagate` stacks, draw by draw: each draw's own model, `fast_modes`, else the full search."""
    ref = halfcar_from_config(with_params(cfg, params.values), *SETUP).modes()
    rows, mags, failed = [], [], 0
    for x in params.draw(draws, seed):
        try:
            values = dict(zip(params.names, map(float, x), strict=True))
            model = halfcar_from_config(with_params(cfg, values), *SETUP)
            modes = fast_modes(model, ref) or model.modes()
        except (InputError, ValueError):
            failed += 1
            continue
        rows.append([*x, *[v for m in modes.modes for v in (m.omega_n, m.frequency_hz, m.zeta)]])
        mags.append(model.transmissibility(omega).magnitudes())
    return np.array(rows), np.percentile(np.array(mags), [2.5, 97.5], axis=0), failed


@pytest.mark.parametrize("summary", [
    CALIBRATION,
    # k_v,cyl ± 60 %: some draws are negative, which the validator refuses (failed draws)
    {"command": "fit-free", "theory1": {"k_v_cyl": 1e9, "stderr": {"k_v_cyl": 6e8}}},
    # the bore changes the chamber areas: no stack, every draw alone
    {"command": "fit-free", "calibration": {"params": {"k_v_cyl": KV, "cylinder.bore": 0.0301},
                                            "stderr": {"k_v_cyl": 1e8, "cylinder.bore": 3e-4}}},
], ids=["calibration", "failed-draws", "unstacked"])
def test_propagate_gives_the_per_draw_answers(cfg, summary):
    """`propagate` (stacked draws where they stack) against its draws taken one by one: the same draws,
    failures, modes and |T| band."""
    params = parameters_from_summary(summary, "s.json")
    stacks = ModelStack.of(_models(cfg, params, 3, seed=0)) is not None
    assert stacks == ("cylinder.bore" not in params.names)
    omega, n = hz_to_rad(np.linspace(0.1, 20.0, 100)), 60 if stacks else 30
    unc = propagate(cfg, *SETUP, params, draws=n, seed=5, omega=omega)
    rows, band, failed = _per_draw(cfg, params, n, 5, omega)
    assert unc.failed == failed and len(unc.samples) == len(rows) == n - failed
    if "theory1" in summary:
        assert failed > 0
    qs = ("omega_n_rad_s", "frequency_Hz", "zeta")
    cols = [*params.names, *[f"{m}_{q}" for m in MODE_NAMES for q in qs]]
    assert list(unc.samples.columns) == cols
    assert unc.samples.to_numpy(float) == pytest.approx(rows, rel=1e-9)
    assert unc.band == pytest.approx(band, rel=1e-9)
