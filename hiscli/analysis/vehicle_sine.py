r"""Stepped-sine transmissibilities of a vehicle on a post rig (recording format version 3).

Each step moves the posts as g_i × the reference displacement r(t) (its `drive_pattern`, g_i the gains).
One harmonic fit per step (`stepped_sine.harmonic_fit`, with its noise estimates and single-tone gate)
over the body, wheel and driven posts' channels gives complex fundamentals X and their standard errors
σ_X = σ·sqrt(2/n).  The reference is the least-squares fit of the driven posts' displacements d_i = g_i r,

    X_r = Σ g_i X_d,i / Σ g_i²,      σ_r = sqrt(Σ g_i² σ_d,i²) / Σ g_i²,

the body's bounce, roll and pitch accelerations come from the body channels by the stations' positions
(`analysis.body.body_motion`, q = L X_b, σ_q = sqrt(Σ_i L_qi² σ_b,i²)), and every output against the
reference displacement (accelerations over −ω² X_r) is

    T_o = X_o / (−ω² X_r)      (bounce, wheel_<station>: m/m; roll, pitch: rad/m),
    σ_|T_o| = sqrt(σ_o² + |T_o|² ω⁴ σ_r²) / (ω² |X_r|).

The outputs of one step share errors (the reference's, and the body channels' through L), so each step
also has the covariance of its |T|: every channel's error e_c is circular with variance σ_c² per quadrature,
d|T_o| = Re(Σ_c α_oc e_c) with α_oc = (T̄_o/|T_o|) M_oc / D for an output channel (M = L for the body,
1 for a wheel) and α_o,d_i = |T_o| ω² g_i / (Σ g² D) for a driven post, D = −ω² X_r, and

    Cov(|T_o|, |T_o'|) = Σ_c σ_c² Re(α_oc ᾱ_o'c)      (its diagonal is σ_|T_o|²).

A step is usable when the SNR of every driven post's fundamental is ≥ 20 dB and it holds one tone.
`vehicle_frf` makes the one measured-FRF type (`FRFData`, its columns named by `names`) of the result,
with the outputs the drive does not excite left out (`excited_outputs`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from hiscli.analysis.body import body_motion, rigid_body_matrix
from hiscli.analysis.decay import blas_single_thread
from hiscli.analysis.frf import FRFData
from hiscli.analysis.stepped_sine import (
    DEFAULT_MIN_SNR_DB,
    NO_DRIVE_FRACTION,
    harmonic_fit,
    tone_problem,
)
from hiscli.errors import InputError
from hiscli.io.vehicle_format import VehicleRecording, pattern_name
from hiscli.units import hz_to_rad

BODY_OUTPUTS = ("bounce", "roll", "pitch")
MIN_OUTPUT_SNR = 5.0  # an output whose median |T|/σ is below this is noise only (`excited_outputs`)


@dataclass
class VehicleSweepResult:
    """Every step of a version-3 stepped-sine recording, sorted by frequency.

    `T` (n_steps, k) complex and `sigma` (n_steps, k) over `names` (bounce, roll[, pitch], then
    wheel_<station> for each wheel channel); `reference_m` the measured reference amplitude |X_r|/ω²;
    `drive_patterns` each step's gains; `drive_snr_db` the lowest SNR of a driven post; `body_residual`
    the body channels' non-rigid part, |X_b − A q| / |X_b|."""

    source: str
    step_names: list[str]
    frequency_hz: np.ndarray
    amplitude_m: np.ndarray
    names: tuple[str, ...]
    T: np.ndarray
    sigma: np.ndarray
    reference_m: np.ndarray
    drive_patterns: list[dict[str, float]]
    drive_snr_db: np.ndarray
    body_residual: np.ndarray
    covariance: np.ndarray  # (n_steps, k, k): of the |T| of one step (module docstring)
    usable: np.ndarray
    problems: list[str]
    min_snr_db: float = DEFAULT_MIN_SNR_DB

    @property
    def omega(self) -> np.ndarray:
        return hz_to_rad(self.frequency_hz)

    def step_problems(self) -> list[str]:
        """Per step: "" for a usable step, else why not."""
        return [p or ("" if ok else f"SNR of a driven post below {self.min_snr_db:g} dB ({snr:.3g} dB)")
                for p, ok, snr in zip(self.problems, self.usable, self.drive_snr_db, strict=True)]

    def table(self) -> pd.DataFrame:
        cols: dict[str, object] = {"step": self.step_names, "frequency_Hz": self.frequency_hz}
        for j, nm in enumerate(self.names):
            cols[nm] = np.abs(self.T[:, j])
            cols[f"{nm}_phase_deg"] = np.degrees(np.angle(self.T[:, j]))
            cols[f"{nm}_std"] = self.sigma[:, j]
        cols |= {"amplitude_m": self.amplitude_m, "reference_m": self.reference_m,
                 "drive_snr_dB": self.drive_snr_db, "body_residual": self.body_residual,
                 "usable": self.usable, "problem": self.step_problems()}
        return pd.DataFrame(cols)


