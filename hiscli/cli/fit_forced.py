"""`his fit-forced`: Theory 2 — the valve loss coefficient from stepped-sine transmissibilities."""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np
import pandas as pd

from hiscli.analysis.frf import unique_labels
from hiscli.cli.common import (
    config_argument,
    echo,
    echo_import_warnings,
    figures_option,
    load,
    load_forced,
    out_option,
    output_folder,
    parse_free,
    parse_kv,
    progress_bar,
    recordings_label,
    set_option,
)
from hiscli.config import config_to_si_dict
from hiscli.fitting.forced import PROFILE_NOTE, fit_forced_params, fit_theory2, model_curve, table4
from hiscli.fitting.params import Param, get_param
from hiscli.fitting.results import (
    FitForcedResult,
    FitReportSummary,
    ForcedRecording,
    KvEpsilon,
    Theory2Summary,
)
from hiscli.output.folders import atomic_output, check_target
from hiscli.output.provenance import provenance
from hiscli.output.style import save
from hiscli.output.tables import write_table
from hiscli.plots.figures import plot_profile, plot_transmissibility
from hiscli.units import hz_to_rad


def _fit_figures(cfg, d, name: str, fit, fmax: float, describing: bool, tmp: Path, stem: str) -> None:
    """theory_<stem>: measured against Theory 1 and 2 on a dense axis; profile_<stem>: ε against k_v with the
    profile's own interval."""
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
    for arr in sorted({d.arrangement for d in datasets}):
        sel = sorted((d for d in datasets if d.arrangement == arr), key=lambda d: d.mean_pressure_Pa)
        fig = plot_transmissibility([], measured=[d.as_transmissibility() for d in sel],
                                    measured_labels=unique_labels(
                                        sel, lambda d: f"{d.mean_pressure_Pa / 1e5:g} bar"),
                                    title=f"Measured transmissibilities: {arr}", fmax_hz=fmax,
                                    measured_line="-")
        save(fig, tmp / f"measured_{arr}")


@click.command("fit-forced")
@config_argument
@click.argument("recordings", nargs=-1, required=True, type=click.Path(dir_okay=False, path_type=Path))
@click.option("--kv", default=None, help="Theory 1 k_v to compare with (default: the config's).")
@click.option("--free", "free", default=None, metavar="PATH[,PATH...]",
              help="Also fit these config parameters jointly with k_v (e.g. accumulator.gas_volume).")
@click.option("--describing-functions/--linear", "describing", default=False, show_default=True,
              help="Model the gas law (and any nonlinear effect of the config) at the drive amplitude.")
@click.option("--fmax", type=float, default=20.0, show_default=True, help="Highest frequency used (Hz).")
@click.option("--use-phase", "use_phase", is_flag=True,
              help="Complex Eq. 8: fit phase as well as magnitude, ε over relative complex residuals "
                   "|T_model − T_measured|²/|T_measured|² (recordings only, not CSVs).")
