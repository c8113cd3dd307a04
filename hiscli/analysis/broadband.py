r"""Broadband (random or chirp) runs to transmissibilities: H1 and H2 FRF estimates with coherence.

Each run drives the left wheel; the `drive` channel (actuator displacement d, m) is the reference, taken as
its acceleration by the central second difference r[n] = fs² (d[n+1] − 2 d[n] + d[n−1]), whose response
D(ω) = −(2 fs sin(ω/2fs))² is known exactly.  (The reference must have the spectral shape of the responses:
against d itself the responses' ω² changes by a factor 2.25 across the Hann main lobe at 0.5 Hz with
Δf = 0.25 Hz, and the estimates came out 25–47 % high there.)  For every response series c (the
accelerations wheel_left, wheel_right, bounce = (sl + sr)/2 and roll = (sl − sr)/(2·offset),
`Recording.bounce_roll`) Welch's method (`scipy.signal.csd`/`welch`, Hann segments of `nperseg` = fs/Δf
samples, 50 % overlap, constant detrend per segment) gives the auto- and cross-spectra, pooled over
segments and runs, and

    H1_c = S_rc / S_rr,    H2_c = S_cc / S_cr,    γ²_c = |S_rc|² / (S_rr S_cc).

A chirp is a deterministic transient, not a stationary signal: in 4-s segments the response to the
sweep's earlier frequencies rings into later segments and the segment estimates are biased (by up to
×2 near the body modes on the virtual rig).  A chirp run, which starts and ends at rest as swept-sine
tests are recorded, is therefore transformed whole (`method="transient"`, the default for chirps: one
rectangular-window DFT per run, exact for a transient that is captured whole) and its spectra are averaged
over the n_d DFT lines within ±Δf/2 of each bin centre k·Δf and over runs.  `method="welch"` forces
segments for every run (the default for random runs).

The transmissibilities of the contract (as the stepped-sine processing: relative to the left wheel, roll
in rad/m) are the ratio of two FRFs against the same reference,

    T_c = H_c / H_wl     (c = wheel_right, bounce, roll),

where D(ω) and any gain or lag of the drive sensor cancel.  The ratio is used rather than an FRF against
the wheel_left accelerometer directly: H1 is unbiased by noise on its output but biased low by noise on
its input, and the wheel_left acceleration is small at low frequency (ω²|d|) where its noise matters; the
drive-noise bias factor S_rr/(S_rr + S_nn) is the same in H_c and H_wl and cancels.  `drive_gain`
= H_wl·D(ω)/(−ω²) (left-wheel displacement per drive displacement, 1 on a stiff actuator) is reported as
a check.

Random error (Bendat & Piersol, Random Data, eq. 9.90): σ_|H|/|H| ≈ sqrt((1 − γ²)/(2 n_d γ²)), n_d the
number of averages, here the segments pooled over runs corrected for the overlap of Hann windows at 50 %
(Welch 1967: n_d = n_seg/(1 + 2·0.167²), ≈ 0.95 n_seg).  For the ratio the two relative errors add in
quadrature: σ_|T| = |T| sqrt(ε_c² + ε_wl²).

Frequencies are the Welch bins f = k·Δf inside the excited band (the union of the runs' band_Hz).  Bins
where the drive-to-wheel_left coherence is below `min_drive_coherence` (100/101: a 20 dB signal-to-noise
ratio in the bin, the stepped-sine rule for the drive) are dropped and listed: the denominator of every T
is poorly measured there (on the virtual rig, below ~1 Hz where the wheel acceleration ω²|d| is small).  An
output with γ² below `min_coherence` is kept but flagged in `low_coherence` (weight 0 in Eq. 8): a sprung
sensor passes through an antiresonance where bounce or roll vanishes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import signal

from hiscli.analysis.stepped_sine import OUTPUTS, frf_columns
from hiscli.config.setup import RESPONSES
from hiscli.errors import InputError
from hiscli.io.types import CHANNELS, Recording

SERIES = RESPONSES  # response series, against the drive
FINEST_RESOLUTION_HZ = 1.0 / 32.0  # default bin spacing Δf (32-s segments) ...
MIN_SEGMENT_FRACTION = 4.0  # ... or 4/T for the shortest run of T seconds (about 7 half-overlapping segments)
DEFAULT_MIN_COHERENCE = 0.5  # an output below it: weight 0 in Eq. 8 (flagged)
# the reference (drive -> wheel_left) below it: the bin is dropped.  γ² = SNR/(1 + SNR) with SNR = 100
# (20 dB), the threshold the stepped-sine processing puts on the drive channel (USABLE_SERIES).
DEFAULT_MIN_DRIVE_COHERENCE = 100.0 / 101.0
HANN_50_OVERLAP_CORRELATION = 0.167  # ρ of Hann segments overlapping by half (Welch 1967)


@dataclass
class SpectralEstimate:
    """H1, H2 and coherence of outputs y (n, m) against one input x, pooled over records."""

    frequency_hz: np.ndarray
    h1: np.ndarray  # (n_f, m) complex
    h2: np.ndarray  # (n_f, m) complex
    coherence: np.ndarray  # (n_f, m) γ²
    n_averages: float | np.ndarray  # n_d (overlap-corrected segments, or DFT lines per bin)

    def relative_sigma(self) -> np.ndarray:
        """σ_|H|/|H| ≈ sqrt((1 − γ²)/(2 n_d γ²)) (Bendat & Piersol eq. 9.90); inf where γ² = 0."""
        g2 = np.clip(self.coherence, 0.0, 1.0)
        n_d = np.broadcast_to(np.asarray(self.n_averages, dtype=float), g2.shape[:1])[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.sqrt((1.0 - g2) / (2.0 * n_d * g2))


def transient_estimate(records: list[tuple[np.ndarray, np.ndarray]], fs: float,
                       resolution_hz: float) -> SpectralEstimate:
    """H1/H2/γ² from whole-record DFTs (rectangular window), spectra summed over the DFT lines within
    ±Δf/2 of each bin centre k·Δf and over records; n_d is the number of lines summed (per bin)."""
    nb = int(math.floor(fs / 2.0 / resolution_hz)) + 1
    m = records[0][1].shape[1]
    sxx, syy = np.zeros(nb), np.zeros((nb, m))
    sxy = np.zeros((nb, m), complex)
    count = np.zeros(nb)
    for x, y in records:
        X, Y = np.fft.rfft(x - x.mean()), np.fft.rfft(y - y.mean(axis=0), axis=0)
        f = np.fft.rfftfreq(x.size, 1.0 / fs)
        k = np.floor(f / resolution_hz + 0.5).astype(int)
        ok = k < nb
        np.add.at(sxx, k[ok], np.abs(X[ok]) ** 2)
        np.add.at(sxy, k[ok], np.conj(X[ok])[:, None] * Y[ok])
        np.add.at(syy, k[ok], np.abs(Y[ok]) ** 2)
        np.add.at(count, k[ok], 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        h1 = sxy / sxx[:, None]
        h2 = syy / np.conj(sxy)
        g2 = np.abs(sxy) ** 2 / (sxx[:, None] * syy)
    return SpectralEstimate(np.arange(nb) * resolution_hz, h1, h2, np.nan_to_num(g2), count)


def spectral_estimate(records: list[tuple[np.ndarray, np.ndarray]], fs: float, nperseg: int,
                      noverlap: int | None = None) -> SpectralEstimate:
    """H1/H2/γ² from records [(x (n,), y (n, m)), ...]; spectra averaged over all segments of all records.

    Per record, `scipy.signal.csd`/`welch` (Hann, `noverlap` default nperseg/2, constant detrend) give the
    segment-averaged spectra; records are pooled weighted by their number of segments."""
    noverlap = nperseg // 2 if noverlap is None else noverlap
    kw = dict(fs=fs, window="hann", nperseg=nperseg, noverlap=noverlap, detrend="constant", axis=0)
    sxx = sxy = syy = 0.0
    n_seg = 0
    f = None
    for x, y in records:
        if x.size < nperseg:
            raise ValueError(f"record of {x.size} samples is shorter than one segment ({nperseg})")
        k = 1 + (x.size - nperseg) // (nperseg - noverlap)
        f, pxx = signal.welch(x, **kw)
        _, pxy = signal.csd(x[:, None], y, **kw)
        _, pyy = signal.welch(y, **kw)
        sxx, sxy, syy = sxx + k * pxx, sxy + k * pxy, syy + k * pyy
        n_seg += k
    sxx, sxy, syy = sxx[:, None] / n_seg, sxy / n_seg, syy / n_seg
    with np.errstate(divide="ignore", invalid="ignore"):
        h1 = sxy / sxx
        h2 = syy / np.conj(sxy)
        g2 = np.abs(sxy) ** 2 / (sxx * syy)
    rho = HANN_50_OVERLAP_CORRELATION if noverlap == nperseg // 2 else 0.0
    n_eff = n_seg / (1.0 + 2.0 * rho**2) if n_seg > 1 else 1.0
    return SpectralEstimate(f, h1, h2, np.nan_to_num(g2), float(n_eff))


@dataclass
class BroadbandResult:
    """Transmissibilities relative to the left wheel from a broadband recording (module docstring).

    Arrays over the kept frequencies: `frequency_hz`, `omega`; complex H1-based `wheel_right`, `bounce`,
    `roll` (roll rad/m) and their H2-based `*_h2`; `sigma_*` (σ of |T| from the coherence); `coherence`
    (n, 4) γ² of SERIES against the drive; `low_coherence` (n, 3) γ² of an output below `min_coherence`;
    `drive_gain` (complex left-wheel/drive displacement).  `dropped_hz`: bins of the band dropped for a
    drive-to-wheel_left γ² below `min_drive_coherence`."""

    source: str
    frequency_hz: np.ndarray
    omega: np.ndarray
    wheel_right: np.ndarray
    bounce: np.ndarray
    roll: np.ndarray
    wheel_right_h2: np.ndarray
    bounce_h2: np.ndarray
    roll_h2: np.ndarray
    sigma_wheel_right: np.ndarray
    sigma_bounce: np.ndarray
    sigma_roll: np.ndarray
    coherence: np.ndarray
    low_coherence: np.ndarray
    drive_gain: np.ndarray
    n_averages: np.ndarray  # n_d per frequency
    resolution_hz: float
    band_hz: tuple[float, float]
    amplitude_m: float  # equivalent sine amplitude of the drive: √2·RMS (random), the peak (chirp)
    excitations: list[str]
    dropped_hz: np.ndarray
    method: str = "welch"
    min_coherence: float = DEFAULT_MIN_COHERENCE
    min_drive_coherence: float = DEFAULT_MIN_DRIVE_COHERENCE
    channels_used: tuple[str, ...] = (*CHANNELS, "drive")
    series: tuple[str, ...] = SERIES

    def transmissibility(self, name: str) -> np.ndarray:
        return getattr(self, name)

    def sigma(self) -> np.ndarray:
        """(n, 3) σ of |T| for wheel_right, bounce, roll."""
        return np.column_stack([getattr(self, f"sigma_{c}") for c in OUTPUTS])

    def summary(self) -> dict:
        """How it was estimated (method, Δf, n_d), the coherence range and the dropped or flagged bins."""
        return {"method": f"H1 against the drive ({self.method})", "resolution_Hz": self.resolution_hz,
                "n_averages": [float(self.n_averages.min()), float(self.n_averages.max())],
                "band_Hz": list(self.band_hz), "excitations": sorted(set(self.excitations)),
                "n_frequencies": int(self.frequency_hz.size), "min_coherence": self.min_coherence,
                "min_drive_coherence": self.min_drive_coherence,
                "coherence_min": {s: float(self.coherence[:, j].min()) for j, s in enumerate(self.series)},
                "coherence_median": {s: float(np.median(self.coherence[:, j]))
                                     for j, s in enumerate(self.series)},
                "dropped_Hz": self.dropped_hz.tolist(),
                "low_coherence_Hz": {nm: self.frequency_hz[self.low_coherence[:, j]].tolist()
                                     for j, nm in enumerate(OUTPUTS)},
                "channels_used": list(self.channels_used)}

    def table(self) -> pd.DataFrame:
        """One row per frequency: |T| (frequency_Hz, wheel_right, bounce, roll as in the CSV format), phases
        (deg), σ of |T|, H2 magnitudes, coherence per series, the drive gain and low-coherence flags."""
        cols: dict[str, object] = {"frequency_Hz": self.frequency_hz}
        cols.update(frf_columns(self))
        for nm in OUTPUTS:
            cols[f"{nm}_h2"] = np.abs(getattr(self, f"{nm}_h2"))
        for j, s in enumerate(self.series):
            cols[f"coherence_{s}"] = self.coherence[:, j]
        cols["n_averages"] = self.n_averages
        cols["drive_gain"] = np.abs(self.drive_gain)
        cols["drive_gain_phase_deg"] = np.degrees(np.angle(self.drive_gain))
        for j, nm in enumerate(OUTPUTS):
            cols[f"low_coherence_{nm}"] = self.low_coherence[:, j]
        return pd.DataFrame(cols)


def default_resolution(rec: Recording) -> float:
    """Δf = max(1/32 Hz, 4/T_min), T_min the shortest run (s): about 7 half-overlapping segments per run.

    The resolution bias of a Hann estimate grows as (Δf/B)² for a mode of half-power bandwidth B, and
    the virtual rig has a light mode near 3.5 Hz (B ≈ 0.15 Hz).  Theory 2 k_v from 4 random runs
    (mass config 4, 20 bar) against the stepped-sine value on the same rig: +4.5 % at Δf = 0.25 Hz (60-s
    runs); +0.4 % at 1/15 Hz and −0.2 % at 1/30 Hz (120-s runs); the whole-run (transient) estimate of 4
    chirps of 60 s: −0.15 % at 1/15 Hz."""
    t_min = min(r.acceleration.shape[0] for r in rec.runs) / float(rec.sample_rate_Hz)
    return max(FINEST_RESOLUTION_HZ, MIN_SEGMENT_FRACTION / t_min)


def process_broadband(rec: Recording, where: str = "", *, resolution_hz: float | None = None,
                      min_coherence: float = DEFAULT_MIN_COHERENCE,
                      min_drive_coherence: float = DEFAULT_MIN_DRIVE_COHERENCE,
                      method: str | None = None) -> BroadbandResult:
    """H1/H2 transmissibilities, coherence and σ of every kept frequency (see the module docstring).

    `method`: "welch" or "transient"; default "transient" when every run is a chirp, else "welch".
    `resolution_hz`: the bin spacing Δf (default `default_resolution`).

    InputError (naming `where`): not broadband, a missing channel, a run shorter than one segment
    (1/resolution_hz s), no frequency left in the band."""
    where = where or rec.source
    if rec.kind != "broadband":
        raise InputError(where, f"not a broadband recording (kind = {rec.kind!r})")
    for ch in (*CHANNELS, "drive"):
        if not rec.has(ch):
            raise InputError(where, f"missing channel {ch} (a broadband recording needs "
                                    f"{', '.join(CHANNELS)} and drive)")
    if not rec.runs:
        raise InputError(where, "no runs in /runs")
    if resolution_hz is None:
        resolution_hz = default_resolution(rec)
    if not (math.isfinite(resolution_hz) and resolution_hz > 0):
        raise InputError("--resolution", f"{resolution_hz:g} Hz must be finite and > 0")
    if method is None:
        method = "transient" if all(r.excitation == "chirp" for r in rec.runs) else "welch"
    if method not in ("welch", "transient"):
        raise ValueError(f"method {method!r}: expected welch or transient")
    fs = float(rec.sample_rate_Hz)
    nperseg = int(round(fs / resolution_hz))
    records = []
    for run in rec.runs:
        data = np.asarray(run.acceleration, dtype=float)
        if data.shape[0] < nperseg:
            raise InputError(f"{where}:/runs/{run.name}", f"holds {data.shape[0] / fs:g} s, shorter than one "
                                                          f"segment of {nperseg / fs:g} s (1/resolution)")
        b, r = rec.bounce_roll(data)
        y = np.column_stack([rec.channel(data, "wheel_left"), rec.channel(data, "wheel_right"), b, r])
        d = rec.channel(data, "drive")
        records.append((fs**2 * (d[2:] - 2.0 * d[1:-1] + d[:-2]), y[1:-1]))
    if method == "welch":
        est = spectral_estimate(records, fs, nperseg)
    else:
        est = transient_estimate(records, fs, fs / nperseg)
    lo = min(r.band_hz[0] for r in rec.runs)
    hi = max(r.band_hz[1] for r in rec.runs)
    tol = 1e-9 * hi
    in_band = (est.frequency_hz >= lo - tol) & (est.frequency_hz <= hi + tol) & (est.frequency_hz > 0)
    g2 = est.coherence
    keep = in_band & (g2[:, 0] >= min_drive_coherence) & np.all(np.isfinite(est.h1), axis=1)
    dropped = est.frequency_hz[in_band & ~keep]
    if not keep.any():
        raise InputError(where, f"no frequency in the band {lo:g}–{hi:g} Hz has a drive-to-wheel_left "
                                f"coherence ≥ {min_drive_coherence:.4g}")
    f = est.frequency_hz[keep]
    omega = 2.0 * np.pi * f
    h1, h2, g2 = est.h1[keep], est.h2[keep], g2[keep]
    rel = est.relative_sigma()[keep]
    n_d = np.broadcast_to(np.asarray(est.n_averages, dtype=float), keep.shape)[keep]
    T1 = h1[:, 1:] / h1[:, :1]
    T2 = h2[:, 1:] / h2[:, :1]
    sig = np.abs(T1) * np.sqrt(rel[:, 1:] ** 2 + rel[:, :1] ** 2)
    amps = [r.amplitude_m * (math.sqrt(2.0) if r.excitation == "random" else 1.0) for r in rec.runs]
    return BroadbandResult(
        source=where, frequency_hz=f, omega=omega, wheel_right=T1[:, 0], bounce=T1[:, 1], roll=T1[:, 2],
        wheel_right_h2=T2[:, 0], bounce_h2=T2[:, 1], roll_h2=T2[:, 2], sigma_wheel_right=sig[:, 0],
        sigma_bounce=sig[:, 1], sigma_roll=sig[:, 2], coherence=g2, low_coherence=g2[:, 1:] < min_coherence,
        drive_gain=h1[:, 0] * (2.0 * fs * np.sin(omega / (2.0 * fs))) ** 2 / omega**2, n_averages=n_d,
        resolution_hz=fs / nperseg,
        band_hz=(lo, hi), amplitude_m=float(np.median(amps)), excitations=[r.excitation for r in rec.runs],
        dropped_hz=dropped, method=method, min_coherence=float(min_coherence),
        min_drive_coherence=float(min_drive_coherence))


MAX_RELATIVE_ERROR = 0.05  # σ_|T|/|T| up to which a bin keeps the paper's weight 1 in Eq. 8


def eq8_weights(magnitude: np.ndarray, sigma: np.ndarray, low_coherence: np.ndarray | None = None,
                max_relative_error: float = MAX_RELATIVE_ERROR) -> np.ndarray:
    """Weights (n, 3) of the Eq. 8 terms of estimated transmissibilities, from the coherence-based σ:

        w = min(1, (e_max / e)²),   e = σ_|T|/|T|,   e_max = `max_relative_error` (5 %),

    and w = 0 where the output's coherence is below the threshold (`low_coherence`).  A bin measured to
    better than e_max keeps the paper's weight 1 (Eq. 8 as printed, so well-measured data fit as stepped
    sines do); a noisier one counts as the inverse of its variance relative to an e_max bin."""
    magnitude, sigma = np.asarray(magnitude, dtype=float), np.asarray(sigma, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        e = sigma / magnitude
        w = np.minimum(1.0, (max_relative_error / e) ** 2)
    w = np.where(np.isnan(w), 0.0, w)  # e = 0 gives w = 1 (inf clipped); a non-finite σ gives 0
    if low_coherence is not None:
        w[np.asarray(low_coherence, bool)] = 0.0
    return w
