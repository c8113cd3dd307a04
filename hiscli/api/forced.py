"""`fit_forced`: Theory 2, the valve loss coefficient from stepped-sine or broadband transmissibilities."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from hiscli.api._common import noop, rig_config, run_provenance
from hiscli.fitting.results import (
    FitForcedResult,
    FitReportSummary,
    ForcedRecording,
    KvEpsilon,
    Theory2Summary,
)
from hiscli.output.tables import write_table
from hiscli.units import hz_to_rad

CHANNELS = ("wheel_right", "bounce", "roll")
TABLE4_CAPTION = ("Valve loss coefficients and sum-of-squares error (Eq. 8), forced vibration. "
                  "theory2_k_v_ci95_e9: 95 % interval, obtained as interval_method says; "
                  "noise_epsilon_e2: the ε that noise alone explains, from the σ columns or "
                  "estimated from the residuals (noise_source)")


def fit_forced(config, recordings, *, kv: str | float | None = None, free: str | None = None,
               describing: bool = False, fmax: float = 20.0, use_phase: bool = False, overrides=(),
               progress=noop) -> FitForcedResult:
    """Fit k_v by the paper's Eq. 8 (Theory 2, `his fit-forced`), each recording alone and all together.
    `kv` is the Theory 1 k_v to compare with (a number in SI or a unit string; default the config's),
    `free` a comma list of config parameters fitted jointly with k_v.  The result's `.work` holds the
    datasets, the fits, table4 and the free fit; `.write(folder)` writes what the CLI writes.
    A vehicle topology config (`stations:`) fits its valve groups to post-rig sweeps instead
    (`hiscli.api.vehicle_forced`)."""
    from types import SimpleNamespace

    if _vehicle(config):
        from hiscli.api.options import parse_kv
        from hiscli.api.vehicle_forced import fit_forced_vehicle

        kv = parse_kv(kv) if isinstance(kv, str) else kv
        return fit_forced_vehicle(config, recordings, kv=kv, fmax=fmax, overrides=overrides,
                                  progress=progress, free=free, describing=describing, use_phase=use_phase)

    from hiscli.analysis.frf import load_frf, unique_labels
    from hiscli.api.options import parse_free, parse_kv
    from hiscli.fitting.forced import fit_forced_params, fit_theory2, table4
    from hiscli.fitting.params import Param, get_param

    cfg, path = rig_config(config, overrides)
    kv1 = get_param(cfg, "k_v_cyl") if kv is None else parse_kv(kv) if isinstance(kv, str) else float(kv)
    free_params = parse_free(cfg, free, kv_always_free=True)
    recordings = [Path(p) for p in recordings]
    datasets = []
    for p in recordings:
        progress(f"reading {p.name}")
        datasets.append(load_frf(p, fmax))
    fits = []
    for d, label in zip(datasets, unique_labels(datasets), strict=True):
        progress(f"Theory 2: {label}")
        fits.append((label, fit_theory2(cfg, [d], kv1, describing=describing, label=label,
                                        use_phase=use_phase)))
    joint = None
    if len(datasets) > 1:
        progress("joint fit")
        joint = fit_theory2(cfg, datasets, kv1, describing=describing, label="joint", use_phase=use_phase)
    rows = fits + ([("joint", joint)] if joint else [])
    extra = None
    if free_params:
        start = [Param("k_v_cyl", kv1, 0.0, 1e13, scale=1e9), *free_params]
        extra = fit_forced_params(cfg, datasets, start, describing=describing, use_phase=use_phase)
    best = joint or fits[0][1]
    result = FitForcedResult(
        theory2=Theory2Summary.from_fit(best, headline=True),
        theory1=KvEpsilon(k_v=best.k_v_theory1, epsilon=best.epsilon_theory1),
        model="describing functions at the drive amplitude" if describing else "linear (paper)",
        objective="complex Eq. 8 (relative residuals, phase used)" if use_phase else "Eq. 8 (magnitudes)",
        recordings=[_recording(fit, d, name, i) for i, ((name, fit), d) in enumerate(zip(fits, datasets,
                                                                                            strict=True))],
        joint=Theory2Summary.from_fit(joint) if joint else None,
        free_fit=FitReportSummary.from_report(extra) if extra else None,
        provenance=run_provenance(path, recordings, cfg),
    )
    result._work = SimpleNamespace(datasets=datasets, fits=fits, joint=joint, rows=rows, table4=table4(rows),
                                   free_fit=extra)

    def files(tmp: Path, out: Path, figures: bool) -> None:
        write_table(result.work.table4, tmp / "table4", formats=("csv", "md", "tex"), caption=TABLE4_CAPTION)
        for i, ((name, fit), d) in enumerate(zip(fits, datasets, strict=True)):
            stem = _stem(i, d)
            _curves_table(fit, d).to_csv(tmp / f"transmissibility_{stem}.csv", index=False)
            d.to_csv(tmp / f"measured_{stem}.csv")  # the measured |T| in the input format: it reads back
            if _broadband(d) is not None:
                d.processed.table().to_csv(tmp / f"broadband_{stem}.csv", index=False)
            if figures:
                _fit_figures(cfg, d, name, fit, fmax, describing, tmp, stem)
        if figures:
            _measured_figures(datasets, fmax, tmp)

    result._files = files
    return result


def _vehicle(config) -> bool:
    """A vehicle topology config: a VehicleConfig, or a file with a top-level `stations:`."""
    from hiscli.config.topology import VehicleConfig, is_vehicle_config

    if isinstance(config, VehicleConfig):
        return True
    return isinstance(config, str | Path) and Path(config).is_file() and is_vehicle_config(config)


def _stem(i: int, d) -> str:
    return f"{i:02d}_{Path(d.source).stem}"


def _broadband(d):
    """A broadband recording's H1 estimate, else None."""
    return d.processed if hasattr(d.processed, "summary") else None


def _recording(fit, d, name: str, i: int) -> ForcedRecording:
    stem, bb = _stem(i, d), _broadband(d)
    return ForcedRecording(
        file=str(d.source), setup=name, arrangement=d.arrangement,
        mean_pressure_Pa=d.mean_pressure_Pa, mass_config=d.mass_config,
        transmissibility_csv=f"transmissibility_{stem}.csv", measured_csv=f"measured_{stem}.csv",
        steps_excluded=d.excluded, import_warnings=d.import_warnings,
        **Theory2Summary.from_fit(fit).dump(),
        **({"broadband": {**bb.summary(), "csv": f"broadband_{stem}.csv"}} if bb else {}))


def _curves_table(fit, d) -> pd.DataFrame:
    """The measured |T| per channel, then Theory 1's and 2's (and σ where the data have it)."""
    t1, t2 = fit.curves["theory1"][0], fit.curves["theory2"][0]
    cols = {"frequency_Hz": d.frequency_hz}
    for j, ch in enumerate(CHANNELS):
        cols[ch] = d.magnitude[:, j]
    for j, ch in enumerate(CHANNELS):
        cols[f"{ch}_theory1"] = np.abs(getattr(t1, ch))
        cols[f"{ch}_theory2"] = np.abs(getattr(t2, ch))
        if d.sigma is not None:
            cols[f"{ch}_std"] = d.sigma[:, j]
    return pd.DataFrame(cols)


def _fit_figures(cfg, d, name: str, fit, fmax: float, describing: bool, tmp: Path, stem: str) -> None:
    """theory_<stem>: measured against Theory 1 and 2 on a dense axis; profile_<stem>: ε against k_v with the
    profile's own interval."""
    from hiscli.fitting.forced import model_curve
    from hiscli.output.style import save
    from hiscli.plots.figures import plot_profile, plot_transmissibility

    dense = hz_to_rad(np.linspace(0.05, fmax, 400))
    c1 = model_curve(cfg, d, fit.k_v_theory1, dense, describing)
    c2 = model_curve(cfg, d, fit.k_v, dense, describing)
    fig = plot_transmissibility([c1, c2], [f"Theory 1 (k_v {fit.k_v_theory1 / 1e9:.4g}e9)",
                                           f"Theory 2 (k_v {fit.k_v / 1e9:.4g}e9)"],
                                measured=[d.as_transmissibility()], measured_labels=["measured"],
                                title=f"{name}: measured against Theory 1 and 2", fmax_hz=fmax,
                                styles=[{"color": "C1", "ls": "--"}, {"color": "C0"}])
    save(fig, tmp / f"theory_{stem}")
    save(plot_profile(fit.profile_k, fit.profile_eps, fit.k_v, fit.ci_profile or fit.ci,
                      fit.k_v_theory1, name), tmp / f"profile_{stem}")


def _measured_figures(datasets: list, fmax: float, tmp: Path) -> None:
    """measured_<arrangement>: the measured transmissibilities of each arrangement, one curve per pressure
    (and file, where two share one)."""
    from hiscli.analysis.frf import unique_labels
    from hiscli.output.style import save
    from hiscli.plots.figures import plot_transmissibility

    for arr in sorted({d.arrangement for d in datasets}):
        sel = sorted((d for d in datasets if d.arrangement == arr), key=lambda d: d.mean_pressure_Pa)
        fig = plot_transmissibility([], measured=[d.as_transmissibility() for d in sel],
                                    measured_labels=unique_labels(
                                        sel, lambda d: f"{d.mean_pressure_Pa / 1e5:g} bar"),
                                    title=f"Measured transmissibilities: {arr}", fmax_hz=fmax,
                                    measured_line="-")
        save(fig, tmp / f"measured_{arr}")
