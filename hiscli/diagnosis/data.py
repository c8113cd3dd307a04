"""The data a diagnosis works on, its held-out split, and the noise-weighted residuals of a model.

Stepped-sine transmissibilities enter as r = (|T_model| − |T_meas|)/σ, σ the standard deviation of each
measured |T| from its harmonic fit (the noise, estimated from the data itself), combined with floors for
what a first-harmonic model cannot represent: σ² = σ_noise² + (ρ|T|)² + (κ ΔT_DF)², with
ΔT_DF ≈ |T(A)| − |T(A → 0)| what the describing functions change at the drive amplitude A in the config's
model (`describing_change`, fixed before any fit), ρ = `MODEL_FLOOR` (`BROADBAND_FLOOR` for a broadband
run's H1 estimate, biased by its bins), κ = `DF_FLOOR`.  The model sees each
setup at its own drive amplitude, through describing functions.

Circuit pressures, where a sweep has them (`pressure_A`, `pressure_B`), are further outputs alike:
r = (|T_p,model| − |T_p,meas|)/σ_p with floors of their own, σ_p² = σ_p,noise² + (ρ_p|T_p|)² +
(κ_p ΔT_p,DF)² (`PRESSURE_FLOOR`, `PRESSURE_DF_FLOOR`: the first-harmonic gas law weighs most on them); a
gain on the wheel_left accelerometer scales them as it scales every transmissibility (they are taken against
the same drive).

Free decays enter as modal targets: each recording's bounce and roll ω_n and ζ (the inverse-variance
weighted means over its pushes) against the model's linear modes at that setup,
r = (x_model − x_meas)/σ with σ² = (std/√n)² + (ρ_x x)², ρ_ω = 0.3 % and ρ_ζ = 2 % (`MODAL_FLOOR`: how far
a linear model's modes sit from a nonlinear rig's decays, measured on nominal virtual-rig campaigns).  They
are always training data: the fits see them, the held-out score does not.

Held-out data are whole blocks, never interleaved frequencies: by default every sweep at the middle
pressure (e.g. 20 bar of 15/20/25) is held out from the fits and used only to score them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cache
from typing import TYPE_CHECKING, Union

import numpy as np

from hiscli.analysis.broadband import BroadbandResult
from hiscli.fitting.forced import FRFData, epsilon
from hiscli.model import Transmissibility, halfcar_from_config
from hiscli.model.modes import solve_modes

if TYPE_CHECKING:
    from hiscli.analysis.decay import FreeDecayResult
    from hiscli.config.schema import RigConfig
    from hiscli.io.types import Recording

# The describing-function model against the noise-free rig (mass config 4, the 2.6 mm drive, 0.5-19.5 Hz) is
# off by RMS 0.05-1.1e-4 of |T| at 15-20 bar and 0.4e-4 (anti-oppositional) to 1.1e-3 (anti-synchronous) at
# 25 bar, 0.1-5.3 % of what its describing functions change (ΔT_DF; 1 % at 20 bar, held out).  Before the gas
# springs' mean volume was modelled (`vehicle_effects.mean_gas_volumes`) it was 1-6e-4 and 3-9 %, and a
# nominal campaign's 25 bar sweeps gave χ²/n 1.8-2.3 with the noise alone (now 0.93-1.12).  The harmonic
# fit's σ of |T| is unbiased (within 1 % of the spread over seeds).  With these floors the nominal campaign's
# held-out χ²/n is 0.88 (rig_data/nominal, n = 444: 95 % of χ²_n/n in 0.87-1.14; 0.90 with the noise alone),
# its 25 bar sweeps 0.85 and 1.01, so that the model's remaining error neither hides effects nor weighs on
# the fits (κ = 1 %, the median setup's, left the fluid compliance's own law 1.33 held out, past G₀)
MODEL_FLOOR = 5e-5  # ρ, relative to |T|
# a broadband run's H1 estimate is biased by its bins (the transmissibility varies across the DFT lines
# averaged in a bin, most near the modes): 8 nominal chirp runs' mean (20 bar, 2 runs of 60 s each) is off
# the model by 0.1-0.6 % of |T| from 3 Hz up, 0.6 σ RMS beyond its noise (whose σ from the coherence is
# not low: the seeds' spread is 0.69-1.03 of it); a nominal campaign of a chirp (held out) and a sweep gave
# held-out χ²/n 1.34 with ρ = 1e-4, 0.85-0.93 with this (3 seeds; 0.68-0.73 with 3e-3)
BROADBAND_FLOOR = 2e-3  # ρ of a broadband estimate, relative to |T|
DF_FLOOR = 0.02  # κ, of ΔT_DF: the RMS over the six setups (0.1-5.3 %)
HALF = 0.5  # the second amplitude of `describing_change`, of the drive's
# the circuit pressures' own: the model's |T_p| against the rig's is off by 0.06-0.24 % RMS (15-25 bar), far
# above their noise (1.2e-4 of |T_p|), 6-27 % of what the describing functions change there (ΔT_p,DF: 0.26-
# 0.97 % of |T_p|); with 5e-4 alone a nominal campaign's pressures gave χ²/point up to 9 at 25 bar (held
# out at 20 bar: 1.3-2.8, the whole held-out χ²/n 1.24-1.29, n = 740); κ_p = 0.15 covers the median ratio
PRESSURE_FLOOR = 5e-4
PRESSURE_DF_FLOOR = 0.15
MODAL_FLOOR = {"omega_n": 3e-3, "zeta": 2e-2}  # relative
MODAL_MODES = ("bounce", "roll")
MISSING_MODE = 1e3  # the residual of a mode the model no longer has (a fit's trial far off)
DF_TOL = 1e-9  # describing functions solved tightly, so finite-difference Jacobians are clean
# The fixed point is tried first undamped (relaxation 1, halved where it oscillates) from the warm start,
# which near a warm start converges in a few iterations; where that has not converged within
# `DF_FAST_ITER`, it is solved again from the same start with the model's default damping (0.5).
DF_FAST_RELAX = 1.0
DF_FAST_ITER = 60


@dataclass
class ModalTarget:
    """A free-decay recording's identified modes, as the likelihood sees them."""

    source: str
    mass_config: int
    arrangement: str
    mean_pressure_Pa: float
    values: dict[str, dict[str, float]]  # mode -> {"omega_n", "zeta"}
    sigma: dict[str, dict[str, float]]

    @classmethod
    def from_decay(cls, rec: Recording, res: FreeDecayResult) -> ModalTarget:
        values, sigma = {}, {}
        for mode in MODAL_MODES:
            mean, n = res.mean.get(mode), res.n_events.get(mode, 0)
            if not mean or n < 1 or not all(np.isfinite(mean[q]) for q in MODAL_FLOOR):
                continue
            values[mode] = {q: float(mean[q]) for q in MODAL_FLOOR}
            std = res.std[mode]
            sigma[mode] = {
                q: float(np.hypot(np.nan_to_num(std[q] / np.sqrt(n), nan=0.0), rho * mean[q]))
                for q, rho in MODAL_FLOOR.items()
            }
        return cls(res.source, rec.mass_config, rec.arrangement, rec.mean_pressure_Pa, values, sigma)

    @property
    def size(self) -> int:
        return len(MODAL_FLOOR) * len(self.values)

    def label(self) -> str:
        return f"MC{self.mass_config} {self.arrangement}, {self.mean_pressure_Pa / 1e5:g} bar (free decay)"


