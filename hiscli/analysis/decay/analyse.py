"""The public entry of the free-decay fit: one event (`fit_event`) and a recording
(`analyse_free_decay`), the modes named (module docstring, step 8) and averaged over the events."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from hiscli.analysis.decay.gates import _check_length, decay_quality, decay_quality_problem
from hiscli.analysis.decay.impulse import _event_channels
from hiscli.analysis.decay.params import BODY_MODES, DEFAULT_PARAMS, N_LIN, DecayFitParams, blas_single_thread
from hiscli.analysis.decay.results import DecayFit, FreeDecayResult, UnusableEvent
from hiscli.analysis.decay.varpro import _modal_params
from hiscli.analysis.decay.window import _Event, _fit_window, _prepare
from hiscli.errors import InputError
from hiscli.io.types import SPRUNG, Recording


def fit_event(data: np.ndarray, fs: float, channels: list[str], offset_m: float, *,
              hint_s: float | None = None, impulse_side: str = "", name: str = "", where: str = "",
              use_wheels: bool = False, params: DecayFitParams = DEFAULT_PARAMS) -> DecayFit:
    """Identify the bounce and roll modes of one free-decay event (acceleration array (n, n_channels)).

    `hint_s`: the event's impulse_time_s, if any; `where` prefixes error messages.  With `use_wheels` the
    wheel channels join the joint fit (off by default: the two wheel-hop modes, close and heavily damped,
    are poorly resolved, and their misfit biased the body-mode damping by ~1–3 % in tests, while the
    wheels add little information on the body modes).  `params`: the fit's thresholds and gates.
    """
    with blas_single_thread():
        return _fit_event(data, fs, channels, offset_m, hint_s=hint_s, impulse_side=impulse_side, name=name,
                          where=where, use_wheels=use_wheels, params=params)


def _fit_event(data: np.ndarray, fs: float, channels: list[str], offset_m: float, *,
               hint_s: float | None = None, impulse_side: str = "", name: str = "", where: str = "",
               use_wheels: bool = False, params: DecayFitParams = DEFAULT_PARAMS) -> DecayFit:
    """The work of `fit_event`, in steps: the channels (`_event_channels`), the event in noise units and
    its window (`_prepare`), the poles and the start of the free decay (`_fit_window`), the naming of the
    modes (`_name_modes`), the length check and the quality gates.

    The fit runs on the recorded channels sprung_left, sprung_right (and the wheels), whose noise is
    independent, each weighted by 1/σ_c.  Bounce = (sl + sr)/2 and roll = (sl − sr)/(2·offset) are linear
    in them, so the shared poles are those of the bounce/roll model and its residues follow linearly:
    R_bounce = (R_sl + R_sr)/2, R_roll = (R_sl − R_sr)/(2·offset).  This is the joint bounce/roll fit with
    the noise correlation between bounce and roll accounted for.  Results are reported for the channels
    bounce, roll (and wheel_left, wheel_right).
    """
    data = np.asarray(data, dtype=float)
    used, y = _event_channels(data, channels, use_wheels, where)
    ev = _prepare(data, channels, used, y, fs, offset_m, hint_s, where, params)
    return fit_prepared(ev, _halfcar_names, impulse_side=impulse_side, name=name, where=where)


@dataclass
class FittedPoles:
    """The poles of one event's fit, for naming them: ω_n, ζ and their standard errors (p,), the residues
    `R` (n_out, p) in the outputs' units, `R_raw` (p, C) in the recorded channels' and `energy` (n_out, p)
    Σ_t |Re R e^{s t}|² per output over its noise variance."""

    omega_n: np.ndarray
    zeta: np.ndarray
    omega_n_se: np.ndarray
    zeta_se: np.ndarray
    R: np.ndarray
    R_raw: np.ndarray
    energy: np.ndarray
    params: DecayFitParams


def _halfcar_names(fp: FittedPoles) -> dict[str, tuple[int, int]]:
    """Bounce and roll (module docstring, step 8): mode name -> (its output channel, pole)."""
    p, C = fp.R_raw.shape
    # body modes move the sprung mass more than the wheels (wheel hop the other way round)
    R_raw = np.abs(fp.R_raw)
    body = R_raw[:, :2].max(axis=1) >= (R_raw[:, 2:].max(axis=1) if C > 2 else 0.0)
    body &= fp.zeta < fp.params.nuisance_zeta
    named = _name_modes(fp.energy, [k for k in range(p) if body[k]])
    return {BODY_MODES[c]: (c, k) for c, k in named.items()}


def fit_prepared(ev: _Event, namer: Callable[[FittedPoles], dict[str, tuple[int, int]]], *,
                 impulse_side: str = "", name: str = "", where: str = "") -> DecayFit:
    """Fit one prepared event (`_fit_window`), name its poles (`namer`: mode name -> (output, pole)),
    check its length and its quality gates: the event's `DecayFit`, or `UnusableEvent`."""
    fit, i_s = _fit_window(ev)
    i_e, Tm, sig, params = ev.i_e, ev.Tm, ev.sig, ev.params
    wn, zeta, wn_se, z_se = _modal_params(fit)
    p = len(fit.poles)
    coef = fit.coef * sig  # recorded-channel units, bias removed
    R = Tm @ (coef[N_LIN:N_LIN + p] - 1j * coef[N_LIN + p:]).T  # (C, p) output channels: R = a − j b
    sig_out = np.sqrt((Tm ** 2) @ sig ** 2)
    t_rel = np.arange(i_e - i_s) / ev.fs
    contrib = np.real(R[:, None, :] * np.exp(np.outer(t_rel, fit.poles))[None])  # (C, n_w, p)
    energy_w = np.sum(contrib ** 2, axis=1) / (sig_out[:, None] ** 2)  # (C, p), noise-normalised
    R_raw = coef[N_LIN:N_LIN + p] - 1j * coef[N_LIN + p:]  # (p, C) recorded channels
    fp = FittedPoles(wn, zeta, wn_se, z_se, R, R_raw, energy_w, params)
    pole_names = [f"mode{k}" for k in range(p)]
    modes: dict[str, dict[str, float]] = {}
    amplitude: dict[str, float] = {}
    for nm, (c, k) in sorted(namer(fp).items(), key=lambda kv: kv[1]):
        pole_names[k] = nm
        modes[nm] = {"omega_n": float(wn[k]), "zeta": float(zeta[k]), "omega_n_se": float(wn_se[k]),
                     "zeta_se": float(z_se[k])}
        amplitude[nm] = float(np.abs(R[c, k]))
    _check_length(modes, (ev.n - i_s) / ev.fs, where, params)
    data_out = ev.y[i_s:i_e] @ Tm.T
    model = (coef[0] + ev.bias + np.outer(t_rel, coef[1])) @ Tm.T + contrib.sum(axis=2).T
    floor = params.residual_floor * np.max(np.abs(data_out - np.median(data_out, axis=0)), axis=0)
    quality = decay_quality(ev.yw, (data_out - model) / np.maximum(sig_out, floor), ev.fs, ev.onset, ev.i_c,
                            ev.n_push, ev.ybr.shape[1])
    why = decay_quality_problem(quality, modes, params)
    if why:
        raise UnusableEvent(where, why)
    return DecayFit(event=name, impulse_side=impulse_side, modes=modes, amplitude=amplitude,
                    window=(int(i_s), int(i_e)), onset=int(ev.onset), sample_rate_Hz=float(ev.fs),
                    channels=ev.names, t=np.arange(i_s, i_e) / ev.fs, model_signals=model,
                    data_signals=data_out, residual_rms=np.sqrt(np.mean((data_out - model) ** 2, axis=0)),
                    poles=fit.poles, pole_names=pole_names, residues=R, pole_cov=fit.cov, noise_std=sig_out,
                    quality=quality)


