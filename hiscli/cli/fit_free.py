"""`his fit-free`: free-decay modal identification, Theory 1 and calibration (the paper's Table 3)."""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np
import pandas as pd

from hiscli.cli.common import (
    config_argument,
    echo,
    echo_import_warnings,
    figures_option,
    load,
    out_option,
    output_folder,
    parse_free,
    progress_bar,
    read_any_recording,
    recordings_label,
    set_option,
)
from hiscli.config import config_to_si_dict
from hiscli.config.setup import check_mass_config
from hiscli.errors import InputError
from hiscli.fitting.modal import ModalData, fit_modal, theory1
from hiscli.fitting.results import (
    FitFreeResult,
    FitReportSummary,
    FreeRecording,
    FreeSetup,
    MeasuredMode,
    Theory1Summary,
)
from hiscli.output.folders import atomic_output, check_target
from hiscli.output.provenance import provenance
from hiscli.output.style import save
from hiscli.output.tables import fmt_pm, write_table
from hiscli.plots.figures import plot_decays, plot_modal_comparison, plot_zeta_vs_amplitude


def _modal_rows(path: Path):
    """(rows for ModalData, setup, per-recording summary, decay result or None) from one input file."""
    if path.suffix.lower() == ".csv":
        from hiscli.io.csvdata import read_modal_csv

        t = read_modal_csv(path)
        for key in ("arrangement", "mean_pressure_Pa"):
            if key not in t.meta:
                raise InputError(str(path), f"needs a '# {key}: ...' line (the setup of the measurements)")
        setup = (str(t.meta["arrangement"]), float(t.meta["mean_pressure_Pa"]))
        recs = []
        for mc, g in t.data.groupby("mass_config"):
            modes = {}
            for _, r in g.iterrows():
                modes[r["mode"]] = MeasuredMode(omega_n_rad_s=float(r.omega_n_rad_s), zeta=float(r.zeta),
                                                omega_n_std=float(r.get("omega_n_std", np.nan)),
                                                zeta_std=float(r.get("zeta_std", np.nan)))
            recs.append(FreeRecording(file=str(path), mass_config=int(mc), modes=modes))
        return t.data.to_dict("records"), setup, recs, None
    from hiscli.analysis.decay import analyse_free_decay

    rec = read_any_recording(path, "free-decay")
    res = analyse_free_decay(rec, str(path))
    rows, modes = [], {}
    for mode in ("bounce", "roll"):
        n = res.n_events.get(mode, 0)
        if n == 0:
            raise InputError(str(path), f"no event identified the {mode} mode")
        mean, std = res.mean[mode], res.std[mode]
        sem = {k: (std[k] / np.sqrt(n) if n > 1 and np.isfinite(std[k]) else np.nan)
               for k in ("omega_n", "zeta")}
        modes[mode] = MeasuredMode(omega_n_rad_s=mean["omega_n"], zeta=mean["zeta"],
                                   omega_n_std=std["omega_n"], zeta_std=std["zeta"], n_events=n,
                                   omega_n_sem=sem["omega_n"], zeta_sem=sem["zeta"])
        rows.append({"mass_config": rec.mass_config, "mode": mode, "omega_n_rad_s": mean["omega_n"],
                     "zeta": mean["zeta"], "omega_n_std": sem["omega_n"], "zeta_std": sem["zeta"]})
    summary = FreeRecording(file=str(path), mass_config=rec.mass_config, modes=modes,
                            events=res.table().to_dict("records"), import_warnings=res.import_warnings)
    return rows, (rec.arrangement, rec.mean_pressure_Pa), [summary], res


def _figures(t3, decays: list, tmp: Path) -> None:
    """Model against measured modes; each recording's decays against their modal fits; ζ against amplitude."""
    save(plot_modal_comparison(t3), tmp / "modes_model_vs_measured")
    for p, res in decays:
        save(plot_decays(res, title=str(p)), tmp / f"decays_{Path(p).stem}")
    if decays:
        save(plot_zeta_vs_amplitude([r.zeta_vs_amplitude for _, r in decays],
                                    [Path(p).stem for p, _ in decays]), tmp / "zeta_vs_amplitude")


@click.command("fit-free")
@config_argument
@click.argument("recordings", nargs=-1, required=True, type=click.Path(dir_okay=False, path_type=Path))
@click.option("--free", "free", default=None, metavar="PATH[,PATH...]",
              help="Calibrate these config parameters to ω_n and ζ "
                   "(e.g. cylinder.bore,accumulator.gas_volume).")
