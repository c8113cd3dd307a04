"""Stepped-sine processing (analysis.stepped_sine): harmonic fits at a known frequency, transmissibilities."""

from __future__ import annotations

import numpy as np
import pytest

from hiscli.analysis.stepped_sine import harmonic_fit, process_stepped_sine
from hiscli.errors import InputError
from hiscli.io.types import Recording, Step

FS = 500.0
OFF = 0.62
TWO_PI = 2.0 * np.pi


def tone(t: np.ndarray, f_hz: float, parts: dict[int, tuple[float, float]]) -> np.ndarray:
    """Σ_k A_k cos(k·2πf·t + φ_k) for parts {k: (A_k, φ_k)}."""
    return sum(a * np.cos(k * TWO_PI * f_hz * t + ph) for k, (a, ph) in parts.items())


# ------------------------------------------------------------------------------------------ harmonic_fit
def test_exact_harmonics_non_integer_cycles():
    f = 3.7
    n = int(round(7.37 * FS / f))  # 7.37 cycles, not a whole number
    t = np.arange(n) / FS
    assert abs(n * f / FS - 7.37) < 0.01
    parts = {1: (2.0, 0.7), 2: (0.3, -1.2), 3: (0.15, 2.5)}
    x = 0.4 + 0.25 * t + tone(t, f, parts)
    hf = harmonic_fit(x, FS, f, n_harmonics=5)
    for k, (a, ph) in parts.items():
        X = hf.X[k - 1]
        assert abs(abs(X) / a - 1) < 1e-8
        assert abs(np.angle(X * np.exp(-1j * ph))) < 1e-8
    assert abs(hf.X[3]) < 1e-9 and abs(hf.X[4]) < 1e-9
    assert abs(hf.offset - 0.4) < 1e-9 and abs(hf.drift - 0.25) < 1e-9
    assert hf.thd == pytest.approx(np.hypot(0.3, 0.15) / 2.0, abs=1e-9)
    assert hf.thd_even == pytest.approx(0.3 / 2.0, abs=1e-9)
    assert hf.thd_odd == pytest.approx(0.15 / 2.0, abs=1e-9)
    assert hf.omega == pytest.approx(TWO_PI * f)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_noisy_harmonics_to_spec(seed):
    """Fundamental ±2nd/3rd harmonics, offset, drift, non-integer cycles, 1 % noise: amplitude and phase to
    0.1 % (phase 0.001 rad), THD to 0.1 percentage points."""
    rng = np.random.default_rng(seed)
    f = 2.35
    n = int(round(10.0 * FS))  # 23.5 cycles
    t = np.arange(n) / FS
    parts = {1: (1.5, -0.4), 2: (0.12, 0.9), 3: (0.09, -2.0)}
    x = -0.2 + 0.03 * t + tone(t, f, parts) + rng.normal(0.0, 0.015, n)
    hf = harmonic_fit(x, FS, f)
    X1 = hf.X[0]
    assert abs(abs(X1) / 1.5 - 1) < 1e-3
    assert abs(np.angle(X1 * np.exp(0.4j))) < 1e-3
    assert abs(hf.thd - np.hypot(0.12, 0.09) / 1.5) < 1e-3
    assert abs(hf.thd_even - 0.12 / 1.5) < 1e-3
    assert abs(hf.thd_odd - 0.09 / 1.5) < 1e-3
    assert hf.noise_std == pytest.approx(0.015, rel=0.05)
    assert hf.amplitude_se == pytest.approx(0.015 * np.sqrt(2.0 / n), rel=0.05)


def test_odd_and_even_thd_separated():
    f = 4.1
    t = np.arange(4000) / FS
    even = harmonic_fit(tone(t, f, {1: (1.0, 0.0), 2: (0.2, 0.3), 4: (0.1, 1.0)}), FS, f)
    odd = harmonic_fit(tone(t, f, {1: (1.0, 0.0), 3: (0.2, 0.3), 5: (0.1, 1.0)}), FS, f)
    assert even.thd_even == pytest.approx(np.hypot(0.2, 0.1), abs=1e-9) and even.thd_odd < 1e-9
    assert odd.thd_odd == pytest.approx(np.hypot(0.2, 0.1), abs=1e-9) and odd.thd_even < 1e-9
    assert even.thd ** 2 == pytest.approx(even.thd_even ** 2 + even.thd_odd ** 2)


@pytest.mark.parametrize("snr_true_db", [10.0, 30.0, 50.0])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_snr_estimate_white_noise(snr_true_db, seed):
    """SNR = (A²/2)/σ²: with white noise of known σ the estimate is within 1 dB."""
    rng = np.random.default_rng(seed)
    a, f, n = 0.8, 5.3, 5000
    sigma = a / np.sqrt(2.0 * 10 ** (snr_true_db / 10))
    t = np.arange(n) / FS
    hf = harmonic_fit(a * np.sin(TWO_PI * f * t) + rng.normal(0.0, sigma, n), FS, f)
    assert abs(hf.snr_db - snr_true_db) < 1.0
    assert hf.snr == pytest.approx(10 ** (hf.snr_db / 10))


