r"""Theory 2: the valve loss coefficient from stepped-sine transmissibilities (the paper's Eqs. 8–9).

    ε = (1/n) Σ_i { [Δȳ_wr(f_i)]² + [Δȳ_v(f_i)]² + [Δθ̄(f_i)]² },
    Δȳ(f_i) = |y^t(f_i)|/|y^t_wl(f_i)| − |y^e(f_i)|/|y^e_wl(f_i)|

over the n measured frequencies from 0 to 20 Hz (t: theory, e: experiment; roll in rad/m as the paper
mixes it).  k_v is found by a bounded search in log k_v.  Its confidence interval comes from the
profile of ε: with Gaussian residuals of unknown variance, 3n·ln(ε(k)/ε_min) ≤ χ²₁(0.95) = 3.84.
Residuals that follow model-form error are correlated along frequency, so that interval is optimistic;
it is reported as a profile interval, not as the whole uncertainty.

The part of ε that measurement noise explains is estimated from the data itself: each step's
harmonic fit gives the standard deviation σ of each |T|, and E[ε] at the true model is (1/n) Σ σ².
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from scipy.optimize import brentq, minimize_scalar

from hiscli.errors import InputError
from hiscli.fitting.params import FitReport, Param, get_param, least_squares_fit, with_params
from hiscli.model import Transmissibility, halfcar_from_config
from hiscli.units import hz_to_rad

if TYPE_CHECKING:
    from hiscli.analysis.stepped_sine import SteppedSineResult
    from hiscli.config.schema import RigConfig
    from hiscli.io.csvdata import TransmissibilityTable
    from hiscli.io.types import Recording

CHI2_1_95 = 3.841458820694124
CHANNELS = ("wheel_right", "bounce", "roll")


@dataclass
class FRFData:
    """Measured transmissibilities of one setup, relative to the driven left wheel."""

    frequency_hz: np.ndarray
    magnitude: np.ndarray  # (n, 3): |T| of right wheel, bounce, roll (rad/m)
    arrangement: str
    mass_config: int
    mean_pressure_Pa: float
    sigma: np.ndarray | None = None  # (n, 3) standard deviation of each |T|, if known
    complex_values: np.ndarray | None = None  # (n, 3) complex T, if measured
    amplitude_m: float | None = None
    source: str = ""
    synthetic: bool = False  # from a virtual rig (the recording's or CSV's `synthetic` flag)
    excluded: list[dict] = field(default_factory=list)  # steps left out: step, frequency_Hz, problem

    @property
    def omega(self) -> np.ndarray:
        return hz_to_rad(self.frequency_hz)

    def noise_epsilon(self) -> float | None:
        """E[ε] due to measurement noise alone: (1/n) Σ_i Σ_c σ²."""
        if self.sigma is None:
            return None
        return float(np.sum(self.sigma**2) / self.frequency_hz.size)

    def as_transmissibility(self) -> Transmissibility:
        v = self.complex_values if self.complex_values is not None else self.magnitude
        return Transmissibility(self.omega, v[:, 0], v[:, 1], v[:, 2], label={"source": self.source})

    def label(self) -> str:
        return f"{self.arrangement}, {self.mean_pressure_Pa / 1e5:g} bar"

    @classmethod
    def from_stepped_sine(cls, rec: Recording, result: SteppedSineResult, fmax_hz: float = 20.0,
                          usable_only: bool = True) -> FRFData:
        """From a processed stepped-sine recording (`hiscli.analysis.stepped_sine`), 0 < f ≤ fmax."""
        keep = (result.frequency_hz <= fmax_hz + 1e-9) & (result.usable if usable_only else True)
        T = np.column_stack([result.wheel_right, result.bounce, result.roll])[keep]
        sig = np.column_stack([result.sigma_wheel_right, result.sigma_bounce, result.sigma_roll])[keep]
        amp = result.amplitude_m[keep]
        why = result.step_problems()
        excluded = [{"step": result.step_names[i], "frequency_Hz": float(result.frequency_hz[i]),
                     "problem": why[i]} for i in range(len(why))
                    if why[i] and result.frequency_hz[i] <= fmax_hz + 1e-9]
        return cls(frequency_hz=result.frequency_hz[keep], magnitude=np.abs(T), arrangement=rec.arrangement,
                   mass_config=rec.mass_config, mean_pressure_Pa=rec.mean_pressure_Pa, sigma=sig,
                   complex_values=T, amplitude_m=float(np.median(amp)) if amp.size else None,
                   source=rec.source, synthetic=bool(rec.attrs.get("synthetic", False)),
                   excluded=excluded if usable_only else [])

    @classmethod
    def from_table(cls, table: TransmissibilityTable, fmax_hz: float = 20.0) -> FRFData:
        """From a transmissibility CSV (`hiscli.io.csvdata.read_transmissibility_csv`)."""
        df = table.data[table.data.frequency_Hz <= fmax_hz + 1e-9]
        m = table.meta
        amp = m.get("amplitude_m")
        if amp is not None:
            try:
                amp = float(amp)
            except (TypeError, ValueError):
                amp = None
            if amp is None or not np.isfinite(amp) or amp <= 0:
                bad = m.get("amplitude_m")
                raise InputError(table.source, f"'# amplitude_m: {bad}' is not a positive length")
        stds = [f"{c}_std" for c in CHANNELS]
        sigma = df[stds].to_numpy(float) if all(c in df for c in stds) else None
        return cls(frequency_hz=df.frequency_Hz.to_numpy(float),
                   magnitude=df[list(CHANNELS)].to_numpy(float), arrangement=str(m["arrangement"]),
                   mass_config=int(m["mass_config"]), mean_pressure_Pa=float(m["mean_pressure_Pa"]),
                   sigma=sigma, amplitude_m=float(amp) if amp is not None else None, source=table.source,
                   synthetic=str(m.get("synthetic", "")).lower() == "true")


    def to_csv(self, path: str | Path) -> None:
        """The inverse of `from_table`: |T|, σ and the setup as a transmissibility CSV (`# key: value`)."""
        from hiscli.io.csvdata import write_transmissibility_csv

        meta = {"arrangement": self.arrangement, "mass_config": self.mass_config,
                "mean_pressure_Pa": self.mean_pressure_Pa, "source": Path(self.source).name,
                **({"amplitude_m": self.amplitude_m} if self.amplitude_m is not None else {}),
                "synthetic": self.synthetic}
        std = ({f"{c}_std": self.sigma[:, j] for j, c in enumerate(CHANNELS)} if self.sigma is not None
               else None)
        write_transmissibility_csv(path, self.frequency_hz, *self.magnitude.T, meta=meta, extra_columns=std)


def model_curve(cfg: RigConfig, data: FRFData, k_v: float, omega: np.ndarray,
                describing: bool = False) -> Transmissibility:
    """The model's transmissibility for `data`'s setup at `k_v` on any axis (e.g. a dense one for plots)."""
    cfg = with_params(cfg, {"k_v_cyl": k_v})
    model = halfcar_from_config(cfg, data.mass_config, data.arrangement, data.mean_pressure_Pa, data.source)
    return model.transmissibility(omega, data.amplitude_m if describing else None)


def epsilon(model_mag: np.ndarray, measured_mag: np.ndarray) -> float:
    """Eq. 8: mean over frequency points of the summed squared magnitude differences (Eq. 9)."""
    d = np.asarray(model_mag) - np.asarray(measured_mag)
    return float(np.sum(d**2) / d.shape[0])


class FRFModel:
    """Model transmissibility magnitudes at a data set's frequencies for parameter values.

    With `describing` the amplitude-dependent elements (gas law, and any nonlinear effect of the
    config) enter as describing functions at the data's drive amplitude; otherwise the model is the
    paper's linear one."""

    def __init__(self, cfg, data: FRFData, describing: bool = False, tol: float = 1e-6):
        self.cfg, self.data, self.describing, self.tol = cfg, data, describing, tol
        self._last: dict | None = None  # the previous describing-function state: a warm start
        if describing and data.amplitude_m is None:
            raise InputError(data.source, "describing functions need the drive amplitude (amplitude_m)")

    def transmissibility(self, values: dict[str, float]) -> Transmissibility:
        cfg = with_params(self.cfg, values) if values else self.cfg
        d = self.data
        model = halfcar_from_config(cfg, d.mass_config, d.arrangement, d.mean_pressure_Pa, d.source)
        if not self.describing:
            return model.transmissibility(d.omega)
        res = model.response(d.omega, d.amplitude_m, start=self._last, tol=self.tol)
        self._last = res.info
        return res.transmissibility

    def magnitudes(self, values: dict[str, float]) -> np.ndarray:
        return self.transmissibility(values).magnitudes()


