r"""The measurement chain as candidates (specs/effects.md): a channel's gain, a channel's delay, the sprung
sensors' lateral offset.  They act on what the analysis computes from the channels, never on the rig.

The model gives, per unit displacement of the driven left wheel, the complex response of each channel
(accelerations: the common −ω² cancels in every ratio):

    wl = 1,   wr = T_wr,   sl = T_b + d·T_θ,   sr = T_b − d·T_θ,

d the true lateral offset of the sprung accelerometers.  A channel c records h_c·x_c, with
h_c = g_c·e^{−iωτ_c} (gain g_c, delay τ_c).  The analysis (`hiscli.analysis.stepped_sine`) then forms,
with the recording's stated offset d_s,

    T'_wr = h_wr wr / h_wl,   T'_b = (h_sl sl + h_sr sr) / (2 h_wl),
    T'_θ = (h_sl sl − h_sr sr) / (2 d_s h_wl),

and the likelihood sees |T'|.  What magnitudes can and cannot see:
- a gain on wheel_right scales |T_wr| alone; on wheel_left it scales all three by 1/g;
- a gain or delay on one sprung channel mixes bounce into roll and back (|T'_b| and |T'_θ| both change);
- a delay on a wheel channel (or on both sprung channels alike) is a pure phase e^{−iωτ} on every affected
  T: invisible in |T|; with complex data it shows as a phase error linear in ω (`phase_checks`);
- a sign flip (polarity) of a wheel channel is invisible in |T|; of a sprung channel it swaps bounce and
  roll·d, which |T| shows plainly; with complex data any flip is a 180° phase error.
Free decays constrain the physics and not the chain: a mode's ω_n and ζ do not depend on any channel's gain,
delay or the offset, so the modal targets are left as they are, and a fault that the sweeps ask for must
leave the decays' modes where the physics already put them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hiscli.diagnosis.effects import CandidateParam
from hiscli.effects.base import Fitted

CHANNELS = ("wheel_left", "wheel_right", "sprung_left", "sprung_right")
SPRUNG = ("sprung_left", "sprung_right")
MAX_GAIN_ERROR = 0.5  # gains fitted within 1 ± 0.5
MAX_DELAY = 0.02  # s
PLAUSIBLE_GAIN = (0.5, 2.0)  # a sensitivity off by more than a factor 2 is a wrong sensor, not a fault


@dataclass(frozen=True)
class InstrumentCandidate(Fitted):
    """A measurement-chain fault: `effect` (specs/effects.md) on `channel` (None: not per channel)."""

    effect: str
    channel: str | None
    params: tuple[CandidateParam, ...]
    where: str
    signature: str
    instrument: bool = True
    tag: str = ""  # tells two candidates of one effect and channel apart (the polarity candidate)

    @property
    def name(self) -> str:
        """The selector's key: one candidate per effect and channel (and tag)."""
        key = f"{self.effect}:{self.channel}" if self.channel else self.effect
        return f"{key}:{self.tag}" if self.tag else key

    def is_null(self, values: dict[str, float], rtol: float = 1e-6) -> bool:
        return all(abs(values[p.name] - p.null) <= rtol * p.scale for p in self.params)

    def to_effect(self, values: dict[str, float]) -> dict | None:
        """The effect's parameters as specs/effects.md writes them (None: at its null)."""
        if self.is_null(values):
            return None
        out: dict = {"channel": self.channel} if self.channel else {}
        return {**out, **{k: float(v) for k, v in values.items()}}


def instrument_library(offset_m: float | None, complex_data: bool = False,
                       offset_bounds: tuple[float, float] | None = None) -> list[InstrumentCandidate]:
    """Gain per channel, delay per channel where magnitudes can see it, the sprung sensors' offset.

    `offset_m` is the recordings' stated offset (None for transmissibility CSVs: no channels, so no
    candidates); `offset_bounds` the range the config declares for it (`uncertain: sprung_sensor_offset`),
    else 0.5–1.5 times the stated offset.  Delays on the wheel channels change no |T| and are left to
    `phase_checks`."""
    if offset_m is None:
        return []
    out = []
    for ch in CHANNELS:
        out.append(InstrumentCandidate(
            "sensor_gain", ch,
            (CandidateParam("gain", 1.0, 1.0 - MAX_GAIN_ERROR, 1.0 + MAX_GAIN_ERROR, 0.01, 1.02, "",
                            plausible=PLAUSIBLE_GAIN),),
            f"the {ch} accelerometer's sensitivity (calibration, cable, amplifier)",
            "a frequency-independent scale of the transmissibilities the channel enters",
        ))
    # a lag only (τ ≥ 0, null on its bound): in |T| a lag τ of one sprung channel is exactly a lead τ of
    # the other (the two differ by a phase common to bounce and roll), so leads would make every sprung
    # delay ambiguous; a lead of one channel is a lag of all the others
    for ch in SPRUNG:
        out.append(InstrumentCandidate(
            "sensor_delay", ch, (CandidateParam("delay", 0.0, 0.0, MAX_DELAY, 1e-3, 2e-3, "s"),),
            f"the {ch} channel lags the others (DAQ skew, anti-alias filter phase)",
            "bounce and roll mix more as frequency rises",
        ))
    lo, hi = offset_bounds or (0.5 * offset_m, 1.5 * offset_m)
    out.append(InstrumentCandidate(
        "sensor_offset_error", None,
        (CandidateParam("offset", offset_m, lo, hi, 0.01 * offset_m, min(1.02 * offset_m, hi), "m"),),
        "the sprung accelerometers' lateral offset differs from the recording's",
        "roll scaled by true/stated offset at every frequency; bounce unchanged",
    ))
    return out