def process_vehicle_sweep(rec: VehicleRecording, positions: Mapping[str, tuple[float, float]], *,
                          pitch: bool | None = None, where: str = "", n_harmonics: int = 5,
                          min_snr_db: float = DEFAULT_MIN_SNR_DB) -> VehicleSweepResult:
    """Transmissibilities of every step against its drive pattern's reference (module docstring).

    `positions`: each station's (x, y) relative to the c.g. (`io.vehicle_format.station_positions`);
    `pitch`: fit the body's pitch (None: where the body channels resolve it).  InputError (naming the
    file or f"{where}:/steps/<name>"): not a stepped sine, stations the positions do not know, body channels
    that cannot give the body's motion, two steps of one pattern at one frequency, posts not driven."""
    where = where or rec.source
    if not isinstance(rec, VehicleRecording) or rec.kind != "stepped-sine":
        raise InputError(where, "not a stepped-sine vehicle recording (format version 3)")
    unknown = [s for s in rec.stations if s not in positions]
    if unknown:
        raise InputError(where, f"root attribute stations names {unknown[0]!r}, not a station of the vehicle "
                                f"config ({', '.join(positions)})")
    bodies, wheels = rec.stations_with("body"), rec.stations_with("wheel")
    probe = body_motion(np.zeros(len(bodies)), bodies, positions, pitch=pitch, where=where)
    has_pitch = probe.pitch is not None
    L = np.linalg.pinv(rigid_body_matrix(bodies, positions, has_pitch))
    names = (*BODY_OUTPUTS[:2 + has_pitch], *(f"wheel_{s}" for s in wheels))
    order = _order(rec, where)
    rows = []
    with blas_single_thread():
        for k in order:
            rows.append(_step(rec, rec.steps[k], f"{where}:/steps/{_name(rec, k)}", bodies, wheels, positions,
                              has_pitch, L, n_harmonics))
    T, cov, ref, snr, resid, probs = (np.array([r[i] for r in rows]) for i in range(6))
    cov = cov.reshape(len(order), len(names), len(names))
    sig = np.sqrt(np.einsum("nkk->nk", cov))
    usable = (snr >= min_snr_db) & (probs == "")
    return VehicleSweepResult(
        source=where, step_names=[_name(rec, k) for k in order],
        frequency_hz=np.array([rec.steps[k].frequency_hz for k in order], dtype=float),
        amplitude_m=np.array([rec.steps[k].amplitude_m for k in order], dtype=float), names=names,
        T=T.reshape(len(order), len(names)), sigma=sig.reshape(len(order), len(names)),
        reference_m=ref, drive_patterns=[dict(rec.steps[k].drive_pattern) for k in order],
        drive_snr_db=snr, body_residual=resid, covariance=cov, usable=usable,
        problems=[str(p) for p in probs],
        min_snr_db=float(min_snr_db))


