"""`fit_free`: free-decay modal identification, Theory 1 and calibration (the paper's Table 3)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from hiscli.api._common import noop, rig_config, run_provenance
from hiscli.api.options import parse_free, read_any_recording
from hiscli.config.setup import check_mass_config
from hiscli.errors import InputError
from hiscli.fitting.results import (
    FitFreeResult,
    FitReportSummary,
    FreeRecording,
    FreeSetup,
    MeasuredMode,
    Theory1Summary,
)
from hiscli.output.tables import write_table


def fit_free(config, recordings, *, free: str | None = None, overrides=(), progress=noop) -> FitFreeResult:
    """ω_n and ζ of bounce and roll from free decays (HDF5, one per mass config) or a modal CSV, then
    Theory 1's valve loss coefficients (`his fit-free`); `free` (a comma list of config parameters) also
    calibrates those to ω_n and ζ.  The result's `.work` holds table3, the Theory 1 result, the decays and
    the calibration; `.write(folder)` writes what the CLI writes.  A vehicle topology config (a file with
    top-level `stations:`) takes version-3 recordings instead (`hiscli.api.vehicle_free`)."""
    from types import SimpleNamespace

    from hiscli.config.topology import is_vehicle_config
    from hiscli.fitting.modal import ModalData, fit_modal, theory1

    if isinstance(config, str | Path) and is_vehicle_config(config):
        from hiscli.api.vehicle_free import fit_free_vehicle

        if free:
            raise InputError("--free", "applies to half-car rig configs, not to vehicle topology configs")
        return fit_free_vehicle(config, recordings, overrides=overrides, progress=progress)
    cfg, path = rig_config(config, overrides)
    free_params = parse_free(cfg, free)
    recordings = [Path(p) for p in recordings]
    rows, setups, rec_summaries, decays = [], set(), [], []
    for p in recordings:
        progress(p.name)
        r, setup, summ, res = _modal_rows(p)
        for mc in sorted({int(row["mass_config"]) for row in r}):  # the file that holds it, named
            check_mass_config(cfg, mc, f"{p}: mass_config")
        rows += r
        setups.add(setup)
        rec_summaries += summ
        if res is not None:
            decays.append((p, res))
    names = ", ".join(map(str, recordings))
    if len(setups) > 1:
        mixed = "; ".join(f"{a} at {p / 1e5:g} bar" for a, p in sorted(setups))
        raise InputError(names, f"the inputs mix setups: {mixed}")
    df = pd.DataFrame(rows)
    dup = df.duplicated(["mass_config", "mode"])
    if dup.any():
        raise InputError(names, f"mass config {int(df[dup].mass_config.iloc[0])} is given twice")
    arrangement, pressure = setups.pop()
    data = ModalData(df, arrangement, pressure, names)
    t1 = theory1(cfg, data)
    calib = fit_modal(cfg, data, free_params, targets=("omega_n", "zeta")) if free_params else None
    result = FitFreeResult(
        setup=FreeSetup(arrangement=arrangement, mean_pressure_Pa=pressure),
        recordings=rec_summaries,
        theory1=Theory1Summary.from_result(t1),
        calibration=FitReportSummary.from_report(calib.report) if calib else None,
        provenance=run_provenance(path, recordings, cfg),
    )
    t3 = t1.table3()
    result._work = SimpleNamespace(table3=t3, theory1=t1, decays=decays, calibration=calib)

    def files(tmp: Path, out: Path, figures: bool) -> None:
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

    result._files = files
    return result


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
    from hiscli.io.vehicle_format import VehicleRecording

    rec = read_any_recording(path, "free-decay")
    if isinstance(rec, VehicleRecording):
        raise InputError(str(path), f"is a vehicle recording (format version 3, of {rec.vehicle!r}); give it "
                                    "with that vehicle's topology config")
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
    from hiscli.output.style import save
    from hiscli.plots.figures import plot_decays, plot_modal_comparison, plot_zeta_vs_amplitude

    save(plot_modal_comparison(t3), tmp / "modes_model_vs_measured")
    for p, res in decays:
        save(plot_decays(res, title=str(p)), tmp / f"decays_{Path(p).stem}")
    if decays:
        save(plot_zeta_vs_amplitude([r.zeta_vs_amplitude for _, r in decays],
                                    [Path(p).stem for p, _ in decays]), tmp / "zeta_vs_amplitude")