@dataclass
class DiagnosisData:
    frf: list[FRFData]
    split: list[str]  # "train" or "test", per sweep
    processed: list = field(default_factory=list)  # SteppedSineResult per sweep (THD diagnostics)
    decays: list = field(default_factory=list)  # FreeDecayResult per free-decay recording
    modal: list[ModalTarget] = field(default_factory=list)  # the same decays as modal targets
    notes: list[str] = field(default_factory=list)
    offsets: list[float | None] = field(default_factory=list)  # each sweep's stated sprung-sensor offset (m)
    describing: list = field(default_factory=list)  # per sweep, what describing functions change (n, 3 + k)

    def offset(self, i: int) -> float | None:
        return self.offsets[i] if i < len(self.offsets) else None

    def import_warnings(self) -> dict[str, list[str]]:
        """Input file -> the warnings of the `his import` that made it (files with none left out)."""
        return {d.source: list(d.import_warnings) for d in [*self.frf, *self.decays] if d.import_warnings}

    def common_offset(self) -> float | None:
        """The sprung-sensor offset all sweeps state (None: a CSV among them, or they differ)."""
        vals = {self.offset(i) for i in range(len(self.frf))}
        return vals.pop() if len(vals) == 1 and None not in vals else None

    def indices(self, which: str) -> list[int]:
        return [i for i, s in enumerate(self.split) if which in ("all", s)]

    def sigma(self, i: int) -> np.ndarray:
        d = self.frf[i]
        base = d.sigma if d.sigma is not None else np.full_like(d.magnitude, np.nan)
        floor = (BROADBAND_FLOOR if isinstance(d.processed, BroadbandResult) else MODEL_FLOOR) * d.magnitude
        s = np.sqrt(np.nan_to_num(base, nan=0.0) ** 2 + floor**2 + self.describing_floor(i) ** 2)
        if d.sigma is None:  # a CSV without noise estimates: take the spread of the data itself
            s = np.maximum(s, 0.01 * np.max(d.magnitude, axis=0))
        return s

    def describing_error(self, i: int) -> np.ndarray:
        """κ·ΔT_DF of sweep i, signed, per output (n, m + k: its m |T|, then its k pressures): κ =
        `DF_FLOOR` for |T|, `PRESSURE_DF_FLOOR` for the pressures; 0 where `describing` was not measured."""
        d = self.frf[i]
        m = d.magnitude.shape[1]
        if i >= len(self.describing):
            return np.zeros((d.magnitude.shape[0], m + len(d.pressure_names)))
        kappa = np.full(m + len(d.pressure_names), PRESSURE_DF_FLOOR)
        kappa[:m] = DF_FLOOR
        return kappa * self.describing[i]

    def describing_floor(self, i: int) -> np.ndarray:
        """κ·|ΔT_DF| of sweep i's |T| (`describing_error`)."""
        return np.abs(self.describing_error(i)[:, : self.frf[i].magnitude.shape[1]])

    def output_sigma(self, i: int) -> np.ndarray:
        """`sigma` of the |T| and, where sweep i has pressures, of its |T_p| (their floor), (n, 3 + k)."""
        d = self.frf[i]
        s = self.sigma(i)
        if not d.pressure_names:
            return s
        mag = np.abs(d.pressure)
        df = self.describing_error(i)[:, s.shape[1]:]
        return np.column_stack([s, np.sqrt(d.pressure_sigma**2 + (PRESSURE_FLOOR * mag) ** 2 + df**2)])

    def setups(self, which: str = "all") -> list[str]:
        return [self.frf[i].label() for i in self.indices(which)]