def _name(rec: VehicleRecording, k: int) -> str:
    return rec.steps[k].name or f"{k:03d}"


def _order(rec: VehicleRecording, where: str) -> list[int]:
    """The steps by frequency; InputError for no steps or two steps of one pattern at one frequency."""
    if not rec.steps:
        raise InputError(where, "no steps in /steps")
    order = sorted(range(len(rec.steps)), key=lambda k: rec.steps[k].frequency_hz)
    seen: dict[tuple, int] = {}
    for k in order:
        st = rec.steps[k]
        key = (round(float(st.frequency_hz), 9), tuple(sorted(st.drive_pattern.items())))
        if key in seen:
            raise InputError(f"{where}:/steps/{_name(rec, k)}", f"duplicate frequency {st.frequency_hz:g} Hz "
                             f"of the same drive pattern (also step {_name(rec, seen[key])})")
        seen[key] = k
    return order


def _step(rec, st, where: str, bodies, wheels, positions, has_pitch: bool, L: np.ndarray,
          n_harmonics: int) -> tuple:
    """One step: (T (k,), Cov |T| (k, k), reference amplitude m, lowest drive SNR dB, body residual,
    problem)."""
    fs, f = float(rec.sample_rate_Hz), float(st.frequency_hz)
    driven = list(st.drive_pattern)
    g = np.array([st.drive_pattern[s] for s in driven])
    chans = ([f"body_{s}" for s in bodies] + [f"wheel_{s}" for s in wheels] + [f"drive_{s}" for s in driven])
    data = np.asarray(st.acceleration, dtype=float)[:, [rec.channels.index(c) for c in chans]]
    try:
        hf = harmonic_fit(data, fs, f, n_harmonics)
    except ValueError as exc:
        raise InputError(where, str(exc)) from None
    nb, nw = len(bodies), len(wheels)
    X, se = hf.X[0], hf.amplitude_se
    Xr = np.sum(g * X[nb + nw:]) / np.sum(g**2)
    if not abs(Xr) > NO_DRIVE_FRACTION * float(st.amplitude_m):
        raise InputError(where, f"the posts are not driven: the reference displacement's fundamental is "
                                f"{abs(Xr):.3g} m, expected ~{st.amplitude_m:g} m (amplitude_m)")
    Xb = X[:nb]
    q = L @ Xb
    resid = float(np.linalg.norm(Xb - rigid_body_matrix(bodies, positions, has_pitch) @ q)
                  / max(float(np.linalg.norm(Xb)), 1e-300))
    Xo = np.concatenate([q, X[nb:nb + nw]])
    w2 = hz_to_rad(f) ** 2
    D = -w2 * Xr
    T = Xo / D
    M = np.zeros((len(Xo), len(chans)))  # output amplitudes from the channels' (body: L; wheels: 1)
    M[:len(q), :nb] = L
    M[len(q):, nb:nb + nw] = np.eye(nw)
    u = np.conj(T) / np.maximum(np.abs(T), 1e-300)
    alpha = u[:, None] * M / D
    alpha[:, nb + nw:] = (np.abs(T) * w2)[:, None] * (g / (np.sum(g**2) * D))[None, :]
    cov = np.real((alpha * se**2) @ np.conj(alpha).T)
    snr = float(np.min(hf.snr_db[nb + nw:]))
    return T, cov, abs(Xr), snr, resid, tone_problem(hf, fs, tuple(chans)) or ""