def _name_modes(energy_w: np.ndarray, cand: list[int]) -> dict[int, int]:
    """Channel (0 bounce, 1 roll) -> pole: the body pole with the largest energy in each channel; when one
    pole dominates both it takes the channel of its larger share (or SNR), the other channel its strongest
    other pole."""
    if not cand:
        return {}
    kb = max(cand, key=lambda j: energy_w[0, j])
    kr = max(cand, key=lambda j: energy_w[1, j])
    if kb != kr:
        return {0: kb, 1: kr}
    share = energy_w[:2, kb] / np.maximum(energy_w[:2][:, cand].sum(axis=1), 1e-300)
    c = int(np.argmax(share if len(cand) > 1 and share[0] != share[1] else energy_w[:2, kb]))
    assign = {c: kb}
    rest = [j for j in cand if j != kb]
    if rest:
        assign[1 - c] = max(rest, key=lambda j: energy_w[1 - c, j])
    return assign


def _weighted_mean(x: np.ndarray, se) -> float:
    """Σ w x / Σ w with w = 1/se²; the plain mean where a standard error is missing."""
    se = np.asarray(se, dtype=float)
    if not np.all(np.isfinite(se) & (se > 0)):
        return float(np.mean(x))
    w = 1.0 / se**2
    return float(np.sum(w * x) / np.sum(w))


