r"""Steady-state stepped-sine processing (the input of the paper's Theory 2).

Each step drives the left wheel (displacement control) at a known frequency f; all four channels are
recorded in steady state.  At the known ω = 2πf (`hz_to_rad`) and its harmonics kω every channel is fitted,
by linear least squares, with

    x(t) = c0 + c1·t + Σ_{k=1..K} [a_k cos(kωt) + b_k sin(kωt)] + e(t),     t = i/fs,

harmonics above Nyquist (k f ≥ fs/2) left out.  The complex amplitude is X_k = a_k − j b_k, so that
x = Re[X_k e^{jkωt}]: |X_k| is the amplitude, arg X_k the phase (rad) at t = 0.  The fit needs no whole
number of cycles: the design matrix is built at the exact frequency.

Quality measures (per channel):
- noise σ = sqrt(SSR / (n − p)), p fitted columns;
- SNR of the fundamental = (|X_1|²/2) / σ² (sinusoid power over noise power), also in dB;
- THD = sqrt(Σ_{k≥2} |X_k|²) / |X_1|;  THD_odd over k = 3, 5, …;  THD_even over k = 2, 4, …
  (THD² = THD_odd² + THD_even²);
- standard error of an amplitude (either of a_k, b_k, and so of |X_k|) σ_X ≈ σ·sqrt(2/n) (white noise);
  the σ of |T| below is within 1 % of the spread of |T| over 300 noise seeds of the virtual rig (the
  complex spread at seven steps, 0.75-20 Hz; tests/test_stepped_sine.py checks it on 48).

Transmissibilities relative to the driven left wheel, from the fundamentals (accelerations: their ratio is
the ratio of displacements, the −ω² cancels):

    T_wr = X_wr / X_wl,   T_bounce = X_bounce / X_wl,   T_roll = X_roll / X_wl  (rad/m),

bounce = (sl + sr)/2, roll = (sl − sr)/(2·offset) (`Recording.bounce_roll`).  Their noise,
σ_|T| ≈ |T|·sqrt((σ_out/|X_out|)² + (σ_in/|X_in|)²) = sqrt(σ_out² + |T|² σ_in²) / |X_in|.

Pressure channels (`pressure_A`, `pressure_B`, gauge Pa, when recorded) are fitted alike; their
transmissibilities per unit left-wheel displacement (Pa/m) are, with the drive displacement X_wl/(−ω²),

    T_p = −ω² X_p / X_wl,   σ_|T_p| = sqrt((ω² σ_X,p)² + |T_p|² σ_X,wl²) / |X_wl|,

and each channel's offset c0 is its mean pressure (`pressure_mean`).

A step is `usable` when the SNR of the drive (wheel_left) is ≥ 20 dB (`USABLE_SERIES`, `min_snr_db`) and
it holds a single tone: no strong non-harmonic peak in the residual's spectrum (`tone_problem`).  Why a
step is unusable is in `step_problems()` and the table's `problem` column.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from hiscli.analysis.decay import blas_single_thread
from hiscli.config.setup import OUTPUTS
from hiscli.errors import InputError
from hiscli.io.types import CHANNELS, Recording
from hiscli.units import hz_to_rad

SERIES = CHANNELS + ("bounce", "roll")  # columns of the per-step quality arrays
PRESSURES = ("pressure_A", "pressure_B")  # the circuits' pressures the model predicts
# the series whose SNR decides `usable`: the drive.  A noisy drive corrupts every transmissibility (it
# is their denominator); a small output is a small, well-measured transmissibility (its noise is in
# sigma_*): a sprung sensor passes through an antiresonance where bounce and roll cancel at its
# position, the right wheel barely moves at low frequency.  On the virtual rig (mass config 4, 20 bar,
# 2 % noise) "all four channels ≥ 20 dB" refused 23 of 79 steps, 7.75–11 Hz among them.
USABLE_SERIES = ("wheel_left",)
MIN_CYCLES = 2.0
DEFAULT_MIN_SNR_DB = 20.0
NO_DRIVE_FRACTION = 0.1  # |X_wl| below this fraction of ω²·amplitude_m: the wheel is not driven
# single-tone gate (`tone_problem`).  On the committed campaigns (6 × 6 recordings × 79 steps, 2 % noise)
# (and a fresh one), where a non-harmonic residual peak is above 5 % of its fundamental it is ≤ 17× the
# median bin, and where it is above 30× the median it is ≤ 1.1 % of the fundamental; a second tone of
# comparable amplitude is ~10⁴× the median
TONE_PEAK_RATIO = 100.0
TONE_OF_FUNDAMENTAL = 0.05  # a second tone below 5 % of the fundamental is left to the noise estimate


# ---------------------------------------------------------------------------------------- harmonic fit

def frf_columns(result) -> dict[str, np.ndarray]:
    """|T| of each output (the CSV format's columns), then its phase (deg), then σ of |T| (`<name>_std`),
    from a result holding complex `wheel_right`, `bounce`, `roll` and `sigma_<name>`."""
    cols: dict[str, np.ndarray] = {nm: np.abs(getattr(result, nm)) for nm in OUTPUTS}
    cols |= {f"{nm}_phase_deg": np.degrees(np.angle(getattr(result, nm))) for nm in OUTPUTS}
    return cols | {f"{nm}_std": getattr(result, f"sigma_{nm}") for nm in OUTPUTS}

@dataclass
class HarmonicFit:
    """Least-squares harmonic fit at a known frequency (see the module docstring).

    Per-channel fields have a trailing channel axis for 2-D input and none for 1-D input.
    `X[k-1]` is harmonic k (NaN where k·f ≥ fs/2, `fitted` False).  `offset` is c0 (value of the linear
    trend at t = 0), `drift` c1 (per second).
    """

    frequency_hz: float
    omega: float
    harmonics: np.ndarray
    fitted: np.ndarray
    X: np.ndarray
    offset: np.ndarray
    drift: np.ndarray
    noise_std: np.ndarray
    n_samples: int
    snr: np.ndarray
    snr_db: np.ndarray
    thd: np.ndarray
    thd_odd: np.ndarray
    thd_even: np.ndarray
    amplitude_se: np.ndarray
    residual: np.ndarray | None = None  # x minus the fitted model, shaped like x

    @property
    def amplitude(self) -> np.ndarray:
        """|X_1|."""
        return np.abs(self.X[0])

    @property
    def phase(self) -> np.ndarray:
        """arg X_1 (rad), phase of the fundamental at t = 0."""
        return np.angle(self.X[0])


def _ratio_db(num: np.ndarray, den: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """num/den and 10·log10 of it, with x/0 = inf (0/0 = 0) and no warnings."""
    num, den = np.asarray(num, float), np.asarray(den, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(den > 0, num / np.where(den > 0, den, 1.0), np.where(num > 0, np.inf, 0.0))
        db = np.where(r > 0, 10.0 * np.log10(np.where(r > 0, r, 1.0)), -np.inf)
    return r, db


def harmonic_fit(x: np.ndarray, fs: float, f_hz: float, n_harmonics: int = 5,
                 detrend: bool = True) -> HarmonicFit:
    """Fit mean (+ linear drift if `detrend`) and harmonics k·f (k = 1..n_harmonics) to x (n,) or (n, nch).

    One least-squares solve (normal equations) with all channels as right-hand sides.  Raises ValueError for a
    frequency that is not positive or not below Nyquist, or too few samples.
    """
    x = np.asarray(x, dtype=float)
    one_d = x.ndim == 1
    if one_d:
        x = x[:, None]
    if x.ndim != 2:
        raise ValueError(f"x must be (n,) or (n, nch), got shape {x.shape}")
    n = x.shape[0]
    f_hz, fs = float(f_hz), float(fs)
    if not (math.isfinite(f_hz) and f_hz > 0):
        raise ValueError(f"frequency {f_hz} Hz must be positive")
    if not f_hz < fs / 2.0:
        raise ValueError(f"frequency {f_hz} Hz is at or above Nyquist ({fs / 2.0} Hz)")
    if n_harmonics < 1:
        raise ValueError("n_harmonics must be ≥ 1")
    ks = np.arange(1, n_harmonics + 1)
    fitted = ks * f_hz < fs / 2.0
    kf = ks[fitted]
    omega = hz_to_rad(f_hz)
    t = np.arange(n) / fs
    n_lin = 2 if detrend else 1
    p = n_lin + 2 * len(kf)
    if n <= p:
        raise ValueError(f"{n} samples cannot fit {p} parameters")
    A = np.empty((n, p))
    A[:, 0] = 1.0
    tc = t - t.mean()
    t_half = max(float(tc[-1]), 1e-300)
    if detrend:
        A[:, 1] = tc / t_half  # centred, scaled time: the columns are near-orthogonal, same fit
    ph = np.outer(t, kf * omega)
    A[:, n_lin::2] = np.cos(ph)
    A[:, n_lin + 1::2] = np.sin(ph)
    # normal equations: with ≥ 2 cycles and centred time the Gram matrix is well conditioned (≲ 10²),
    # and this is 10× cheaper than a QR of the n × p design
    try:
        coef = np.linalg.solve(A.T @ A, A.T @ x)
    except np.linalg.LinAlgError:
        coef = np.linalg.lstsq(A, x, rcond=None)[0]
    resid = x - A @ coef
    dof = n - p
    noise = np.sqrt(np.sum(resid ** 2, axis=0) / dof)
    nch = x.shape[1]
    X = np.full((n_harmonics, nch), np.nan + 1j * np.nan)
    X[fitted] = coef[n_lin::2] - 1j * coef[n_lin + 1::2]
    drift = coef[1] / t_half if detrend else np.zeros(nch)
    offset = coef[0] - drift * t.mean()
    amp = np.abs(X[0])
    snr, snr_db = _ratio_db(amp ** 2 / 2.0, noise ** 2)
    p2 = np.where(np.isfinite(X), np.abs(X) ** 2, 0.0)
    odd = (ks >= 3) & (ks % 2 == 1)
    even = ks % 2 == 0
    thd = _ratio_db(np.sqrt(p2[1:].sum(axis=0)), amp)[0]
    thd_odd = _ratio_db(np.sqrt(p2[odd].sum(axis=0)), amp)[0]
    thd_even = _ratio_db(np.sqrt(p2[even].sum(axis=0)), amp)[0]
    se = noise * np.sqrt(2.0 / n)

    def out(a: np.ndarray) -> np.ndarray:
        return a[..., 0] if one_d else a

    return HarmonicFit(frequency_hz=f_hz, omega=float(omega), harmonics=ks, fitted=fitted, X=out(X),
                       offset=out(offset), drift=out(drift), noise_std=out(noise), n_samples=n, snr=out(snr),
                       snr_db=out(snr_db), thd=out(thd), thd_odd=out(thd_odd), thd_even=out(thd_even),
                       amplitude_se=out(se), residual=out(resid))


# ------------------------------------------------------------------------------------- single-tone gate
def spurious_tone(residual: np.ndarray, fs: float, f_hz: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The strongest tone of a harmonic fit's residual (n, nch) away from every harmonic k·f (k ≥ 0).

    Periodogram with a Hann window w; bins within 3 bins (the main lobe and a margin) of any k·f, k ≥ 0,
    are left out.  Per channel: the peak's power over the median power of the bins kept (for white noise
    the bins are exponential about their mean, median = mean·ln 2, so a peak above 60× the median has a
    tail probability < N·e^{-40}), its frequency (Hz), and its amplitude 2|Σ w x e^{-jωt}| / Σ w.
    """
    r = np.asarray(residual, float)
    if r.ndim == 1:
        r = r[:, None]
    n = len(r)
    w = np.hanning(n)
    F = np.fft.rfft(r * w[:, None], axis=0)
    freqs = np.fft.rfftfreq(n, 1.0 / fs)
    df = fs / n
    k = np.round(freqs / f_hz)
    keep = np.abs(freqs - k * f_hz) > 3.0 * df
    keep &= freqs < 0.98 * fs / 2.0
    nch = r.shape[1]
    if keep.sum() < 8:
        return np.zeros(nch), np.full(nch, np.nan), np.zeros(nch)
    P = np.abs(F[keep]) ** 2
    med = np.maximum(np.median(P, axis=0), 1e-300)
    j = np.argmax(P, axis=0)
    ratio = P[j, np.arange(nch)] / med
    amp = 2.0 * np.sqrt(P[j, np.arange(nch)]) / w.sum()
    return ratio, freqs[keep][j], amp


def tone_problem(hf: HarmonicFit, fs: float, names: tuple[str, ...]) -> str | None:
    """Why a step does not hold a single tone (with its harmonics), or None.

    A second tone is one whose periodogram peak exceeds `TONE_PEAK_RATIO`× the median of the residual's
    bins and whose amplitude exceeds `TONE_OF_FUNDAMENTAL` of the channel's fundamental: a harmonic fit at
    the drive frequency neither removes it nor sees it as noise of the right kind (it is not white), so
    the step's transmissibility and its σ cannot be trusted.
    """
    if hf.residual is None:
        return None
    ratio, f2, amp = spurious_tone(hf.residual, fs, hf.frequency_hz)
    rel = amp / np.maximum(np.abs(np.atleast_1d(hf.X[0])), 1e-300)
    bad = (ratio > TONE_PEAK_RATIO) & (rel > TONE_OF_FUNDAMENTAL)
    if not bad.any():
        return None
    c = int(np.argmax(np.where(bad, rel, -1.0)))
    return (f"holds a second tone: {f2[c]:.3g} Hz in {names[c]} at {100 * rel[c]:.2g} % of the "
            f"{hf.frequency_hz:g} Hz fundamental (a step must hold one tone and its harmonics)")


# ------------------------------------------------------------------------------------------ a recording
@dataclass
class SteppedSineResult:
    """All steps of a stepped-sine recording, sorted by frequency.

    Arrays over steps: `frequency_hz`, `omega` (rad/s), `amplitude_m` (nominal drive), `wheel_right`,
    `bounce`, `roll` (complex transmissibilities relative to the left wheel; roll in rad/m),
    `sigma_wheel_right`, `sigma_bounce`, `sigma_roll` (noise std of |T|), `wheel_left_disp_m` (measured
    drive amplitude |X_wl|/ω²), `usable` (the SNR of every series in `usable_series` ≥ `min_snr_db`).
    Arrays (n_steps, 6) over `series` (the four channels, bounce, roll): `fundamental` (complex X_1),
    `noise_std`, `snr_db`, `thd`, `thd_odd`, `thd_even`.
    """

    source: str
    step_names: list[str]
    frequency_hz: np.ndarray
    omega: np.ndarray
    amplitude_m: np.ndarray
    wheel_right: np.ndarray
    bounce: np.ndarray
    roll: np.ndarray
    sigma_wheel_right: np.ndarray
    sigma_bounce: np.ndarray
    sigma_roll: np.ndarray
    wheel_left_disp_m: np.ndarray
    fundamental: np.ndarray
    noise_std: np.ndarray
    n_samples: np.ndarray
    snr_db: np.ndarray
    thd: np.ndarray
    thd_odd: np.ndarray
    thd_even: np.ndarray
    usable: np.ndarray
    problems: list[str] | None = None  # per step: "" or why it is unusable besides a low SNR (gates)
    pressure_names: tuple[str, ...] = ()  # the pressure channels recorded, of PRESSURES
    pressure: np.ndarray | None = None  # (n_steps, k) complex T_p (Pa/m), columns `pressure_names`
    sigma_pressure: np.ndarray | None = None  # (n_steps, k) noise std of |T_p|
    pressure_mean: np.ndarray | None = None  # (n_steps, k) each step's mean pressure (gauge Pa)
    min_snr_db: float = DEFAULT_MIN_SNR_DB
    usable_series: tuple[str, ...] = USABLE_SERIES
    series: tuple[str, ...] = SERIES

    def transmissibility(self, name: str) -> np.ndarray:
        """Complex T of `wheel_right`, `bounce` or `roll`."""
        return getattr(self, name)

    def table(self) -> pd.DataFrame:
        """One row per step: |T| (frequency_Hz, wheel_right, bounce, roll as in the CSV format), phases (deg),
        noise std of |T|, and quality columns (snr_dB_<series>, thd_<series>, thd_odd_<series>,
        thd_even_<series>, usable)."""
        cols: dict[str, object] = {"step": self.step_names, "frequency_Hz": self.frequency_hz}
        cols.update(frf_columns(self))
        for j, nm in enumerate(self.pressure_names):
            cols[nm] = np.abs(self.pressure[:, j])
            cols[f"{nm}_phase_deg"] = np.degrees(np.angle(self.pressure[:, j]))
            cols[f"{nm}_std"] = self.sigma_pressure[:, j]
            cols[f"{nm}_mean_Pa"] = self.pressure_mean[:, j]
        cols["amplitude_m"] = self.amplitude_m
        cols["wheel_left_disp_m"] = self.wheel_left_disp_m
        for j, s in enumerate(self.series):
            cols[f"snr_dB_{s}"] = self.snr_db[:, j]
        for key in ("thd", "thd_odd", "thd_even"):
            arr = getattr(self, key)
            for j, s in enumerate(self.series):
                cols[f"{key}_{s}"] = arr[:, j]
        cols["usable"] = self.usable
        cols["problem"] = self.step_problems()
        return pd.DataFrame(cols)

    def step_problems(self) -> list[str]:
        """Per step: "" for a usable step, else why not (a gate's verdict, or the low SNR of the drive)."""
        out = []
        for i in range(len(self.frequency_hz)):
            why = self.problems[i] if self.problems else ""
            if not why and not self.usable[i]:
                cols = [self.series.index(nm) for nm in self.usable_series]
                why = (f"SNR of {', '.join(self.usable_series)} below {self.min_snr_db:g} dB "
                       f"({min(self.snr_db[i, cols]):.3g} dB)")
            out.append(why)
        return out


def process_stepped_sine(rec: Recording, where: str = "", *, n_harmonics: int = 5,
                         min_snr_db: float = DEFAULT_MIN_SNR_DB,
                         usable_series: tuple[str, ...] = USABLE_SERIES) -> SteppedSineResult:
    """Complex fundamentals, transmissibilities and quality of every step (see the module docstring).

    A step is `usable` when the fundamental SNR of each series in `usable_series` (default: the drive,
    wheel_left; see USABLE_SERIES) is at least `min_snr_db`; `usable_series=CHANNELS` judges all four
    recorded channels.  Steps: the recording's and the steps' checks (`_check_steps`), one harmonic fit
    per step (`_fit_step`), the transmissibilities T = X_1/X_1,wl and their σ, and the usable flags.

    InputError (naming f"{where}:/steps/<name>"): a missing channel, NaN samples, duplicate frequencies,
    a frequency at/above Nyquist or with fewer than 2 cycles in the step, a left wheel that is not driven.
    """
    where = where or rec.source
    names, wheres, freqs, order = _check_steps(rec, where)
    fs = float(rec.sample_rate_Hz)
    idx = [rec.channels.index(c) for c in CHANNELS]
    n_st = len(rec.steps)
    fund = np.empty((n_st, len(SERIES)), complex)
    noise = np.empty((n_st, len(SERIES)))
    snr_db = np.empty_like(noise)
    thd, thd_odd, thd_even = np.empty_like(noise), np.empty_like(noise), np.empty_like(noise)
    n_samp = np.empty(n_st, int)
    problems = [""] * n_st
    with blas_single_thread():
        for i, st in enumerate(rec.steps):
            hf, n_samp[i] = _fit_step(rec, st, wheres[i], freqs[i], idx, n_harmonics)
            fund[i], noise[i], snr_db[i] = hf.X[0], hf.noise_std, hf.snr_db
            thd[i], thd_odd[i], thd_even[i] = hf.thd, hf.thd_odd, hf.thd_even
            problems[i] = tone_problem(hf, fs, SERIES) or ""

    omega = hz_to_rad(freqs)
    x_in = fund[:, 2]
    se = noise * np.sqrt(2.0 / n_samp)[:, None]
    trans, sig = {}, {}
    for nm in OUTPUTS:
        j = SERIES.index(nm)
        T = fund[:, j] / x_in
        trans[nm] = T
        sig[nm] = np.sqrt(se[:, j] ** 2 + np.abs(T) ** 2 * se[:, 2] ** 2) / np.abs(x_in)
    unknown = [nm for nm in usable_series if nm not in SERIES]
    if unknown:
        raise ValueError(f"usable_series: unknown series {unknown} (known: {SERIES})")
    cols = [SERIES.index(nm) for nm in usable_series]
    usable = np.all(snr_db[:, cols] >= min_snr_db, axis=1) & ~np.array([bool(p) for p in problems])
    o = order
    pnames, pres = _pressures(rec, wheres, freqs, n_harmonics, x_in, se[:, 2], o)
    return SteppedSineResult(
        source=where, step_names=[names[k] for k in o], frequency_hz=freqs[o], omega=omega[o],
        amplitude_m=np.array([float(rec.steps[k].amplitude_m) for k in o]),
        wheel_right=trans["wheel_right"][o], bounce=trans["bounce"][o], roll=trans["roll"][o],
        sigma_wheel_right=sig["wheel_right"][o], sigma_bounce=sig["bounce"][o], sigma_roll=sig["roll"][o],
        wheel_left_disp_m=np.abs(x_in[o]) / omega[o] ** 2, fundamental=fund[o], noise_std=noise[o],
        n_samples=n_samp[o], snr_db=snr_db[o], thd=thd[o], thd_odd=thd_odd[o], thd_even=thd_even[o],
        usable=usable[o], problems=[problems[k] for k in o], min_snr_db=float(min_snr_db),
        usable_series=tuple(usable_series), pressure_names=pnames, **pres)


def _pressures(rec: Recording, wheres: list[str], freqs: np.ndarray, n_harmonics: int, x_in: np.ndarray,
               se_in: np.ndarray, order: np.ndarray) -> tuple[tuple[str, ...], dict]:
    """The pressure channels' transmissibilities T_p = −ω² X_p/X_wl, their σ and mean pressures, in the
    steps' sorted `order` (none recorded: no names, no arrays).  InputError for NaN pressure samples."""
    names = tuple(nm for nm in PRESSURES if rec.has(nm))
    if not names:
        return (), {}
    idx = [rec.channels.index(nm) for nm in names]
    fs = float(rec.sample_rate_Hz)
    n_st = len(rec.steps)
    k = len(names)
    X, se, mean = np.empty((n_st, k), complex), np.empty((n_st, k)), np.empty((n_st, k))
    for i, st in enumerate(rec.steps):
        p = np.asarray(st.acceleration, dtype=float)[:, idx]
        if not np.all(np.isfinite(p)):
            c = names[int(np.nonzero((~np.isfinite(p)).any(axis=0))[0][0])]
            raise InputError(wheres[i], f"NaN/inf samples in channel {c}")
        hf = harmonic_fit(p, fs, freqs[i], n_harmonics)
        X[i], se[i] = hf.X[0], hf.amplitude_se
        mean[i] = hf.offset + hf.drift * (len(p) - 1) / (2.0 * fs)  # the fitted line at mid-record
    w2 = hz_to_rad(freqs)[:, None] ** 2
    T = -w2 * X / x_in[:, None]
    sig = np.sqrt((w2 * se) ** 2 + np.abs(T) ** 2 * se_in[:, None] ** 2) / np.abs(x_in)[:, None]
    return names, {"pressure": T[order], "sigma_pressure": sig[order], "pressure_mean": mean[order]}


def _check_steps(rec: Recording, where: str) -> tuple[list[str], list[str], np.ndarray, np.ndarray]:
    """The steps' names, where each is named in errors, their frequencies and the order that sorts them;
    InputError for a recording that is no stepped sine, a missing channel, no steps, a bad sensor offset,
    a frequency not positive or at/above Nyquist, a negative amplitude, or two steps at one frequency."""
    if rec.kind != "stepped-sine":
        raise InputError(where, f"not a stepped-sine recording (kind = {rec.kind!r})")
    for ch in CHANNELS:
        if not rec.has(ch):
            raise InputError(where, f"missing channel {ch} (a stepped-sine recording needs "
                                    f"{', '.join(CHANNELS)})")
    if not rec.steps:
        raise InputError(where, "no steps in /steps")
    if not rec.sprung_sensor_offset_m > 0:
        raise InputError(where, f"sprung_sensor_offset_m = {rec.sprung_sensor_offset_m} must be > 0")
    fs = float(rec.sample_rate_Hz)
    names = [st.name or f"{i:03d}" for i, st in enumerate(rec.steps)]
    wheres = [f"{where}:/steps/{nm}" for nm in names]
    freqs = np.array([float(st.frequency_hz) for st in rec.steps])
    for i, st in enumerate(rec.steps):
        f = freqs[i]
        if not (math.isfinite(f) and f > 0):
            raise InputError(wheres[i], f"frequency_Hz = {f} must be positive")
        if not f < fs / 2.0:
            raise InputError(wheres[i], f"frequency {f:g} Hz is outside the data: at or above Nyquist "
                                        f"({fs / 2.0:g} Hz)")
        if not (math.isfinite(float(st.amplitude_m)) and st.amplitude_m >= 0):
            raise InputError(wheres[i], f"amplitude_m = {st.amplitude_m} must be ≥ 0")
    order = np.argsort(freqs, kind="stable")
    fsorted = freqs[order]
    dup = np.nonzero(np.isclose(np.diff(fsorted), 0.0, atol=1e-9 * max(1.0, float(fsorted[-1]))))[0]
    if len(dup):
        a, b = order[dup[0]], order[dup[0] + 1]
        a, b = min(a, b), max(a, b)
        raise InputError(wheres[b], f"duplicate frequency {freqs[b]:g} Hz (also step {names[a]})")
    return names, wheres, freqs, order


def _fit_step(rec: Recording, st, where: str, freq: float, idx: list[int],
              n_harmonics: int) -> tuple[HarmonicFit, int]:
    """The harmonic fit of one step over the four channels, bounce and roll, and its number of samples;
    InputError for a bad shape, NaN samples, fewer than MIN_CYCLES cycles or a left wheel not driven."""
    fs = float(rec.sample_rate_Hz)
    data = np.asarray(st.acceleration, dtype=float)
    if data.ndim != 2 or data.shape[1] != len(rec.channels):
        raise InputError(where, f"acceleration has shape {data.shape}, expected (n, {len(rec.channels)})")
    raw = data[:, idx]
    bad = ~np.isfinite(raw)
    if bad.any():
        c = CHANNELS[int(np.nonzero(bad.any(axis=0))[0][0])]
        raise InputError(where, f"{int(bad.sum())} NaN/inf samples (first in channel {c})")
    n = len(raw)
    cycles = n * freq / fs
    if cycles < MIN_CYCLES:
        raise InputError(where, f"frequency {freq:g} Hz is outside the data: the step holds "
                                f"{cycles:.3g} cycles ({n} samples), need ≥ {MIN_CYCLES:g}")
    b, r = rec.bounce_roll(data)
    try:
        hf = harmonic_fit(np.column_stack([raw, b, r]), fs, freq, n_harmonics)
    except ValueError as exc:
        raise InputError(where, str(exc)) from None
    # the driven wheel must move: compare with the nominal ω²·amplitude, or with its own noise
    x_wl = abs(hf.X[0][2])
    expected = hz_to_rad(freq) ** 2 * float(st.amplitude_m)
    floor = NO_DRIVE_FRACTION * expected if expected > 0 else 5.0 * hf.amplitude_se[2]
    if not x_wl > floor:
        raise InputError(where, f"the left wheel is not driven: its fundamental is {x_wl:.3g} m/s², "
                                f"expected ~{expected:.3g} m/s² (amplitude_m = {st.amplitude_m:g} m at "
                                f"{freq:g} Hz)")
    return hf, n
