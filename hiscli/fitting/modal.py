"""Theory 1 and calibration: fit config parameters to measured modes (ω_n, ζ of bounce and roll).

Theory 1 (the paper): iterate the cylinder and accumulator valve loss coefficients k_v,cyl, k_v,acc ≥ 0
until the model's complex modes (roots of det B(s) = 0) give the measured bounce and roll damping
ratios.  Calibration frees any other config parameters (e.g. the bore and the effective gas volume)
and fits them to ω_n and ζ of several mass configs at once.

Residuals are (model − measured)/σ.  σ comes from the data's spread (`omega_n_std`, `zeta_std`) when
given; otherwise an assumed relative σ (0.5 % on ω_n, 2 % on ζ) weights the two kinds alike, and the
standard errors are then rescaled by the reduced chi-square where there are spare degrees of freedom.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from hiscli.errors import InputError
from hiscli.fitting.params import FitReport, Param, get_param, kv_verdict, least_squares_fit, with_params
from hiscli.model import halfcar_from_config

if TYPE_CHECKING:
    from hiscli.config.schema import RigConfig

ASSUMED_REL_SIGMA = {"omega_n": 0.005, "zeta": 0.02}
MODES = ("bounce", "roll")


@dataclass
class ModalData:
    """Measured modes: one row per (mass_config, mode) with omega_n_rad_s, zeta and optional stds."""

    rows: pd.DataFrame
    arrangement: str
    mean_pressure_Pa: float
    source: str = ""

    def mass_configs(self) -> list[int]:
        return sorted(int(m) for m in self.rows.mass_config.unique())

    def get(self, mc: int, mode: str) -> pd.Series:
        row = self._index.get((mc, mode))
        if row is None:
            raise InputError(self.source or "modal data", f"no {mode} mode for mass config {mc}")
        return row

    @cached_property
    def _index(self) -> dict[tuple[int, str], pd.Series]:
        """(mass_config, mode) -> the first such row (looked up in every residual evaluation)."""
        out: dict[tuple[int, str], pd.Series] = {}
        for _, r in self.rows.iterrows():
            out.setdefault((int(r.mass_config), str(r["mode"])), r)
        return out

    def has_spread(self) -> bool:
        return self._spread

    @cached_property
    def _spread(self) -> bool:
        return {"omega_n_std", "zeta_std"} <= set(self.rows.columns) and bool(
            self.rows[["omega_n_std", "zeta_std"]].notna().all().all()
            and (self.rows[["omega_n_std", "zeta_std"]] > 0).all().all())

    def sigma(self, row: pd.Series, quantity: str) -> float:
        col = {"omega_n": "omega_n_std", "zeta": "zeta_std"}[quantity]
        val = row[{"omega_n": "omega_n_rad_s", "zeta": "zeta"}[quantity]]
        if self.has_spread():
            return float(row[col])
        return ASSUMED_REL_SIGMA[quantity] * abs(float(val))


class ModalModel:
    """Model modes for a set of mass configs, warm-started from the previous evaluation."""

    def __init__(self, cfg, data: ModalData):
        self.cfg, self.data = cfg, data
        self._last: dict[int, object] = {}

    def modes(self, values: dict[str, float]) -> dict[int, object]:
        cfg = with_params(self.cfg, values) if values else self.cfg
        out = {}
        for mc in self.data.mass_configs():
            model = halfcar_from_config(cfg, mc, self.data.arrangement, self.data.mean_pressure_Pa,
                                        self.data.source or "modal data")
            res = model.modes(guesses=self._last.get(mc))
            if _lost(res):
                res = model.modes()
            self._last[mc] = res
            out[mc] = res
        return out


def _lost(modes) -> list[str]:
    """The fitted modes (bounce, roll) that a model's modes lack."""
    return [m for m in MODES if m not in modes]