def channel_factors(faults: dict[InstrumentCandidate, dict[str, float]], omega: np.ndarray) -> dict:
    """h_c(ω) per channel and the true offset (None: the stated one) for a set of faults."""
    h = {ch: np.ones_like(omega, dtype=complex) for ch in CHANNELS}
    offset = None
    for cand, v in faults.items():
        if cand.effect == "sensor_gain":
            h[cand.channel] = h[cand.channel] * v["gain"]
        elif cand.effect == "sensor_delay":
            h[cand.channel] = h[cand.channel] * np.exp(-1j * omega * v["delay"])
        elif cand.effect == "sensor_offset_error":
            offset = v["offset"]
    return {"h": h, "offset": offset}


def measured_view(T: np.ndarray, omega: np.ndarray, stated_offset: float,
                  faults: dict[InstrumentCandidate, dict[str, float]]) -> np.ndarray:
    """The complex (n, 3) [T_wr, T_b, T_θ] the analysis would compute from the faulty channels.

    `T` is the model's (n, 3) complex transmissibility (see the module docstring for the equations)."""
    if not faults:
        return T
    f = channel_factors(faults, omega)
    h, d = f["h"], f["offset"] if f["offset"] is not None else stated_offset
    wr, b, th = T[:, 0], T[:, 1], T[:, 2]
    sl, sr = h["sprung_left"] * (b + d * th), h["sprung_right"] * (b - d * th)
    wl = h["wheel_left"]
    return np.column_stack([h["wheel_right"] * wr / wl, (sl + sr) / (2 * wl),
                            (sl - sr) / (2 * stated_offset * wl)])


def phase_checks(T_model: list[np.ndarray], T_meas: list[np.ndarray | None], omega: list[np.ndarray],
                 sigma: list[np.ndarray], magnitude: list[np.ndarray]) -> list[dict]:
    """Polarity and delay of each transmissibility from complex data, where magnitudes cannot tell.

    Per output (wheel_right, bounce, roll): the phase error φ = arg(T_meas / T_model) pooled over the sweeps,
    weighted by (|T|/σ)²; `mean_cos` near −1 is a flipped polarity (180°); the slope of φ against ω (rad/s)
    by weighted least squares through the origin is −τ, a delay of the output's channel against wheel_left
    (a common delay of both sprung channels for bounce and roll).  σ_φ ≈ σ/|T|.
    """
    rows = []
    for j, out in enumerate(("wheel_right", "bounce", "roll")):
        phi, w, om = [], [], []
        for Tm, Td, o, s, m in zip(T_model, T_meas, omega, sigma, magnitude, strict=True):
            if Td is None:
                continue
            phi.append(np.angle(Td[:, j] / Tm[:, j]))
            w.append((m[:, j] / s[:, j]) ** 2)
            om.append(o)
        if not phi:
            continue
        phi, w, om = np.concatenate(phi), np.concatenate(w), np.concatenate(om)
        mean_cos = float(np.sum(w * np.cos(phi)) / np.sum(w))
        unwrapped = np.angle(np.exp(1j * phi) * (-1 if mean_cos < 0 else 1))
        slope = float(np.sum(w * om * unwrapped) / np.sum(w * om**2))
        se = float(1.0 / np.sqrt(np.sum(w * om**2)))
        ss = float(np.sum(w * unwrapped**2))
        r2 = 1.0 - float(np.sum(w * (unwrapped - slope * om) ** 2)) / ss if ss > 0 else 0.0
        rows.append({"output": out, "mean_cos_phase_error": mean_cos, "polarity_reversed": mean_cos < -0.5,
                     "delay_s": -slope, "delay_se_s": se, "linearity_r2": r2,
                     "rms_phase_error_deg": float(np.degrees(np.sqrt(np.sum(w * unwrapped**2) / np.sum(w))))})
    return rows


def inject_fault(rec, channel: str, gain: float = 1.0, delay: float = 0.0):
    """A copy of a `Recording` whose `channel` recorded g·x(t − τ): a synthetic instrumentation fault for
    studies (tests, benchmarks), applied to the time series as a lab's faulty chain would.  The delay is
    fractional (a cubic spline through the samples; extrapolated over the first τ)."""
    import copy

    from scipy.interpolate import CubicSpline

    out = copy.deepcopy(rec)
    j = out.channels.index(channel)
    for block in (*out.events, *out.steps):
        acc = np.array(block.acceleration, dtype=float)
        col = acc[:, j]
        if delay:
            t = np.arange(col.size) / float(out.sample_rate_Hz)
            col = CubicSpline(t, col)(t - delay)
        acc[:, j] = gain * col
        block.acceleration = acc.astype(np.asarray(block.acceleration).dtype)
    return out