def describing_change(cfg: RigConfig, frf: Sequence[FRFData]) -> list[np.ndarray]:
    """Per sweep, ΔT_DF = (|T(A)| − |T(A/2)|)/(1 − ¼) of the config's model at the sweep's drive amplitude
    A, and so of the sweep's pressures |T_p| (n, 3 + k): what its describing functions (the gas law's first
    harmonic, and any nonlinear effect of the config) change about A, extrapolated to A → 0 as a quadratic
    law's change (the gas law's, ∝ A²: then |T(A)| − |T(A → 0)|).  Taken about A, not from A → 0: friction
    (∝ 1/A) locks the struts as A → 0 and a knee is flat below it, and their first harmonics' error at A is
    a few per cent of their local change (2-6 % for 0.5-1.5 N of friction on the noise-free rig), 0.1-0.3 %
    of the change from a locked strut."""
    out = []
    for d in frf:
        model = halfcar_from_config(cfg, d.mass_config, d.arrangement, d.mean_pressure_Pa, d.source)
        at = []
        for a in (d.amplitude_m, HALF * d.amplitude_m):
            t = solve_describing(model, d.omega, a, DF_TOL).transmissibility
            p = [np.abs(t.pressure_of(n)) for n in d.pressure_names]
            at.append(np.column_stack([t.magnitudes(), *p]))
        out.append((at[0] - at[1]) / (1.0 - HALF**2))
    return out