def modal_residuals(data: ModalData, modes: dict[int, object], targets: Sequence[str]) -> np.ndarray:
    """(model − measured)/σ per mass config, mode and target.  NaN where the model has no such
    underdamped mode (past critical damping its poles are real): the trust-region least squares then
    rejects the trial step and shrinks its radius."""
    r = []
    for mc in data.mass_configs():
        for mode in MODES:
            row = data.get(mc, mode)
            if mode not in modes[mc]:
                r.extend([np.nan] * len({"omega_n", "zeta"} & set(targets)))
                continue
            m = modes[mc][mode]
            if "omega_n" in targets:
                r.append((m.omega_n - row.omega_n_rad_s) / data.sigma(row, "omega_n"))
            if "zeta" in targets:
                r.append((m.zeta - row.zeta) / data.sigma(row, "zeta"))
    return np.asarray(r)


@dataclass
class ModalFit:
    """A fit of config parameters to modal data, with the model's modes at the optimum."""

    report: FitReport
    data: ModalData
    modes: dict[int, object]
    targets: tuple[str, ...]
    label: str = ""

    def comparison(self, nominal: dict[int, object] | None = None) -> pd.DataFrame:
        rows = []
        for mc in self.data.mass_configs():
            for mode in MODES:
                row = self.data.get(mc, mode)
                d = {"mass_config": mc, "mode": mode,
                     "omega_n_measured": float(row.omega_n_rad_s),
                     "omega_n_fitted": self.modes[mc][mode].omega_n,
                     "zeta_measured": float(row.zeta), "zeta_fitted": self.modes[mc][mode].zeta}
                if nominal is not None:
                    d["omega_n_model"] = nominal[mc][mode].omega_n
                    d["zeta_model"] = nominal[mc][mode].zeta
                rows.append(d)
        return pd.DataFrame(rows)


def fit_modal(cfg: RigConfig, data: ModalData, params: Sequence[Param],
              targets: Sequence[str] = ("omega_n", "zeta"), label: str = "") -> ModalFit:
    """Fit `params` so the model's bounce and roll modes match `data` (bounded least squares)."""
    mm = ModalModel(cfg, data)
    targets = tuple(targets)
    at_start: dict[int, object] = {}  # the modes of the first evaluation

    def residual(values):
        modes = mm.modes(values)
        if not at_start:
            at_start.update(modes)
        return modal_residuals(data, modes, targets)

    sigma_known = data.has_spread()
    n_res = len(data.mass_configs()) * len(MODES) * len(targets)
    assumed = not sigma_known and n_res <= len(params)  # no spare dof: the assumed σ is all there is
    try:
        report = least_squares_fit(residual, params, sigma_known=sigma_known or assumed, widen=sigma_known,
                                   floor_step=True)
    except ValueError as e:  # scipy: "Residuals are not finite in the initial point."
        if "initial point" not in str(e):
            raise
        mc, lost = next((mc, _lost(res)) for mc, res in at_start.items() if _lost(res))
        msg = (f"the model at the fit's start has no underdamped {' or '.join(lost)} mode for mass config "
               f"{mc}: start from a smaller damping")
        raise InputError(data.source or "modal data", msg) from None
    if assumed:
        report.interval_method = ("assumed sigma (0.5 % on ω_n, 2 % on ζ; no σ columns and no spare "
                                  "degrees of freedom to estimate it)")
    if not sigma_known:
        report.warnings.append("the data carry no spread: residuals weighted by an assumed 0.5 % on ω_n "
                               "and 2 % on ζ" + ("" if assumed else ", scaled by the reduced chi2"))
    modes = mm.modes(report.params)
    return ModalFit(report=report, data=data, modes=modes, targets=targets, label=label)


