"""Coverage of the 95 % intervals: many synthetic fits, each interval must hold the truth in 95 % of them.

For N fits the count of intervals that cover the truth is Binomial(N, 0.95) when the intervals are honest;
the test accepts the exact 99 % acceptance region of that binomial (scipy.stats.binom).  N is chosen so
that the issue's failure (Theory 2 covering the true k_v in 7 of 20 seeds, 35 %) falls outside the
region with certainty, and a milder under-coverage with probability > 0.98: 85 % for N = 200 (Theory 1),
90 % for N = 1000 (Theory 2), 80 % for N = 100 (decays) (asserted in `test_the_test_has_power`).

- Theory 1 (modal data, k_v,cyl of the joint fit) and Theory 2 (Eq. 8 on transmissibilities, k_v): the
  data are the frequency-domain model's own ζ and |T| at a known k_v, plus noise, additive (one σ) or
  proportional (σ ∝ the value), with and without σ columns.  This tests the statistics, not the physics,
  so the model is sampled once on a grid and interpolated to keep hundreds of fits fast: |T| cubic in
  ln k_v (its error against the model is asserted < 1e-4 of the noise), the modes bicubic in
  (k_v,cyl, k_v,acc) (the interpolant is then the truth the data are drawn from and fitted with).
- The decay fits (ω_n and ζ of bounce and roll): two damped sinusoids, analytic, after a half-sine
  bump, white noise of one level (additive) or of a level that follows the decay's envelope
  (proportional, with a floor of 0.2 % of the peak), fitted by `fit_event` itself.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from scipy.interpolate import CubicSpline, RectBivariateSpline
from scipy.stats import binom

from hiscli.analysis.decay import fit_event
from hiscli.fitting import forced, modal
from hiscli.fitting.forced import FRFData, FRFModel, fit_theory2
from hiscli.fitting.modal import MODES, ModalData, fit_modal
from hiscli.fitting.params import Param, with_params
from hiscli.model import halfcar_from_config

P, LEVEL = 0.95, 0.99
N_FIT = 200  # Theory 1 (fast: interpolated model)
N_T2 = 700  # Theory 2 (one data set, one parameter; test_the_test_has_power holds its power)
N_DECAY = 100  # decays (each a full fit_event)


def region(n: int) -> tuple[int, int]:
    """The exact two-sided 99 % acceptance region of Binomial(n, 0.95): P(X < lo), P(X > hi) ≤ 0.5 %."""
    a = (1 - LEVEL) / 2
    return int(binom.ppf(a, n, P)), int(binom.isf(a, n, P))


def assert_covers(hits: int, n: int, what: str) -> None:
    lo, hi = region(n)
    assert lo <= hits <= hi, f"{what}: {hits}/{n} intervals hold the truth, need {lo}–{hi} (95 % ± binomial)"


def test_the_test_has_power():
    for n, mild in ((N_FIT, 0.85), (N_T2, 0.90), (N_DECAY, 0.80)):
        lo, hi = region(n)
        assert binom.cdf(hi, n, P) - binom.cdf(lo - 1, n, P) >= LEVEL
        for bad, power in ((0.35, 1 - 1e-9), (mild, 0.98)):  # the 7/20, and a milder failure
            assert 1 - (binom.cdf(hi, n, bad) - binom.cdf(lo - 1, n, bad)) > power, (n, bad)


# ----------------------------------------------------------------------------------------- Theory 1
KV1, KACC1 = 3.1e9, 4e8


@pytest.fixture(scope="module")
def modal_surrogate(cfg):
    """ζ and ω_n of bounce and roll, mass configs 1–3, on a (k_v,cyl, k_v,acc) grid; bicubic splines."""
    kc = np.linspace(1.5e9, 5.0e9, 6)
    ka = np.linspace(0.0, 1.0e9, 5)  # beyond, heavy accumulator damping overdamps roll: no smooth branch
    vals = {}
    for mc in (1, 2, 3):
        grid = {(m, q): np.empty((kc.size, ka.size)) for m in MODES for q in ("omega_n", "zeta")}
        for i, c in enumerate(kc):
            for j, a in enumerate(ka):
                res = halfcar_from_config(with_params(cfg, {"k_v_cyl": c, "k_v_acc": a}), mc).modes()
                for m in MODES:
                    grid[(m, "omega_n")][i, j] = res[m].omega_n
                    grid[(m, "zeta")][i, j] = res[m].zeta
        vals[mc] = {k: RectBivariateSpline(kc, ka, v, kx=3, ky=3) for k, v in grid.items()}

    def modes(self, values):
        c = values.get("k_v_cyl", KV1)
        a = values.get("k_v_acc", 0.0)
        return {mc: {m: SimpleNamespace(omega_n=float(vals[mc][(m, "omega_n")](c, a)[0, 0]),
                                        zeta=float(vals[mc][(m, "zeta")](c, a)[0, 0])) for m in MODES}
                for mc in self.data.mass_configs()}

    return modes


@pytest.mark.parametrize("noise", ["additive", "proportional"])
@pytest.mark.parametrize("stds", [False, True], ids=["no-stds", "stds"])
@pytest.mark.slow
def test_theory1_coverage(cfg, modal_surrogate, monkeypatch, noise, stds):
    monkeypatch.setattr(modal.ModalModel, "modes", modal_surrogate)
    truth = modal_surrogate(SimpleNamespace(data=SimpleNamespace(mass_configs=lambda: [1, 2, 3])),
                            {"k_v_cyl": KV1, "k_v_acc": KACC1})
    base = pd.DataFrame([{"mass_config": mc, "mode": m, "omega_n_rad_s": truth[mc][m].omega_n,
                          "zeta": truth[mc][m].zeta} for mc in (1, 2, 3) for m in MODES])
    sig = np.full(len(base), 0.01) if noise == "additive" else 0.03 * base.zeta.to_numpy()
    rng = np.random.default_rng(np.random.SeedSequence([16, 1, int(stds), noise == "additive"]))
    hits = 0
    for _ in range(N_FIT):
        d = base.copy()
        d["zeta"] = d.zeta + sig * rng.standard_normal(len(d))
        if stds:
            d["omega_n_std"], d["zeta_std"] = 0.01, sig
        fit = fit_modal(cfg, ModalData(d, "anti-oppositional", 1e6),
                        [Param("k_v_cyl", 2.665e9, 0.0, 1e13, scale=1e9),
                         Param("k_v_acc", 0.0, 0.0, 1e13, scale=1e9)], targets=("zeta",))
        lo, hi = fit.report.ci95()["k_v_cyl"]
        hits += lo <= KV1 <= hi
    want = "sigma from data" if stds else "residual scale"
    assert fit.report.interval_method.startswith(want)
    assert_covers(hits, N_FIT, f"Theory 1 k_v,cyl, {noise} noise, {'with' if stds else 'without'} stds")


# ----------------------------------------------------------------------------------------- Theory 2
KV2 = 2.665e9
FREQ = np.arange(0.5, 20.01, 0.5)


@pytest.fixture(scope="module")
def frf_surrogate(cfg):
    """|T| (n, 3) at FREQ for mass config 4, 20 bar, anti-oppositional, as a cubic spline in ln k_v."""
    d0 = FRFData(frequency_hz=FREQ, magnitude=np.zeros((FREQ.size, 3)), arrangement="anti-oppositional",
                 mass_config=4, mean_pressure_Pa=20e5)
    lnk = np.linspace(np.log(KV2 / 40), np.log(KV2 * 40), 90)
    real = FRFModel(cfg, d0)
    mags = np.array([real.magnitudes({"k_v_cyl": float(np.exp(x))}) for x in lnk])
    spline = CubicSpline(lnk, mags, axis=0)
    mid = np.log(KV2 * 1.37)  # the interpolation error against the model itself, off the grid
    err = np.max(np.abs(spline(mid) - real.magnitudes({"k_v_cyl": float(np.exp(mid))})))
    assert err < 1e-4 * 0.02 * np.max(mags[:, :, :].mean(axis=0))
    return lambda self, values: spline(np.log(values["k_v_cyl"]))


def surrogate_transmissibility(mags):
    """FRFModel.transmissibility (what Eq. 8 and the interval read, through `outputs`) from the |T|
    surrogate: an FRF of magnitudes only, on FREQ."""
    return lambda self, values: FRFData(frequency_hz=FREQ, magnitude=mags(self, values),
                                        arrangement="anti-oppositional", mass_config=4, mean_pressure_Pa=20e5)


@pytest.mark.parametrize("noise,sigma_cols", [("additive", False), ("proportional", False),
                                              ("proportional", True)])
@pytest.mark.slow
def test_theory2_coverage(cfg, frf_surrogate, monkeypatch, noise, sigma_cols):
    monkeypatch.setattr(forced.FRFModel, "transmissibility", surrogate_transmissibility(frf_surrogate))
    true = frf_surrogate(None, {"k_v_cyl": KV2})
    sig = (np.full_like(true, 0.01 * true.max()) if noise == "additive" else 0.02 * true)
    rng = np.random.default_rng(np.random.SeedSequence([16, 2, int(sigma_cols), noise == "additive"]))
    hits = 0
    for _ in range(N_T2):
        mag = true + sig * rng.standard_normal(true.shape)
        d = FRFData(frequency_hz=FREQ, magnitude=mag, arrangement="anti-oppositional", mass_config=4,
                    mean_pressure_Pa=20e5, sigma=sig if sigma_cols else None)
        fit = fit_theory2(cfg, [d], KV2)
        hits += fit.ci[0] <= KV2 <= fit.ci[1]
    assert isinstance(fit.curves["theory2"][0], FRFData)  # fitted with the surrogate, not the model
    assert fit.interval_method.startswith("sigma from data" if sigma_cols else "sigma from residuals")
    assert fit.noise_source == ("sigma columns" if sigma_cols else "estimated from residuals")
    assert_covers(hits, N_T2, f"Theory 2 k_v, {noise} noise, {'with' if sigma_cols else 'no'} σ columns")


# ------------------------------------------------------------------------------------------- decays
FS = 200.0
DECAY_MODES = {"bounce": (7.85, 0.409), "roll": (12.45, 0.175)}  # the paper's Table 3, mass config 1


def decay_event(rng, noise: str, rel: float = 0.02) -> np.ndarray:
    """sprung_left/right: 0.5 s pre-trigger, a 0.1 s half-sine bump, then 4 s of bounce + roll decay."""
    pre, tau, dur = 0.5, 0.1, 4.0
    n = int(round((pre + tau + dur) * FS))
    t = np.arange(n) / FS
    i0 = int(round((pre + tau) * FS))
    tt = t[i0:] - t[i0]
    y, env = np.zeros((n, 2)), np.zeros((n, 2))
    shapes = {"bounce": ((1.0, 0.5), (1.0, 0.5)), "roll": ((0.15, 1.3), (-0.15, -1.3))}
    for name, (wn, z) in DECAY_MODES.items():
        wd, e = wn * np.sqrt(1 - z * z), np.exp(-z * wn * tt)
        for ch, (a, b) in enumerate(shapes[name]):
            y[i0:, ch] += e * (a * np.cos(wd * tt) + b * np.sin(wd * tt))
            env[i0:, ch] += e * np.hypot(a, b)
    i_on = int(round(pre * FS))
    u = (np.arange(i_on, i0) - i_on) / (i0 - i_on)
    peak = np.max(np.abs(y[i0:]), axis=0)
    y[i_on:i0] = np.outer(u, y[i0]) + np.outer(np.sin(np.pi * u), 1.5 * peak)
    env[i_on:i0] = peak
    sig = rel * peak * np.ones((n, 2)) if noise == "additive" else rel * env + 0.002 * peak
    return y + rng.normal(size=y.shape) * sig


@pytest.mark.slow
@pytest.mark.parametrize("noise", ["additive", "proportional"])
def test_decay_coverage(noise):
    rng = np.random.default_rng(np.random.SeedSequence([16, 3, noise == "additive"]))
    hits = {(m, q): 0 for m in DECAY_MODES for q in ("omega_n", "zeta")}
    for _ in range(N_DECAY):
        fit = fit_event(decay_event(rng, noise), FS, ["sprung_left", "sprung_right"], 0.5, where="synthetic")
        for m, (wn, z) in DECAY_MODES.items():
            got = fit.modes[m]
            hits[(m, "omega_n")] += abs(got["omega_n"] - wn) <= 1.959964 * got["omega_n_se"]
            hits[(m, "zeta")] += abs(got["zeta"] - z) <= 1.959964 * got["zeta_se"]
    for (m, q), h in hits.items():
        assert_covers(h, N_DECAY, f"decay {m} {q}, {noise} noise")


@pytest.mark.slow
def test_fit_forced_says_how_it_got_the_interval(run_his, cfg, config_path, tmp_path):
    """A transmissibility CSV with 2 % proportional noise and no σ columns (the issue's case): the summary
    and Table 4 name the method, the noise column is a number with its source, the profile caveat shows."""
    import json

    d = FRFData(frequency_hz=FREQ, magnitude=np.zeros((FREQ.size, 3)), arrangement="anti-oppositional",
                mass_config=4, mean_pressure_Pa=20e5, synthetic=True, source="prop.csv")
    true = FRFModel(cfg, d).magnitudes({"k_v_cyl": KV2})
    d.magnitude = true * (1 + 0.02 * np.random.default_rng(7).standard_normal(true.shape))
    d.to_csv(tmp_path / "prop.csv")
    code, out, err = run_his("fit-forced", config_path, tmp_path / "prop.csv", "--no-figures",
                             "--out", tmp_path / "o")
    assert code == 0, err
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert s["theory2"]["interval_method"].startswith("sigma from residuals")
    assert s["theory2"]["noise_source"] == "estimated from residuals"
    assert np.isfinite(s["theory2"]["epsilon_noise"]) and "optimistic" in s["theory2"]["profile_note"]
    lo, hi = s["theory2"]["k_v_ci95"]
    plo, phi = s["theory2"]["k_v_profile_ci95"]
    assert hi / lo > phi / plo  # the honest interval is the wider
    t4 = pd.read_csv(tmp_path / "o" / "table4.csv")
    assert t4.noise_source.tolist() == ["estimated from residuals"] and t4.noise_epsilon_e2.notna().all()
    assert t4.interval_method.str.startswith("sigma from residuals").all() and (t4.verdict == "ok").all()
    assert "k_v interval from sigma from residuals" in out and "optimistic" in out