def hold_out(frf: Sequence[FRFData]) -> tuple[list[str], str]:
    """Split sweeps into train/test by whole pressures: the middle pressure is held out.

    With a single pressure but two arrangements, one arrangement is held out; with a single sweep
    nothing can be held out (the caller then cannot separate fit from test and says so)."""
    pressures = sorted({round(d.mean_pressure_Pa) for d in frf})
    arrangements = sorted({d.arrangement for d in frf})
    if len(pressures) >= 3:
        mid = pressures[len(pressures) // 2]
        return [
            "test" if round(d.mean_pressure_Pa) == mid else "train" for d in frf
        ], f"held out: every sweep at {mid / 1e5:g} bar"
    if len(pressures) == 2:
        hi = pressures[-1]
        return [
            "test" if round(d.mean_pressure_Pa) == hi else "train" for d in frf
        ], f"held out: every sweep at {hi / 1e5:g} bar (extrapolation in pressure)"
    if len(arrangements) == 2:
        return [
            "test" if d.arrangement == arrangements[1] else "train" for d in frf
        ], f"held out: the {arrangements[1]} sweeps"
    return ["train"] * len(frf), "nothing held out: one setup only"


def solve_describing(model, omega: np.ndarray, amplitude: float, tol: float, start: dict | None = None):
    """`model.response` with the describing functions at the fixed point: undamped first (`DF_FAST_RELAX`,
    at most `DF_FAST_ITER` iterations), else with the model's default damping from the same start."""
    res = model.response(omega, amplitude, tol=tol, start=start, relax=DF_FAST_RELAX, max_iter=DF_FAST_ITER)
    if not np.all(res.info["converged"]):
        res = model.response(omega, amplitude, tol=tol, start=start)
    return res


ConfigLike = Union["RigConfig", Callable[[], "RigConfig"]]  # a config, or the function that makes it


def resolver(cfg: ConfigLike) -> Callable[[], RigConfig]:
    """`cfg` as a function called at most once: a config made from a model state (`selection.ModelState`)
    is made only where the cache misses, and once for the curves and the modes of one evaluation."""
    return cache(cfg) if callable(cfg) else (lambda: cfg)


class HalfCarModels:
    """The seam between the selector and a model: a model state's config, and the model curve of one sweep
    (and the linear modes of one modal target) on that config.  This one is the rig's half-car; a vehicle's
    is `diagnosis.vehicle.VehicleModels`."""

    def config(self, state, cfg: RigConfig, library: dict) -> RigConfig:
        """The config of a `selection.ModelState`: its effects, recalibrated values and k_v,cyl."""
        return state.config(cfg, library)

    def config_kv(self, cfg: RigConfig) -> float:
        from hiscli.fitting.params import get_param

        return get_param(cfg, "k_v_cyl")

    def curve(self, cfg: RigConfig, d: FRFData, omega: np.ndarray, tol: float, start: dict | None):
        """Sweep `d`'s setup at its drive amplitude on the axis `omega`: (its FRF, the warm-start info)."""
        model = halfcar_from_config(cfg, d.mass_config, d.arrangement, d.mean_pressure_Pa, d.source)
        res = solve_describing(model, omega, d.amplitude_m, tol, start)
        return res.transmissibility, res.info

    def modes(self, cfg: RigConfig, t: ModalTarget, guesses):
        model = halfcar_from_config(cfg, t.mass_config, t.arrangement, t.mean_pressure_Pa, t.source)
        return solve_modes(model, guesses=guesses)


class Evaluator:
    """Residuals and Eq. 8 errors of configs on the data, warm-starting each setup's describing functions.
    `cfg` may be the function that makes it (`resolver`): with a cache `key`, it runs only on a miss.
    `models` builds the model of a config (`HalfCarModels`, the default, or a vehicle's)."""

    CACHE = 16  # model curves kept per rig state: a fit of the measurement chain reuses them

    def __init__(self, data: DiagnosisData, models=None):
        self.data = data
        self.models = models or HalfCarModels()
        self._warm: dict[int, dict] = {}
        self._warm_modes: dict[int, object] = {}
        self._cache: dict = {}  # (key, which) -> curves; key names the rig state (the caller's)
        self.n_evals = 0

    def snapshot(self) -> tuple:
        """Warm starts and cache: restored before each candidate, so serial runs equal parallel ones."""
        return dict(self._warm), dict(self._warm_modes), dict(self._cache)

    def restore(self, snap: tuple) -> None:
        self._warm, self._warm_modes, self._cache = dict(snap[0]), dict(snap[1]), dict(snap[2])

    def modes(self, cfg: RigConfig) -> list[dict[str, dict[str, float]]]:
        """The model's bounce and roll ω_n, ζ at each modal target's setup (linear modes)."""
        out = []
        for i, t in enumerate(self.data.modal):
            res = self.models.modes(cfg, t, self._warm_modes.get(i))
            self._warm_modes[i] = res
            found = {m.name: m for m in res.modes}
            out.append({mode: {"omega_n": found[mode].omega_n, "zeta": found[mode].zeta}
                        for mode in t.values if mode in found})
        return out

    def modal_residuals(self, cfg: RigConfig) -> np.ndarray:
        r = []
        for t, model in zip(self.data.modal, self.modes(cfg), strict=True):
            for mode, vals in t.values.items():
                for q, v in vals.items():
                    r.append((model[mode][q] - v) / t.sigma[mode][q] if mode in model else MISSING_MODE)
        return np.asarray(r, dtype=float)

    def curves(self, cfg: ConfigLike, which: str = "all", key=None) -> list[Transmissibility]:
        """The model at each sweep of `which`; with a `key` (hashable, naming `cfg`) cached."""
        if key is not None and (key, which) in self._cache:
            return self._cache[(key, which)]
        out = self._curves(resolver(cfg)(), which)
        if key is not None:
            if len(self._cache) >= self.CACHE:
                self._cache.pop(next(iter(self._cache)))
            self._cache[(key, which)] = out
        return out

    def _curves(self, cfg: RigConfig, which: str) -> list[Transmissibility]:
        out = [self._curve(cfg, i) for i in self.data.indices(which)]
        self.n_evals += 1
        return out

    def _curve(self, cfg: RigConfig, i: int) -> Transmissibility:
        """Sweep i's model at its drive amplitude, the describing functions warm-started."""
        d = self.data.frf[i]
        curve, self._warm[i] = self.models.curve(cfg, d, d.omega, DF_TOL, self._warm.get(i))
        return curve

    def magnitudes(self, i: int, curve: Transmissibility, faults: dict | None = None) -> np.ndarray:
        """|T| of sweep i as the analysis would see it through a faulty measurement chain (`instruments`)."""
        if not faults:
            return curve.magnitudes()
        from hiscli.diagnosis.instruments import measured_view

        T = curve.series()
        return np.abs(measured_view(T, curve.omega, self.data.offset(i), faults))

    def outputs(self, i: int, curve: Transmissibility, faults: dict | None = None) -> np.ndarray:
        """`magnitudes` and, where sweep i has pressures, its |T_p| through the same chain (n, 3 + k): a
        pressure is taken against the wheel_left channel as the accelerations are, |T_p'| = |T_p/h_wl|."""
        mag = self.magnitudes(i, curve, faults)
        d = self.data.frf[i]
        if not d.pressure_names:
            return mag
        p = np.abs(np.column_stack([curve.pressure_of(nm) for nm in d.pressure_names]))
        if faults:
            from hiscli.diagnosis.instruments import channel_factors

            p = p / np.abs(channel_factors(faults, curve.omega)["h"]["wheel_left"])[:, None]
        return np.column_stack([mag, p])

    def residuals(self, cfg: ConfigLike, which: str = "train", faults: dict | None = None,
                  key=None) -> np.ndarray:
        idx = self.data.indices(which)
        cfg = resolver(cfg)
        curves = self.curves(cfg, which, key)
        r = [
            ((self.outputs(i, c, faults) - self.data.frf[i].outputs()) / self.data.output_sigma(i)).ravel()
            for i, c in zip(idx, curves, strict=True)
        ]
        if which in ("train", "all") and self.data.modal:
            if key is None:
                r.append(self.modal_residuals(cfg()))
            else:  # the modes depend on the rig state only, like the curves
                if (key, "modal") not in self._cache:
                    self._cache[(key, "modal")] = self.modal_residuals(cfg())
                r.append(self._cache[(key, "modal")])
        return np.concatenate(r) if r else np.zeros(0)

    def chi2(self, cfg: ConfigLike, which: str, faults: dict | None = None, key=None) -> float:
        return float(np.sum(self.residuals(cfg, which, faults, key) ** 2))

    def n_points(self, which: str) -> int:
        n = sum(self.data.frf[i].outputs().size for i in self.data.indices(which))
        return n + (sum(t.size for t in self.data.modal) if which in ("train", "all") else 0)

    def epsilon(self, cfg: ConfigLike, which: str = "test", faults: dict | None = None, key=None) -> float:
        """Eq. 8 pooled over the sweeps of `which` (with a sweep's pressures, their terms weighted as in
        fit-forced: `FRFData.pressure_weights`)."""
        idx = self.data.indices(which)
        curves = self.curves(cfg, which, key)
        n = sum(self.data.frf[i].frequency_hz.size for i in idx)
        total = 0.0
        for i, c in zip(idx, curves, strict=True):
            d = self.data.frf[i]
            w = d.output_weights() if d.pressure_names else None
            total += epsilon(self.outputs(i, c, faults), d.outputs(), w) * d.frequency_hz.size
        return total / max(n, 1)

    def noise_epsilon(self, which: str = "test") -> float | None:
        idx = self.data.indices(which)
        vals = [self.data.frf[i].noise_epsilon() for i in idx]
        if not idx or any(v is None for v in vals):
            return None
        n = sum(self.data.frf[i].frequency_hz.size for i in idx)
        return sum(v * self.data.frf[i].frequency_hz.size for v, i in zip(vals, idx, strict=True)) / n