@set_option
@figures_option
@out_option("fit-free")
def command(config, recordings, free, overrides, figures, out, force):
    """Free-decay analysis and Theory 1: ω_n and ζ of bounce and roll, then the valve loss coefficients.

    RECORDINGS are free-decay HDF5 files (one per mass config; each impulse is fitted by a multi-channel
    sum of damped exponentials) or a modal CSV such as data/paper-table3.csv.  Theory 1 fits k_v,cyl and
    k_v,acc ≥ 0 so the model's complex modes give the measured damping ratios, per mass config and
    jointly.  --free also calibrates other parameters to ω_n and ζ of all mass configs.

    \b
    Examples:
      his fit-free configs/uts-halfcar.yaml data/paper-table3.csv
      his fit-free configs/uts-halfcar.yaml rig_data/nominal/free-decay_mc*_ao_10bar.h5
      his fit-free configs/uts-halfcar.yaml data/paper-table3.csv --free cylinder.bore,accumulator.gas_volume
    """
    cfg = load(config, overrides)
    free_params = parse_free(cfg, free)
    out = output_folder(out, "fit-free", recordings_label(recordings))
    check_target(out, force)
    rows, setups, rec_summaries, decays = [], set(), [], []
    with progress_bar("fit-free", len(recordings)) as bar:
        for p in recordings:
            bar.set_postfix_str(Path(p).name, refresh=False)
            r, setup, summ, res = _modal_rows(p)
            bar.update(1)
            for mc in sorted({int(row["mass_config"]) for row in r}):  # the file that holds it, named
                check_mass_config(cfg, mc, f"{p}: mass_config")
            echo_import_warnings(p, res.import_warnings if res is not None else [])
            rows += r
            setups.add(setup)
            rec_summaries += summ
            if res is not None:
                decays.append((p, res))
    if len(setups) > 1:
        mixed = "; ".join(f"{a} at {p / 1e5:g} bar" for a, p in sorted(setups))
        raise InputError(", ".join(map(str, recordings)), f"the inputs mix setups: {mixed}")
    df = pd.DataFrame(rows)
    dup = df.duplicated(["mass_config", "mode"])
    if dup.any():
        mc = int(df[dup].mass_config.iloc[0])
        raise InputError(", ".join(map(str, recordings)), f"mass config {mc} is given twice")
    arrangement, pressure = setups.pop()
    data = ModalData(df, arrangement, pressure, ", ".join(map(str, recordings)))
    t1 = theory1(cfg, data)
    calib = fit_modal(cfg, data, free_params, targets=("omega_n", "zeta")) if free_params else None
    t3 = t1.table3()
    with atomic_output(out, force) as tmp:
        write_table(t3, tmp / "table3", formats=("csv", "md", "tex"),
                    caption=f"Bounce and roll ω_n (rad/s), ζ (%) and Theory 1 k_v (×10⁹ kg s⁻¹ m⁻⁴): "
                            f"{arrangement}, {pressure / 1e5:g} bar")
        write_table(t1.intervals(), tmp / "theory1_intervals", formats=("csv", "md"),
                    caption="Theory 1 k_v (×10⁹ kg s⁻¹ m⁻⁴) with 95 % intervals and how each was obtained")
        for p, res in decays:
            res.table().to_csv(tmp / f"events_{Path(p).stem}.csv", index=False)
        if figures:
            _figures(t3, decays, tmp)
        if calib is not None:
            write_table(calib.report.table(), tmp / "calibration", formats=("csv", "md"))
            write_table(calib.comparison(t1.nominal), tmp / "calibration_modes", formats=("csv", "md"))
        result = FitFreeResult(
            setup=FreeSetup(arrangement=arrangement, mean_pressure_Pa=pressure),
            recordings=rec_summaries,
            theory1=Theory1Summary.from_result(t1),
            calibration=FitReportSummary.from_report(calib.report) if calib else None,
            provenance=provenance(config, list(recordings), config_to_si_dict(cfg)),
        )
        result.write(tmp / "summary.json")
    echo(f"his fit-free: {len(recordings)} input(s), {arrangement}, {pressure / 1e5:g} bar -> {out}")
    cols = ["mass_config"] + [f"{m}_{q}" for m in ("bounce", "roll")
                              for q in ("omega_n_measured", "omega_n_fitted", "zeta_measured_pct",
                                        "zeta_fitted_pct")] + ["k_v_cyl_e9", "k_v_acc_e9"]
    echo(t3[cols].to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    jp = t1.joint.report
    echo(f"Theory 1, joint: k_v,cyl = {fmt_pm(jp.params['k_v_cyl'], jp.stderr[0])}, "
         f"k_v,acc = {fmt_pm(jp.params['k_v_acc'], jp.stderr[1])} kg s^-1 m^-4")
    lo, hi = jp.ci95()["k_v_cyl"]
    echo(f"  95 % interval of k_v,cyl: {lo:.4g}–{hi:.4g} ({jp.interval_method})")
    v = result.theory1.verdict
    if v != "ok":
        echo(f"  Theory 1: UNUSABLE: {v.removeprefix('unusable: ')}")
    for w in jp.warnings:
        echo(f"warning: {w}")
    if calib is not None:
        echo("calibration:")
        echo(str(calib.report))