@dataclass
class Theory2Fit:
    """Eq. 8 best fit of k_v over one or several data sets."""

    k_v: float
    epsilon: float
    epsilon_theory1: float
    k_v_theory1: float
    ci: tuple[float, float]
    profile_k: np.ndarray
    profile_eps: np.ndarray
    per_data: list[dict]
    noise_epsilon: float | None
    label: str = ""
    warnings: list[str] = field(default_factory=list)
    curves: dict = field(default_factory=dict)  # model Transmissibility per data set: theory1, theory2
    describing: bool = False

    def as_dict(self) -> dict:
        return {"k_v": self.k_v, "epsilon": self.epsilon, "k_v_ci95": list(self.ci),
                "epsilon_noise": self.noise_epsilon, "theory1": {"k_v": self.k_v_theory1,
                                                                 "epsilon": self.epsilon_theory1},
                "per_recording": self.per_data, "warnings": self.warnings, "label": self.label}


def fit_theory2(cfg: RigConfig, datasets: Sequence[FRFData], k_v_theory1: float | None = None,
                bounds_factor: float = 30.0, label: str = "", describing: bool = False) -> Theory2Fit:
    """Minimise ε (Eq. 8, pooled over `datasets`) over log k_v, with its profile interval."""
    kv1 = k_v_theory1 if k_v_theory1 is not None else get_param(cfg, "k_v_cyl")
    models = [FRFModel(cfg, d, describing) for d in datasets]
    n_total = sum(d.frequency_hz.size for d in datasets)

    def eps_at(kv: float) -> tuple[float, list[float]]:
        per = [epsilon(m.magnitudes({"k_v_cyl": kv}), m.data.magnitude) for m in models]
        pooled = sum(e * d.frequency_hz.size for e, d in zip(per, datasets, strict=True)) / n_total
        return pooled, per

    eps1, per1 = eps_at(kv1)
    if not np.isfinite(eps1):
        raise InputError(", ".join(d.source for d in datasets),
                         "the model or the transmissibilities overflow: Eq. 8 is not finite")
    lo, hi = np.log10(kv1 / bounds_factor), np.log10(kv1 * bounds_factor)
    opt = minimize_scalar(lambda x: eps_at(10.0**x)[0], bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-5})
    kv = float(10.0**opt.x)
    eps_min, per_min = eps_at(kv)
    # profile interval: where 3n·ln(ε/ε_min) crosses χ²₁(0.95), found by root bracketing in log k_v
    def g(x: float) -> float:
        return 3 * n_total * np.log(eps_at(10.0**x)[0] / eps_min) - CHI2_1_95

    warnings = []
    edges = []
    for end, side in ((lo, "lower"), (hi, "upper")):
        if g(end) <= 0:
            edges.append(end)
            warnings.append(f"the profile interval reaches the {side} edge of the search range "
                            f"({10.0**end:.3g} kg/s/m^4; k_v poorly determined)")
        else:
            edges.append(brentq(g, min(end, opt.x), max(end, opt.x), xtol=1e-5))
    ci = (float(10.0 ** edges[0]), float(10.0 ** edges[1]))
    half = max(opt.x - edges[0], edges[1] - opt.x, 1e-4)
    xs = np.linspace(max(lo, opt.x - 3 * half), min(hi, opt.x + 3 * half), 25)
    grid = 10.0**xs
    prof = np.array([eps_at(k)[0] for k in grid])
    if abs(opt.x - lo) < 1e-3 or abs(opt.x - hi) < 1e-3:
        warnings.append(f"k_v sits at the bound of its search range [{10**lo:.3g}, {10**hi:.3g}]")
    noise = [d.noise_epsilon() for d in datasets]
    noise_eps = (sum(e * d.frequency_hz.size for e, d in zip(noise, datasets, strict=True)) / n_total
                 if all(e is not None for e in noise) else None)
    per_data = [{"source": d.source, "arrangement": d.arrangement, "mean_pressure_Pa": d.mean_pressure_Pa,
                 "epsilon": e, "epsilon_theory1": e1, "epsilon_noise": en}
                for d, e, e1, en in zip(datasets, per_min, per1, noise, strict=True)]
    return Theory2Fit(k_v=kv, epsilon=eps_min, epsilon_theory1=eps1, k_v_theory1=kv1, ci=ci,
                      profile_k=grid, profile_eps=prof, per_data=per_data, noise_epsilon=noise_eps,
                      label=label, warnings=warnings,
                      curves={"theory1": [m.transmissibility({"k_v_cyl": kv1}) for m in models],
                              "theory2": [m.transmissibility({"k_v_cyl": kv}) for m in models]},
                      describing=describing)