def vehicle_frf(rec: VehicleRecording, result: VehicleSweepResult,
                positions: Mapping[str, tuple[float, float]], fmax_hz: float = 20.0,
                usable_only: bool = True) -> FRFData:
    """The measured transmissibilities of a processed sweep as `FRFData` (columns `names`), 0 < f ≤ fmax;
    its `arrangement` is the drive pattern's name (`pattern_name`), `mass_config` 0."""
    inband = result.frequency_hz <= fmax_hz + 1e-9
    keep = inband & (result.usable if usable_only else True)
    why = result.step_problems()
    excluded = [{"step": result.step_names[i], "frequency_Hz": float(result.frequency_hz[i]),
                 "problem": why[i]} for i in np.nonzero(inband)[0] if why[i] and usable_only]
    cols, dropped = excited_outputs(result, keep)
    excluded += dropped
    patterns = [p for p, k in zip(result.drive_patterns, keep, strict=True) if k]
    names = sorted({pattern_name(p, positions) for p in patterns}) or ["none"]
    pressures = rec.circuit_pressures_Pa or [float(rec.mean_pressure_Pa or 0.0)]
    amp = result.amplitude_m[keep]
    T = result.T[keep][:, cols]
    return FRFData(frequency_hz=result.frequency_hz[keep], magnitude=np.abs(T),
                   arrangement=" + ".join(names), mass_config=0, mean_pressure_Pa=float(np.mean(pressures)),
                   sigma=result.sigma[keep][:, cols], complex_values=T,
                   covariance=result.covariance[keep][:, cols][:, :, cols],
                   amplitude_m=float(np.median(amp)) if amp.size else None, source=rec.source,
                   synthetic=rec.synthetic, processed=result, excluded=excluded,
                   import_warnings=list(rec.attrs.get("import_warnings") or []),
                   names=tuple(result.names[j] for j in cols),
                   drive_patterns=patterns, vehicle_setup=replace(rec, steps=[], events=[], runs=[]))


def excited_outputs(result: VehicleSweepResult, keep: np.ndarray) -> tuple[list[int], list[dict]]:
    """The columns of the outputs the drive excites, and an `excluded` entry for each of the others.

    An output whose median |T|/σ over the kept steps is below `MIN_OUTPUT_SNR` is noise only (bounce and
    pitch of a symmetric car under a roll input): its |T| is then a Rayleigh variable, biased up by
    σ·sqrt(π/2) wherever the true T is 0, so Eq. 8 would fit the noise's bias.  It is left out."""
    cols, dropped = [], []
    for j, nm in enumerate(result.names):
        t, s = np.abs(result.T[keep, j]), result.sigma[keep, j]
        ratio = np.where(s > 0, t / np.where(s > 0, s, 1.0), np.where(t > 0, np.inf, 0.0))
        snr = float(np.median(ratio)) if ratio.size else 0.0
        if snr >= MIN_OUTPUT_SNR:
            cols.append(j)
        else:
            dropped.append({"output": nm, "problem": f"not excited by the drive: median |T|/sigma {snr:.3g} "
                                                     f"< {MIN_OUTPUT_SNR:g}, left out"})
    return cols, dropped


def load_vehicle_frf(path, positions: Mapping[str, tuple[float, float]], *, pitch: bool | None = None,
                     fmax_hz: float = 20.0, min_frequencies: int = 3) -> FRFData:
    """A version-3 stepped-sine .h5 recording, read, processed and made `FRFData`; InputError(path) for any
    other file or fewer than `min_frequencies` usable steps up to `fmax_hz`."""
    from hiscli.io.recording import read_recording

    src = str(path)
    rec = read_recording(path)
    if not isinstance(rec, VehicleRecording):
        raise InputError(src, f"is a format-version-{_version(rec)} half-car recording; a vehicle config "
                              "needs vehicle recordings (format version 3)")
    if rec.kind != "stepped-sine":
        raise InputError(src, f"is a {rec.kind} recording; this command needs stepped-sine")
    data = vehicle_frf(rec, process_vehicle_sweep(rec, positions, pitch=pitch, where=src), positions, fmax_hz)
    if data.frequency_hz.size < min_frequencies:
        raise InputError(src, f"only {data.frequency_hz.size} usable frequencies up to {fmax_hz:g} Hz")
    return data


def _version(rec) -> int:
    from hiscli.io.recording import version_of

    return version_of(rec)