def test_frequency_is_hz_fitted_at_two_pi_f():
    """A step at f Hz is a cos(2πf t): fitted at ω = 2πf it is found; a 'cos(f t)' (rad/s) signal is not."""
    f = 3.0
    t = np.arange(5000) / FS
    right = harmonic_fit(np.cos(TWO_PI * f * t), FS, f)
    wrong = harmonic_fit(np.cos(f * t), FS, f)
    assert abs(right.X[0] - 1.0) < 1e-9
    assert abs(wrong.X[0]) < 0.05
    assert right.omega == pytest.approx(18.84955592, rel=1e-9)


def test_harmonics_above_nyquist_skipped_and_vectorised():
    f = 110.0  # 2f = 220 < 250, 3f = 330 ≥ 250
    t = np.arange(3000) / FS
    rng = np.random.default_rng(5)
    x = np.column_stack([tone(t, f, {1: (1.0, 0.2), 2: (0.1, 0.0)}), 0.5 * np.sin(TWO_PI * f * t)])
    x = x + rng.normal(0, 0.01, x.shape)
    hf = harmonic_fit(x, FS, f)
    assert hf.fitted.tolist() == [True, True, False, False, False]
    assert np.all(np.isnan(hf.X[2:]))
    assert hf.X.shape == (5, 2)
    for c in range(2):
        one = harmonic_fit(x[:, c], FS, f)
        np.testing.assert_allclose(one.X[:2], hf.X[:2, c], rtol=1e-10)
        assert one.noise_std == pytest.approx(hf.noise_std[c], rel=1e-10)
        assert one.thd == pytest.approx(hf.thd[c], rel=1e-10)
    assert hf.thd[0] == pytest.approx(0.1, abs=2e-3)
    with pytest.raises(ValueError):
        harmonic_fit(x, FS, 250.0)


# ------------------------------------------------------------------------------ process_stepped_sine
def truth(f_hz: np.ndarray) -> dict[str, np.ndarray]:
    """Smooth complex transmissibilities (roll in rad/m) to synthesise steps with."""
    s = 1j * TWO_PI * np.asarray(f_hz)
    return {"wheel_right": 0.4 * 30.0 ** 2 / (s ** 2 + 2 * 0.3 * 30.0 * s + 30.0 ** 2),
            "bounce": 9.0 ** 2 / (s ** 2 + 2 * 0.4 * 9.0 * s + 9.0 ** 2),
            "roll": 0.9 * 20.0 ** 2 / (s ** 2 + 2 * 0.2 * 20.0 * s + 20.0 ** 2)}


CH_ORDER = ["wheel_right", "sprung_left", "wheel_left", "sprung_right"]  # any order is allowed


def make_step(f, dur=10.0, amp=2.6e-3, noise=0.01, rng=None, harmonics=None, name="", kill=None,
              channels=CH_ORDER):
    n = int(round(dur * FS))
    t = np.arange(n) / FS
    w = TWO_PI * f
    z_wl = amp * np.exp(0.3j)  # complex displacement of the driven wheel
    T = {k: v.item() for k, v in truth(np.array([f])).items()}
    disp = {"wheel_left": z_wl, "wheel_right": T["wheel_right"] * z_wl, "bounce": T["bounce"] * z_wl,
            "roll": T["roll"] * z_wl}
    acc = {k: np.real(-w ** 2 * v * np.exp(1j * w * t)) for k, v in disp.items()}
    if harmonics:  # distortion of the drive
        acc["wheel_left"] = acc["wheel_left"] + tone(t, f, harmonics)
    sig = {"sprung_left": acc["bounce"] + OFF * acc["roll"],
           "sprung_right": acc["bounce"] - OFF * acc["roll"],
           "wheel_left": acc["wheel_left"], "wheel_right": acc["wheel_right"]}
    rng = rng or np.random.default_rng(0)
    data = np.column_stack([sig[c] + rng.normal(0.0, noise, n) + 0.05 for c in channels])
    if kill is not None:
        data[:, channels.index(kill)] = rng.normal(0.0, noise, n)
    return Step(data, f, amp, name)


def make_rec(steps, channels=CH_ORDER):
    for i, st in enumerate(steps):
        st.name = st.name or f"{i:03d}"
    return Recording(kind="stepped-sine", arrangement="anti-oppositional", dampers_installed=True,
                     mass_config=4, mean_pressure_Pa=20e5, sample_rate_Hz=FS, channels=list(channels),
                     sprung_sensor_offset_m=OFF, steps=steps, source="forced.h5")