def fit_forced_params(cfg: RigConfig, datasets: Sequence[FRFData], params: Sequence[Param],
                      describing: bool = False) -> FitReport:
    """Theory 2 with more free parameters: least squares on the Eq. 9 differences (χ² = n·ε pooled)."""
    models = [FRFModel(cfg, d, describing) for d in datasets]

    def residual(values):
        return np.concatenate([(m.magnitudes(values) - m.data.magnitude).ravel() for m in models])

    return least_squares_fit(residual, params, sigma_known=False)


def table4(rows: Sequence[tuple[str, Theory2Fit]]) -> pd.DataFrame:
    """The paper's Table 4: arrangement, Theory 1 and Theory 2 k_v (×10⁻⁹) and ε (×10²)."""
    return pd.DataFrame([{
        "setup": name,
        "theory1_k_v_e9": f.k_v_theory1 / 1e9, "theory1_epsilon_e2": f.epsilon_theory1 * 1e2,
        "theory2_k_v_e9": f.k_v / 1e9, "theory2_epsilon_e2": f.epsilon * 1e2,
        "theory2_k_v_ci95_e9": f"{f.ci[0] / 1e9:.3f}–{f.ci[1] / 1e9:.3f}",
        "noise_epsilon_e2": (f.noise_epsilon * 1e2) if f.noise_epsilon is not None else float("nan"),
    } for name, f in rows])