@set_option
@figures_option
@out_option("fit-forced")
def command(config, recordings, kv, free, describing, fmax, use_phase, overrides, figures, out, force):
    """Fit k_v to stepped-sine or broadband transmissibilities by the paper's Eq. 8 (Theory 2).

    RECORDINGS are stepped-sine or broadband HDF5 files or transmissibility CSVs.  A broadband
    recording is turned into H1 transmissibilities against its drive channel, with σ and Eq. 8 weights
    from the coherence (hiscli.analysis.broadband).  Each is fitted alone, and all together.  Writes
    table4.csv/.md/.tex (Theory 1 and Theory 2 k_v ×10⁻⁹ and ε ×10²), one transmissibility CSV per
    recording with the measured and fitted curves, summary.json and figures in the paper's form
    (measured transmissibilities per arrangement; measured against Theory 1 and 2).

    \b
    Examples:
      his fit-forced configs/uts-halfcar.yaml rig_data/nominal/stepped-sine_mc4_ao_20bar.h5
      his fit-forced configs/uts-halfcar.yaml rig_data/nominal/stepped-sine_mc4_*.h5 \\
          --free accumulator.gas_volume
    """
    cfg = load(config, overrides)
    kv1 = parse_kv(kv) if kv is not None else get_param(cfg, "k_v_cyl")
    free_params = parse_free(cfg, free, kv_always_free=True)
    out = output_folder(out, "fit-forced", recordings_label(recordings))
    check_target(out, force)
    with progress_bar("fit-forced", 2 * len(recordings) + (len(recordings) > 1)) as bar:
        datasets = []
        for p in recordings:
            bar.set_postfix_str(f"reading {Path(p).name}", refresh=False)
            datasets.append(load_forced(p, fmax))
            bar.update(1)
            echo_import_warnings(p, datasets[-1].import_warnings)
        fits = []
        for d, label in zip(datasets, unique_labels(datasets), strict=True):
            bar.set_postfix_str(f"Theory 2: {label}", refresh=False)
            fits.append((label, fit_theory2(cfg, [d], kv1, describing=describing, label=label,
                                            use_phase=use_phase)))
            bar.update(1)
        bar.set_postfix_str("joint fit", refresh=False)
        joint = (fit_theory2(cfg, datasets, kv1, describing=describing, label="joint", use_phase=use_phase)
                 if len(datasets) > 1 else None)
    rows = fits + ([("joint", joint)] if joint else [])
    t4 = table4(rows)
    extra = None
    if free_params:
        start = [Param("k_v_cyl", kv1, 0.0, 1e13, scale=1e9), *free_params]
        extra = fit_forced_params(cfg, datasets, start, describing=describing, use_phase=use_phase)
    with atomic_output(out, force) as tmp:
        write_table(t4, tmp / "table4", formats=("csv", "md", "tex"),
                    caption="Valve loss coefficients and sum-of-squares error (Eq. 8), forced vibration. "
                            "theory2_k_v_ci95_e9: 95 % interval, obtained as interval_method says; "
                            "noise_epsilon_e2: the ε that noise alone explains, from the σ columns or "
                            "estimated from the residuals (noise_source)")
        per = []
        for i, ((name, fit), d) in enumerate(zip(fits, datasets, strict=True)):
            stem = f"{i:02d}_{Path(d.source).stem}"
            t1, t2 = fit.curves["theory1"][0], fit.curves["theory2"][0]
            cols = {"frequency_Hz": d.frequency_hz}
            for j, ch in enumerate(("wheel_right", "bounce", "roll")):
                cols[ch] = d.magnitude[:, j]
            for j, ch in enumerate(("wheel_right", "bounce", "roll")):
                cols[f"{ch}_theory1"] = np.abs(getattr(t1, ch))
                cols[f"{ch}_theory2"] = np.abs(getattr(t2, ch))
                if d.sigma is not None:
                    cols[f"{ch}_std"] = d.sigma[:, j]
            pd.DataFrame(cols).to_csv(tmp / f"transmissibility_{stem}.csv", index=False)
            d.to_csv(tmp / f"measured_{stem}.csv")  # the measured |T| in the input format: it reads back
            bb = d.processed if hasattr(d.processed, "summary") else None  # a broadband H1 estimate
            if bb is not None:
                bb.table().to_csv(tmp / f"broadband_{stem}.csv", index=False)
            if figures:
                _fit_figures(cfg, d, name, fit, fmax, describing, tmp, stem)
            per.append(ForcedRecording(
                file=str(d.source), setup=name, arrangement=d.arrangement,
                mean_pressure_Pa=d.mean_pressure_Pa, mass_config=d.mass_config,
                transmissibility_csv=f"transmissibility_{stem}.csv", measured_csv=f"measured_{stem}.csv",
                steps_excluded=d.excluded, import_warnings=d.import_warnings,
                **Theory2Summary.from_fit(fit).dump(),
                **({"broadband": {**bb.summary(), "csv": f"broadband_{stem}.csv"}} if bb else {})))
        if figures:
            _measured_figures(datasets, fmax, tmp)
        best = joint or fits[0][1]
        result = FitForcedResult(
            theory2=Theory2Summary.from_fit(best, headline=True),
            theory1=KvEpsilon(k_v=best.k_v_theory1, epsilon=best.epsilon_theory1),
            model="describing functions at the drive amplitude" if describing else "linear (paper)",
            objective=("complex Eq. 8 (relative residuals, phase used)" if use_phase
                       else "Eq. 8 (magnitudes)"),
            recordings=per,
            joint=Theory2Summary.from_fit(joint) if joint else None,
            free_fit=FitReportSummary.from_report(extra) if extra else None,
            provenance=provenance(config, list(recordings), config_to_si_dict(cfg)),
        )
        result.write(tmp / "summary.json")
    echo(f"his fit-forced: {len(datasets)} recording(s) -> {out}")
    for d in datasets:
        if hasattr(d.processed, "summary"):  # broadband: how the H1 estimate went
            b = d.processed.summary()
            low = sum(len(v) for v in b["low_coherence_Hz"].values())
            echo(f"broadband {Path(d.source).name}: H1 at {b['n_frequencies']} frequencies "
                 f"(Δf {b['resolution_Hz']:.3g} Hz, {b['method']}), coherence median "
                 + ", ".join(f"{k} {v:.3f}" for k, v in b["coherence_median"].items())
                 + f"; {len(b['dropped_Hz'])} bins dropped (drive coherence < "
                 f"{b['min_drive_coherence']:.3f}), {low} output values with coherence < "
                 f"{b['min_coherence']:g} weighted 0")
    short = t4.drop(columns=["interval_method", "noise_source"])
    short["verdict"] = short.verdict.str.split(":").str[0]  # ok, unusable or misfit; the reasons follow
    echo(short.to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    for name, f in rows:
        echo(f"  {name}: k_v interval from {f.interval_method}; noise ε {f.noise_source}")
        if f.verdict != "ok":
            word, _, why = f.verdict.partition(": ")
            echo(f"  {name}: {'MODEL MISFIT' if word == 'misfit' else 'UNUSABLE'}: {why}")
    echo(f"  note: {PROFILE_NOTE}")
    if extra:
        echo(str(extra))
    for d in datasets:
        gated = [e for e in d.excluded if not e["problem"].startswith("SNR")]
        for e in gated:
            echo(f"unusable step ({d.source}:/steps/{e['step']}, left out): {e['problem']}")
        if len(d.excluded) > len(gated):
            echo(f"note ({d.source}): {len(d.excluded) - len(gated)} step(s) left out for a low drive SNR")
    for _, f in rows:
        for w in f.warnings:
            echo(f"warning ({f.label or 'fit'}): {w}")