def test_transmissibilities_recovered_and_sorted():
    freqs = [5.0, 0.75, 12.3, 2.1, 19.0, 7.77]
    rng = np.random.default_rng(11)
    rec = make_rec([make_step(f, dur=6.13, rng=rng) for f in freqs])
    res = process_stepped_sine(rec, "forced.h5")
    order = np.argsort(freqs)
    np.testing.assert_allclose(res.frequency_hz, np.sort(freqs))
    np.testing.assert_allclose(res.omega, TWO_PI * np.sort(freqs))
    assert res.step_names == [f"{i:03d}" for i in order]
    tr = truth(res.frequency_hz)
    for nm in ("wheel_right", "bounce", "roll"):
        got = getattr(res, nm)
        # the noise bound per step: 5 σ of |T| (and the same for phase·|T|) plus 0.1 %
        tol = 5 * getattr(res, f"sigma_{nm}") + 1e-3 * np.abs(tr[nm])
        assert np.all(np.abs(np.abs(got) - np.abs(tr[nm])) < tol)
        assert np.all(np.abs(got - tr[nm]) < 2 * tol)
    j = res.series.index("wheel_left")
    rel_se = res.noise_std[:, j] * np.sqrt(2.0 / res.n_samples) / np.abs(res.fundamental[:, j])
    assert np.all(np.abs(res.wheel_left_disp_m / 2.6e-3 - 1) < 5 * rel_se + 1e-3)
    tab = res.table()
    assert list(tab.columns[:4]) == ["step", "frequency_Hz", "wheel_right", "bounce"]
    need = {"roll", "roll_phase_deg", "roll_std", "snr_dB_wheel_left", "thd_odd_wheel_left", "usable"}
    assert need <= set(tab)
    np.testing.assert_allclose(tab["bounce_phase_deg"], np.degrees(np.angle(res.bounce)))
    assert len(tab) == len(freqs)
    # at 0.75 Hz the 2.6 mm drive gives 0.058 m/s²: SNR ≈ 12 dB against 0.01 m/s² noise
    assert res.usable.tolist() == [False] + [True] * 5


def test_transmissibility_noise_estimate_matches_scatter():
    """σ_|T| from the harmonic-fit residual agrees with the scatter of |T| over noise realisations."""
    f, noise = 1.3, 0.2
    vals, sig = [], []
    for seed in range(40):
        step = make_step(f, dur=4.0, noise=noise, rng=np.random.default_rng(seed))
        res = process_stepped_sine(make_rec([step]))
        vals.append([abs(res.wheel_right[0]), abs(res.bounce[0]), abs(res.roll[0])])
        sig.append([res.sigma_wheel_right[0], res.sigma_bounce[0], res.sigma_roll[0]])
    scatter = np.std(vals, axis=0, ddof=1)
    predicted = np.mean(sig, axis=0)
    np.testing.assert_allclose(scatter, predicted, rtol=0.3)
    assert np.all(predicted > 0)


def test_drive_distortion_reported_per_channel():
    st = make_step(6.0, harmonics={2: (0.05 * (TWO_PI * 6) ** 2 * 2.6e-3, 0.0),
                                   3: (0.02 * (TWO_PI * 6) ** 2 * 2.6e-3, 1.0)}, noise=1e-4)
    res = process_stepped_sine(make_rec([st]))
    j = res.series.index("wheel_left")
    assert res.thd_even[0, j] == pytest.approx(0.05, abs=1e-3)
    assert res.thd_odd[0, j] == pytest.approx(0.02, abs=1e-3)
    assert res.thd[0, res.series.index("wheel_right")] < 1e-3


def test_usable_flag_from_snr():
    quiet = make_step(4.0, noise=0.01)
    noisy = make_step(0.5, noise=0.5)  # 0.5 Hz: ω²·2.6 mm ≈ 0.026 m/s², far below the noise
    res = process_stepped_sine(make_rec([quiet, noisy]), min_snr_db=20.0)
    assert res.frequency_hz.tolist() == [0.5, 4.0]
    assert res.usable.tolist() == [False, True]
    assert res.snr_db[0].min() < 20.0 <= res.snr_db[1, :4].min()
    j = res.series.index("wheel_left")
    drive = (TWO_PI * np.array([0.5, 4.0])) ** 2 * 2.6e-3  # m/s², the wheel_left amplitude
    truth_db = 10 * np.log10(drive ** 2 / 2 / np.array([0.5, 0.01]) ** 2)
    np.testing.assert_allclose(res.snr_db[:, j], truth_db, atol=1.0)