def analyse_free_decay(rec: Recording, where: str = "", *, use_wheels: bool = False,
                       params: DecayFitParams = DEFAULT_PARAMS,
                       skip_unusable: bool = False) -> FreeDecayResult:
    """Fit every event of a free-decay recording; mean and std of ω_n and ζ per mode over the events.

    Errors (InputError) name the event as f"{where}:/events/<name>": NaN samples, missing sprung channel,
    clipped channel, no detectable impulse, decay too short to fit.  An event that cannot be fitted or
    that the fit-quality gates refuse (`UnusableEvent`) is an error too, unless `skip_unusable`: then it is
    left out and listed in `skipped` (an error only when no event is left).
    """
    where = where or rec.source
    if rec.kind != "free-decay":
        raise InputError(where, f"not a free-decay recording (kind = {rec.kind!r})")
    for ch in SPRUNG:
        if not rec.has(ch):
            raise InputError(where, f"missing channel {ch} (a free-decay recording needs sprung_left and "
                                    "sprung_right)")
    if not rec.events:
        raise InputError(where, "no events in /events")
    if not rec.sprung_sensor_offset_m > 0:
        raise InputError(where, f"sprung_sensor_offset_m = {rec.sprung_sensor_offset_m} must be > 0")
    fits, skipped = [], []
    with blas_single_thread():
        for i, ev in enumerate(rec.events):
            nm = ev.name or f"{i:03d}"
            try:
                fits.append(_fit_event(ev.acceleration, rec.sample_rate_Hz, list(rec.channels),
                                       rec.sprung_sensor_offset_m, hint_s=ev.impulse_time_s,
                                       impulse_side=ev.impulse_side, name=nm, where=f"{where}:/events/{nm}",
                                       use_wheels=use_wheels, params=params))
            except UnusableEvent as exc:
                if not skip_unusable or (not fits and i == len(rec.events) - 1):
                    raise  # refused, or every event refused: the last one's reason
                skipped.append(str(exc))
    return summarise(fits, where, BODY_MODES, skipped, rec.import_warnings)


def summarise(fits: list[DecayFit], where: str, names, skipped=(), import_warnings=()) -> FreeDecayResult:
    """The recording's result from its events' fits: per mode in `names` the inverse-variance weighted
    mean and the spread (ddof 1) of ω_n and ζ over the events that identified it."""
    mean, std, count = {}, {}, {}
    rows = []
    for mode in names:
        got = [f for f in fits if mode in f.modes]
        if not got:
            continue
        wn = np.array([f.modes[mode]["omega_n"] for f in got])
        z = np.array([f.modes[mode]["zeta"] for f in got])
        # inverse-variance weights: a weak push (low SNR) counts for less than a firm one
        mean[mode] = {"omega_n": _weighted_mean(wn, [f.modes[mode]["omega_n_se"] for f in got]),
                      "zeta": _weighted_mean(z, [f.modes[mode]["zeta_se"] for f in got])}
        std[mode] = {"omega_n": float(wn.std(ddof=1)) if len(got) > 1 else float("nan"),
                     "zeta": float(z.std(ddof=1)) if len(got) > 1 else float("nan")}
        count[mode] = len(got)
    for f in fits:
        for mode, m in f.modes.items():
            rows.append({"event": f.event, "impulse_side": f.impulse_side, "mode": mode,
                         "amplitude": f.amplitude[mode], "zeta": m["zeta"], "omega_n": m["omega_n"]})
    zva = pd.DataFrame(rows, columns=["event", "impulse_side", "mode", "amplitude", "zeta", "omega_n"])
    return FreeDecayResult(source=where, events=fits, mean=mean, std=std, n_events=count,
                           zeta_vs_amplitude=zva, skipped=list(skipped),
                           import_warnings=list(import_warnings))