@dataclass
class Theory1Result:
    """Theory 1: k_v,cyl and k_v,acc from measured damping ratios, per mass config and jointly."""

    per_config: dict[int, ModalFit]
    joint: ModalFit
    nominal: dict[int, object]  # model modes with the config's own k_v
    config_kv: dict[str, float]
    warnings: list[str] = field(default_factory=list)

    def table3(self) -> pd.DataFrame:
        """The paper's Table 3: measured, fitted (per-config Theory 1) and model (config k_v) columns."""
        rows = []
        for mc, fit in self.per_config.items():
            r = {"mass_config": mc}
            for mode in MODES:
                meas = fit.data.get(mc, mode)
                r[f"{mode}_omega_n_measured"] = float(meas.omega_n_rad_s)
                r[f"{mode}_omega_n_fitted"] = fit.modes[mc][mode].omega_n
                r[f"{mode}_omega_n_model"] = self.nominal[mc][mode].omega_n
                r[f"{mode}_zeta_measured_pct"] = 100 * float(meas.zeta)
                r[f"{mode}_zeta_fitted_pct"] = 100 * fit.modes[mc][mode].zeta
                r[f"{mode}_zeta_model_pct"] = 100 * self.nominal[mc][mode].zeta
            p = fit.report.params
            r["k_v_cyl_e9"] = p["k_v_cyl"] / 1e9
            r["k_v_acc_e9"] = p["k_v_acc"] / 1e9
            rows.append(r)
        return pd.DataFrame(rows)

    def intervals(self) -> pd.DataFrame:
        """One row per fit (each mass config, then joint): k_v,cyl and k_v,acc (×10⁻⁹), their 95 %
        intervals and how the interval was obtained."""
        rows = []
        for name, fit in [*((str(mc), f) for mc, f in self.per_config.items()), ("joint", self.joint)]:
            rep = fit.report
            ci = rep.ci95()
            rows.append({"fit": name, **{f"{k}_e9": rep.params[k] / 1e9 for k in ("k_v_cyl", "k_v_acc")},
                         **{f"{k}_ci95_e9": f"{ci[k][0] / 1e9:.3f}–{ci[k][1] / 1e9:.3f}"
                            for k in ("k_v_cyl", "k_v_acc")},
                         "interval_method": rep.interval_method, "verdict": verdict(rep)})
        return pd.DataFrame(rows)

    def as_dict(self) -> dict:
        """Theory 1 as summary.json holds it (`fitting.results.Theory1Summary`, where its keys are)."""
        from hiscli.fitting.results import Theory1Summary

        return Theory1Summary.from_result(self).dump()


def verdict(report: FitReport) -> str:
    """"ok" or "unusable: ..." for a Theory 1 fit: k_v,cyl must be a damper valve's, inside its search
    bounds, and the fit must have converged (k_v,acc = 0 at its bound is a rig without accumulator valve)."""
    if not report.success:
        return f"unusable: the fit did not converge ({report.message})"
    return kv_verdict(report.params["k_v_cyl"], "k_v_cyl" in report.at_bound(), "k_v,cyl")


def theory1(cfg: RigConfig, data: ModalData, k_v_cyl0: float | None = None) -> Theory1Result:
    """Fit k_v,cyl, k_v,acc ≥ 0 to the bounce and roll ζ of each mass config and of all jointly."""
    kv0 = k_v_cyl0 if k_v_cyl0 is not None else get_param(cfg, "k_v_cyl")
    kv_acc_cfg = get_param(cfg, "k_v_acc")
    nominal = ModalModel(cfg, data).modes({})

    def params():
        return [Param("k_v_cyl", kv0, 0.0, 1e13, scale=1e9), Param("k_v_acc", 0.0, 0.0, 1e13, scale=1e9)]

    per = {}
    for mc in data.mass_configs():
        sub = ModalData(data.rows[data.rows.mass_config == mc], data.arrangement, data.mean_pressure_Pa,
                        data.source)
        per[mc] = fit_modal(cfg, sub, params(), targets=("zeta",), label=f"mass config {mc}")
    joint = fit_modal(cfg, data, params(), targets=("zeta",), label="joint")
    return Theory1Result(per_config=per, joint=joint, nominal=nominal,
                         config_kv={"k_v_cyl": kv0, "k_v_acc": kv_acc_cfg})