def test_small_output_is_not_unusable():
    """A sprung sensor at an antiresonance (bounce and roll cancel there) is small, not noisy: by default
    only the drive decides `usable`; usable_series=CHANNELS judges all four recorded channels."""
    f = 6.0
    T = {k: v.item() for k, v in truth(np.array([f])).items()}
    st = make_step(f, noise=0.01)
    # replace sprung_right by noise: as if bounce − OFF·roll cancelled at its position
    st.acceleration[:, CH_ORDER.index("sprung_right")] = np.random.default_rng(1).normal(0, 0.01, 5000)
    res = process_stepped_sine(make_rec([st]))
    assert res.usable[0] and res.usable_series == ("wheel_left",)
    assert res.snr_db[0, res.series.index("sprung_right")] < 0
    strict = process_stepped_sine(make_rec([st]), usable_series=("sprung_left", "sprung_right", "wheel_left",
                                                                 "wheel_right"))
    assert not strict.usable[0]
    assert abs(res.wheel_right[0] / T["wheel_right"] - 1) < 0.01  # the other outputs are unaffected


def _err(rec) -> str:
    with pytest.raises(InputError) as ei:
        process_stepped_sine(rec, "forced.h5")
    return str(ei.value)


def test_missing_wheel_channel():
    ch = ["wheel_right", "sprung_left", "sprung_right"]
    msg = _err(make_rec([make_step(3.0, channels=ch)], channels=ch))
    assert msg.startswith("forced.h5:") and "wheel_left" in msg


def test_nan_samples():
    st = make_step(3.0)
    st.acceleration[100, 2] = np.nan
    msg = _err(make_rec([make_step(2.0), st]))
    assert "forced.h5:/steps/001" in msg and "NaN" in msg


def test_duplicate_frequencies():
    msg = _err(make_rec([make_step(2.0), make_step(3.0), make_step(2.0)]))
    assert "forced.h5:/steps/002" in msg and "duplicate" in msg and "000" in msg


def test_frequency_at_nyquist():
    msg = _err(make_rec([make_step(2.0), Step(np.ones((1000, 4)), 250.0, 2.6e-3)]))
    assert "forced.h5:/steps/001" in msg and "outside the data" in msg


def test_too_few_cycles():
    msg = _err(make_rec([make_step(0.5, dur=3.0)]))  # 1.5 cycles
    assert "forced.h5:/steps/000" in msg and "outside the data" in msg and "cycles" in msg


def test_left_wheel_not_driven():
    msg = _err(make_rec([make_step(2.0), make_step(8.0, kill="wheel_left")]))
    assert "forced.h5:/steps/001" in msg and "not driven" in msg


def test_79_steps_processed():
    """79 steps × 4 channels × 10 s at 500 Hz in well under a second."""
    rng = np.random.default_rng(0)
    freqs = np.arange(0.5, 20.01, 0.25)
    assert len(freqs) == 79
    rec = make_rec([make_step(f, dur=10.0, rng=rng) for f in freqs])
    res = process_stepped_sine(rec)  # its speed: benchmarks/fit_forced.py
    assert len(res.frequency_hz) == 79


@pytest.mark.slow
def test_sigma_of_T_matches_the_spread_over_seeds_on_the_virtual_rig(cfg):
    """σ of |T| from the harmonic fit against a second method: the spread of |T| over 48 noise seeds of the
    virtual rig (nominal, 20 bar; the physics is the same in every run, only the white noise of 0.02 m/s²
    differs).  Pooled over 3 steps × 3 outputs (423 degrees of freedom) the variance ratio has a standard
    error of √(2/423) = 7 %: a 13 % bias of σ (27 % of variance) would be 4 standard errors off."""
    from hiscli.rig.experiments import simulate_stepped_sine
    from hiscli.rig.settings import RigRun, SineSteps

    steps = SineSteps(frequencies_hz=[3.25, 9.0, 16.0])
    mags, sig = [], []
    for seed in range(48):
        rec, _ = simulate_stepped_sine(cfg, 4, "anti-oppositional", 20e5, steps=steps,
                                       run=RigRun(seed=7000 + seed, fs=200.0, noise_std=0.02))
        res = process_stepped_sine(rec)
        mags.append([np.abs(getattr(res, nm)) for nm in ("wheel_right", "bounce", "roll")])
        sig.append([getattr(res, f"sigma_{nm}") for nm in ("wheel_right", "bounce", "roll")])
    spread2 = np.var(mags, axis=0, ddof=1)  # (3 outputs, 3 steps)
    est2 = np.mean(np.square(sig), axis=0)
    assert np.mean(est2 / spread2) == pytest.approx(1.0, abs=0.15)  # ±2 standard errors
    # each estimate scatters over the seeds by its own degrees of freedom only (a few %, n ≥ 600 samples)
    assert np.all(np.std(sig, axis=0) / np.mean(sig, axis=0) < 0.06)
