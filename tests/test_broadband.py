"""Broadband excitation: the H1/H2 estimator against analytic FRFs, the virtual rig's broadband runs,
and Theory 2 from random and chirp campaigns against the stepped-sine result on the same rig."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import signal

from hiscli.analysis.broadband import eq8_weights, process_broadband, spectral_estimate
from hiscli.io.types import CHANNELS, Recording, Run
from hiscli.rig.broadband import _apply_taper, _taper, chirp_drive, random_drive

FS = 100.0


def sdof(fn_hz: float, zeta: float):
    """Base excitation of a mass: T(s) = (2ζω s + ω²)/(s² + 2ζω s + ω²) (acceleration per acceleration)."""
    w = 2 * np.pi * fn_hz
    return signal.lti([2 * zeta * w, w**2], [1.0, 2 * zeta * w, w**2])


def analytic(sys, f_hz, fs=None):
    """H(jω); with `fs`, times sinc²(ωT/2), the response of the linear interpolation with which
    `signal.lsim` drives the continuous system between samples (−2.6 % at 9 Hz for fs = 100 Hz)."""
    h = sys.freqresp(2 * np.pi * f_hz)[1]
    return h if fs is None else h * np.sinc(f_hz / fs) ** 2


def band_noise(n, fs, band, rng):
    t = np.arange(n) / fs
    return t, random_drive(t, band, 1.0, rng)[0]


# --------------------------------------------------------------------------------------- the estimator


def test_h1_recovers_an_sdof_frf_and_coherence_is_one_without_noise():
    rng = np.random.default_rng(1)
    sys = sdof(3.0, 0.2)
    t, x = band_noise(60_000, FS, (0.5, 10.0), rng)
    _, y, _ = signal.lsim(sys, x, t)
    est = spectral_estimate([(x, y[:, None])], FS, nperseg=2000)  # Δf = 0.05 Hz
    sel = (est.frequency_hz >= 1.0) & (est.frequency_hz <= 9.0)
    h = analytic(sys, est.frequency_hz[sel], FS)
    rel = np.abs(est.h1[sel, 0]) / np.abs(h) - 1.0
    dphi = np.degrees(np.angle(est.h1[sel, 0] / h))
    # 1 %: the resolution bias −(B_e/B_r)²/3 (Bendat & Piersol) is 0.13 % for B_e = 1.5Δf, B_r = 2ζf_n
    assert np.max(np.abs(rel)) < 0.01
    assert np.max(np.abs(dphi)) < 1.0  # degrees
    assert np.min(est.coherence[sel, 0]) > 0.995
    np.testing.assert_allclose(est.h2[sel, 0], est.h1[sel, 0], rtol=0.01)  # H1 = H2 without noise


def test_coherence_drops_with_output_noise_as_predicted_and_sigma_is_honest():
    """γ² = S_s/(S_s + S_n) with S_s = |H|² S_xx and S_n = 2σ²/fs (white output noise); the scatter of
    |H1| about the analytic |H| matches σ_|H| = |H| sqrt((1 − γ²)/(2 n_d γ²))."""
    rng = np.random.default_rng(2)
    sys = sdof(3.0, 0.2)
    t, x = band_noise(80_000, FS, (0.5, 10.0), rng)
    _, y, _ = signal.lsim(sys, x, t)
    noise = 0.5 * np.std(y)
    est = spectral_estimate([(x, (y + noise * rng.standard_normal(y.size))[:, None])], FS, nperseg=1000)
    sel = (est.frequency_hz >= 1.0) & (est.frequency_hz <= 9.5)
    f = est.frequency_hz[sel]
    _, sxx = signal.welch(x, fs=FS, nperseg=1000)
    s_sig = np.abs(analytic(sys, f, FS)) ** 2 * sxx[sel]
    g2_pred = s_sig / (s_sig + 2 * noise**2 / FS)
    g2 = est.coherence[sel, 0]
    assert g2_pred.min() < 0.8  # the test spans real coherence loss
    assert abs(np.median(g2 / g2_pred) - 1.0) < 0.03
    h = np.abs(analytic(sys, f, FS))
    z = (np.abs(est.h1[sel, 0]) - h) / (h * est.relative_sigma()[sel, 0])
    assert 0.7 < np.sqrt(np.mean(z**2)) < 1.4  # σ from coherence describes the actual scatter
    assert abs(np.mean(z)) < 0.3  # and H1 is unbiased by output noise


def _synthetic_broadband(excitation: str, noise: float = 0.0, seed: int = 3) -> tuple[Recording, dict]:
    """A broadband recording whose transmissibilities are analytic: sprung_left, sprung_right and
    wheel_right are SDOF base-excitation responses (T1, T2, T3) to the exact wheel_left acceleration."""
    rng = np.random.default_rng(seed)
    n, dur = 24_000, 240.0
    fs = n / dur
    t = np.arange(n) / fs
    if excitation == "random":
        y = random_drive(t, (0.5, 15.0), 2e-3, rng)
    else:
        y = chirp_drive(t, 0.4, 17.0, t[-1], 2e-3)
    y = _apply_taper(y, _taper(t, t[-1], 4.0, 4.0))
    systems = {"sprung_left": sdof(1.5, 0.2), "sprung_right": sdof(2.5, 0.15), "wheel_right": sdof(6.0, 0.1)}
    cols = {"wheel_left": y[2], "drive": y[0]}
    for name, sys in systems.items():
        cols[name] = signal.lsim(sys, y[2], t)[1] + noise * rng.standard_normal(n)
    chans = [*CHANNELS, "drive"]
    data = np.column_stack([cols[c] for c in chans])
    rec = Recording(kind="broadband", arrangement="none", dampers_installed=False, mass_config=1,
                    mean_pressure_Pa=0.0, sample_rate_Hz=fs, channels=chans, sprung_sensor_offset_m=0.5,
                    runs=[Run(data, excitation, (0.5, 15.0), 2e-3, "000")])
    return rec, systems


@pytest.mark.parametrize("excitation", ["random", "chirp"])
def test_process_broadband_recovers_analytic_transmissibilities(excitation):
    rec, sy = _synthetic_broadband(excitation)
    r = process_broadband(rec, resolution_hz=0.05)
    f = r.frequency_hz
    fs = rec.sample_rate_Hz
    t1, t2, t3 = (analytic(sy[c], f, fs) for c in ("sprung_left", "sprung_right", "wheel_right"))
    expect = {"wheel_right": t3, "bounce": (t1 + t2) / 2, "roll": (t1 - t2) / (2 * 0.5)}
    assert f.min() >= 0.5 and f.max() <= 15.0
    sel = (f >= 1.0) & (f <= 14.0)
    for name, T in expect.items():
        rel = np.abs(getattr(r, name)[sel] / T[sel] - 1.0)  # complex: magnitude and phase
        e = (getattr(r, f"sigma_{name}") / np.abs(getattr(r, name)))[sel]
        assert np.median(rel) < 0.005, name
        # each bin within its coherence-based σ: a single random realisation weights H unevenly across
        # the Hann main lobe, which the coherence (< 1 without noise) accounts for
        assert np.all(rel < 0.005 + 4.0 * e), name
    np.testing.assert_allclose(np.abs(r.drive_gain[sel]), 1.0, atol=2e-3)  # wheel_left = drive''
    assert r.method == ("transient" if excitation == "chirp" else "welch")


def test_low_coherence_is_dropped_or_down_weighted():
    rec, _ = _synthetic_broadband("random", noise=0.02)
    r = process_broadband(rec, resolution_hz=0.1)
    w = eq8_weights(np.abs(np.column_stack([r.wheel_right, r.bounce, r.roll])), r.sigma(), r.low_coherence)
    e = r.sigma() / np.abs(np.column_stack([r.wheel_right, r.bounce, r.roll]))
    assert np.all(w[e <= 0.05] == 1.0)
    noisy = (e > 0.05) & ~r.low_coherence
    assert noisy.any()
    np.testing.assert_allclose(w[noisy], (0.05 / e[noisy]) ** 2)
    assert np.all(w[r.low_coherence] == 0.0)


def test_eq8_weights_by_hand():
    mag = np.array([[1.0, 2.0, 1.0], [1.0, 1.0, 1.0]])
    sig = np.array([[0.01, 0.2, 0.05], [0.0, 0.5, 0.1]])
    w = eq8_weights(mag, sig, np.array([[False, False, False], [False, False, True]]))
    np.testing.assert_allclose(w, [[1.0, 0.25, 1.0], [1.0, 0.01, 0.0]])


def test_run_shorter_than_a_segment_is_refused():
    from hiscli.errors import InputError

    rec, _ = _synthetic_broadband("random")
    with pytest.raises(InputError, match="shorter than one segment"):
        process_broadband(rec, "x.h5", resolution_hz=0.001)


# ------------------------------------------------------------------------------------ the drive signals


def test_drive_derivatives_are_consistent_and_tapered():
    rng = np.random.default_rng(5)
    t = np.arange(40_001) * 5e-4  # 20 s
    for y in (random_drive(t, (0.5, 20.0), 2.6e-3, rng), chirp_drive(t, 0.4, 22.0, t[-1], 2.6e-3)):
        y = _apply_taper(y, _taper(t, t[-1], 4.0, 1.0))
        h = t[1] - t[0]
        np.testing.assert_allclose(np.gradient(y[0], h)[2:-2], y[1][2:-2], atol=2e-3 * np.abs(y[1]).max())
        np.testing.assert_allclose(np.gradient(y[1], h)[2:-2], y[2][2:-2], atol=2e-3 * np.abs(y[2]).max())
        assert np.all(np.abs(y[:, [0, -1]]) < 1e-12)  # rest at both ends
    y0 = random_drive(t, (0.5, 20.0), 2.6e-3, rng)
    assert np.sqrt(np.mean(y0[0] ** 2)) == pytest.approx(2.6e-3, rel=1e-12)
    f = np.fft.rfftfreq(t.size, t[1] - t[0])
    power = np.abs(np.fft.rfft(y0[0])) ** 2
    assert power[(f < 0.45) | (f > 20.05)].sum() < 1e-20 * power.sum()  # band-limited


@pytest.mark.slow
def test_rig_broadband_channels(cfg):
    """drive is the prescribed wheel_left displacement; pressure_A/B sit at the mean pressure; extras do
    not change the accelerometer data."""
    from hiscli.rig.broadband import simulate_broadband

    kw = dict(seed=4, fs=200.0, duration_s=20.0, n_runs=2, band_hz=(0.5, 20.0))
    rec, truth = simulate_broadband(cfg, 4, "anti-oppositional", 20e5,
                                    extra_channels=("pressure_A", "pressure_B"), **kw)
    bare, _ = simulate_broadband(cfg, 4, "anti-oppositional", 20e5, **kw)
    assert rec.channels == [*CHANNELS, "drive", "pressure_A", "pressure_B"]
    assert rec.channel_units == ["m/s^2"] * 4 + ["m", "Pa", "Pa"]
    run = rec.runs[0].acceleration
    np.testing.assert_array_equal(run[:, :5], bare.runs[0].acceleration)
    d, a = rec.channel(run, "drive"), rec.channel(run, "wheel_left")
    dd = (d[2:] - 2 * d[1:-1] + d[:-2]) * 200.0**2
    assert np.corrcoef(dd, a[1:-1])[0, 1] > 0.999
    pa = rec.channel(run, "pressure_A")
    assert abs(np.mean(pa) - 20e5) < 0.01 * 20e5 and np.std(pa) > 1e3
    lo, hi = truth["gas_pressure_range_Pa"]["gauge_min"], truth["gas_pressure_range_Pa"]["gauge_max"]
    assert lo - 1e3 <= pa.min() and pa.max() <= hi + 1e3


# ------------------------------------------------------- issue 12, acceptance 6: Theory 2 from broadband


COMMON = ["--mass-config", "4", "--arrangement", "anti-oppositional", "--pressure", "20 bar",
          "--sample-rate", "200", "--seed", "3"]
CHIRP = ["--kind", "broadband", "--excitation", "chirp", "--duration", "60 s"]


@pytest.fixture(scope="module")
def chirp(tmp_path_factory, config_path):
    """The 60 s chirp run (4 runs, 20 bar, seed 3): fitted by the two tests below, simulated once."""
    from hiscli.cli.main import main

    h5 = tmp_path_factory.mktemp("chirp") / "chirp.h5"
    assert main(["simulate", str(config_path), *CHIRP, *COMMON, "--out", str(h5)]) == 0
    return h5


@pytest.mark.slow
def test_random_and_chirp_give_the_stepped_sine_k_v(run_his, config_path, tmp_path, chirp):
    files = {"sine": ["--kind", "stepped-sine"],
             "random": ["--kind", "broadband", "--excitation", "random", "--duration", "120 s"],
             "chirp": None}
    k_v = {}
    for name, args in files.items():
        h5 = chirp if args is None else tmp_path / f"{name}.h5"
        if args is not None:
            code, _, err = run_his("simulate", config_path, *args, *COMMON, "--out", h5)
            assert code == 0, err
        code, _, err = run_his("fit-forced", config_path, h5, "--no-figures",
                               "--out", tmp_path / f"ff-{name}")
        assert code == 0, err
        summary = json.loads((tmp_path / f"ff-{name}" / "summary.json").read_text())
        k_v[name] = summary["theory2"]["k_v"]
        if name != "sine":
            bb = summary["recordings"][0]["broadband"]
            assert bb["coherence_median"]["wheel_left"] > 0.99  # the coherence is reported
            assert (tmp_path / f"ff-{name}" / bb["csv"]).exists()
    for name in ("random", "chirp"):
        assert k_v[name] == pytest.approx(k_v["sine"], rel=0.01), (name, k_v)


@pytest.mark.slow
def test_use_phase_recovers_k_v_from_broadband(run_his, config_path, tmp_path, chirp):
    h5 = chirp  # seed 3 (was the default 0): the k_v of either form agrees at any seed
    out = {}
    for flag in ([], ["--use-phase"]):
        d = tmp_path / f"ff{len(flag)}"
        assert run_his("fit-forced", config_path, h5, *flag, "--no-figures", "--out", d)[0] == 0
        out[len(flag)] = json.loads((d / "summary.json").read_text())
    assert out[1]["objective"].startswith("complex")
    assert out[1]["theory2"]["k_v"] == pytest.approx(out[0]["theory2"]["k_v"], rel=0.02)


# ------------------------------------------------------------------------------------- bad input, exit 2


@pytest.mark.parametrize("args, fragment", [
    (["--extra-channels", "drive,force_left"], "--extra-channels: unknown channel(s) force_left"),
    (["--band", "20,0.5"], "--band: need 0 < low < high"),
    (["--band", "0.5"], "--band: '0.5': expected LOW,HIGH"),
    (["--duration", "3 s"], "--duration: 3 s is too short"),
    (["--duration", "3 bar"], "--duration:"),
    (["--runs", "0"], "--runs: need at least one run"),
])
def test_simulate_broadband_bad_options_exit_2(run_his, config_path, tmp_path, args, fragment):
    out = tmp_path / "bb.h5"
    code, _, err = run_his("simulate", config_path, "--kind", "broadband", "--mass-config", "4",
                           "--pressure", "20 bar", *args, "--out", out)
    assert code == 2 and err.count("\n") == 1 and fragment in err, err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_use_phase_on_a_csv_exit_2(run_his, config_path, tmp_path):
    csv = tmp_path / "t.csv"
    csv.write_text("# arrangement: anti-oppositional\n# mass_config: 4\n# mean_pressure_Pa: 2.0e6\n"
                   "frequency_Hz,wheel_right,bounce,roll\n1,0.1,0.5,0.7\n2,0.2,0.4,0.9\n3,0.4,0.3,1.2\n"
                   "4,0.5,0.2,0.8\n")
    code, _, err = run_his("fit-forced", config_path, csv, "--use-phase", "--out", tmp_path / "o")
    assert code == 2 and err.count("\n") == 1 and "--use-phase needs complex transmissibilities" in err
    assert not (tmp_path / "o").exists()


def test_use_phase_on_the_model_itself_recovers_k_v(cfg):
    """Data = the linear model's own complex T at k_v = 2e9: both forms of Eq. 8 return it, and a phase
    error that leaves the magnitudes alone is seen only by the complex form: ε_c = 3·4 sin²(φ/2)."""
    from hiscli.fitting.forced import FRFData, FRFModel, epsilon_complex, fit_theory2
    from hiscli.fitting.params import with_params
    from hiscli.model import halfcar_from_config

    f = np.arange(0.5, 20.01, 0.5)
    model = halfcar_from_config(with_params(cfg, {"k_v_cyl": 2e9}), 4, "anti-oppositional", 2e6)
    tr = model.transmissibility(2 * np.pi * f)
    T = np.column_stack([tr.wheel_right, tr.bounce, tr.roll])
    d = FRFData(frequency_hz=f, magnitude=np.abs(T), arrangement="anti-oppositional", mass_config=4,
                mean_pressure_Pa=2e6, complex_values=T, source="model")
    for phase in (False, True):
        assert fit_theory2(cfg, [d], use_phase=phase).k_v == pytest.approx(2e9, rel=1e-3)
    phi = np.radians(10.0)
    m = FRFModel(cfg, d).transmissibility({"k_v_cyl": 2e9})
    got = epsilon_complex(np.column_stack([m.wheel_right, m.bounce, m.roll]), T * np.exp(1j * phi))
    assert got == pytest.approx(3 * 4 * np.sin(phi / 2) ** 2, rel=1e-9)


@pytest.mark.slow
def test_diagnose_takes_a_broadband_run(run_his, config_path, tmp_path):
    """A campaign of one chirp run and one stepped sine: diagnose exits 0 and pools both sweeps."""
    common = ["--mass-config", "4", "--sample-rate", "200", "--seed", "5"]
    bb, ss = tmp_path / "bb.h5", tmp_path / "ss.h5"
    assert run_his("simulate", config_path, "--kind", "broadband", "--excitation", "chirp", "--pressure",
                   "20 bar", "--duration", "60 s", "--runs", "2", *common, "--out", bb)[0] == 0
    assert run_his("simulate", config_path, "--kind", "stepped-sine", "--pressure", "15 bar", *common,
                   "--out", ss)[0] == 0
    code, _, err = run_his("diagnose", config_path, bb, ss, "--no-figures", "--out", tmp_path / "diag")
    assert code == 0, err
    summary = json.loads((tmp_path / "diag" / "summary.json").read_text())
    assert summary["outcome"] in ("none", "named", "ambiguous")
    assert summary["epsilon_before"] > 0