PHASE_MIN_DELAY = 5e-4  # s: smaller phase slopes are what a first-harmonic model leaves (≈ 5 µs nominal)
PHASE_MIN_Z = 10.0
PHASE_MIN_R2 = 0.9  # the phase error must be linear in ω (a resonance's phase is not)


def phase_delay_fault(rows: list[dict]) -> dict | None:
    """A wheel channel's delay, which |T| cannot see, from the phase checks (complex data only).

    A delay τ on wheel_right gives T_wr a phase −ωτ and leaves bounce and roll alone; on wheel_left (the
    denominator of every T) all three outputs get +ωτ alike.  An output counts when its phase slope is
    ≥ `PHASE_MIN_DELAY`, ≥ `PHASE_MIN_Z` standard errors and linear in ω (weighted R² ≥ `PHASE_MIN_R2`).
    Returns {channel, delay, delay_se} or None."""
    sig = {r["output"]: r for r in rows
           if abs(r["delay_s"]) >= PHASE_MIN_DELAY and abs(r["delay_s"]) >= PHASE_MIN_Z * r["delay_se_s"]
           and r.get("linearity_r2", 0.0) >= PHASE_MIN_R2 and not r["polarity_reversed"]}
    if set(sig) == {"wheel_right", "bounce", "roll"}:
        d = np.array([sig[k]["delay_s"] for k in sig])
        if np.all(np.abs(d / d.mean() - 1) < 0.2):
            return {"channel": "wheel_left", "delay": float(-d.mean()),
                    "delay_se": float(max(sig[k]["delay_se_s"] for k in sig))}
    if set(sig) == {"wheel_right"}:
        return {"channel": "wheel_right", "delay": float(sig["wheel_right"]["delay_s"]),
                "delay_se": float(sig["wheel_right"]["delay_se_s"])}
    return None


def delay_candidate(channel: str) -> InstrumentCandidate:
    """A delay on a wheel channel: found from the phase (`phase_delay_fault`), not fitted to |T|."""
    return InstrumentCandidate(
        "sensor_delay", channel, (CandidateParam("delay", 0.0, -MAX_DELAY, MAX_DELAY, 1e-3, 2e-3, "s"),),
        f"the {channel} channel lags the others (DAQ skew, anti-alias filter phase)",
        "a phase error linear in frequency; |T| unchanged")


def polarity_candidate(channel: str) -> InstrumentCandidate:
    """A channel recorded with its sign reversed: `sensor_gain` with a gain near −1 (its null, +1, lies
    outside the bounds: it is only ever added when the polarity check finds the flip)."""
    return InstrumentCandidate(
        "sensor_gain", channel, (CandidateParam("gain", 1.0, -1.0 - MAX_GAIN_ERROR, -1.0 + MAX_GAIN_ERROR,
                                                0.01, -1.0, "",
                                                plausible=(-PLAUSIBLE_GAIN[1], -PLAUSIBLE_GAIN[0])),),
        f"the {channel} accelerometer is mounted or wired with its sign reversed",
        "a 180° phase error; on a sprung channel bounce and roll·d swap places in |T|", tag="polarity")


def polarity_flips(magnitude_chi2: dict[str, tuple[float, float]], phase_rows: list[dict],
                   flipped_phase_rows: dict[str, list[dict]] | None = None) -> list[str]:
    """The channels recorded with reversed sign.

    `magnitude_chi2`: per sprung channel, χ² of the model as recorded and with that channel flipped (|T|
    sees a sprung flip: bounce and roll·d swap); a flip is taken when it cuts χ² tenfold.  Flipping the
    left or the right sprung channel gives the same |T| (they differ by a sign common to bounce and roll),
    so only the phase tells which: `flipped_phase_rows[ch]` are the phase checks with ch flipped, and the
    flip whose phases agree is kept (none without complex data).  `phase_rows` (`phase_checks`, complex
    data only) show the wheel channels' flips, which |T| cannot: T_wr alone reversed is wheel_right; all
    three reversed is wheel_left (the common denominator)."""
    sprung = [ch for ch, (chi, flipped) in magnitude_chi2.items() if flipped < 0.1 * chi]
    if sprung:
        rows = flipped_phase_rows or {}
        return [ch for ch in sprung if rows.get(ch) and not any(r["polarity_reversed"] for r in rows[ch])]
    out = []
    rev = {r["output"] for r in phase_rows if r["polarity_reversed"]}
    if rev == {"wheel_right"}:
        out.append("wheel_right")
    elif rev == {"wheel_right", "bounce", "roll"}:
        out.append("wheel_left")
    return out
