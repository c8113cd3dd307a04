"""`his fit-forced`: Theory 2 — the valve loss coefficient from stepped-sine transmissibilities."""

from __future__ import annotations

from pathlib import Path

import click

from hiscli.cli.common import (
    config_argument,
    echo,
    echo_import_warnings,
    figures_option,
    load,
    out_option,
    output_folder,
    parse_free,
    parse_kv,
    progress_bar,
    recordings_label,
    set_option,
)
from hiscli.fitting.forced import PROFILE_NOTE
from hiscli.output.folders import check_target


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

    A vehicle topology config (stations:) takes post-rig sweeps (format version 3, `his simulate VEHICLE
    --kind stepped-sine --drive roll`): each valve group's k_v by Eq. 8 over body bounce, roll, pitch and
    every wheel against the drive pattern's reference; writes valve_fits.csv/.md, a transmissibility CSV
    and a figure per sweep (--kv and --fmax apply).

    \b
      his fit-forced configs/vehicles/fullcar-roll-his.yaml runs/roll_20bar.h5 runs/pitch_20bar.h5
    """
    from hiscli.api import fit_forced
    from hiscli.config.topology import is_vehicle_config

    if is_vehicle_config(config):
        return _vehicle(config, recordings, dict(kv=parse_kv(kv) if kv is not None else None, free=free,
                                                 describing=describing, fmax=fmax, use_phase=use_phase,
                                                 overrides=overrides), figures, out, force)
    cfg = load(config, overrides)
    kv = parse_kv(kv) if kv is not None else None
    parse_free(cfg, free, kv_always_free=True)  # a bad --free before the output folder is looked at
    out = output_folder(out, "fit-forced", recordings_label(recordings))
    check_target(out, force)
    with progress_bar("fit-forced", 2 * len(recordings) + (len(recordings) > 1)) as bar:
        def progress(msg: str) -> None:
            bar.set_postfix_str(msg, refresh=False)
            bar.update(1)

        result = fit_forced(config, recordings, kv=kv, free=free, describing=describing, fmax=fmax,
                            use_phase=use_phase, overrides=overrides, progress=progress)
    w = result.work
    datasets, rows, t4, extra = w.datasets, w.rows, w.table4, w.free_fit
    for p, d in zip(recordings, datasets, strict=True):
        echo_import_warnings(p, d.import_warnings)
    result.write(out, force=force, figures=figures)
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


def _vehicle(config, recordings, options: dict, figures: bool, out, force: bool) -> None:
    """A vehicle topology config: the valve groups' k_v from post-rig sweeps (`hiscli.api.vehicle_forced`)."""
    from hiscli.api import fit_forced

    result = fit_forced(config, recordings, **options)  # quick: its bad input before the folder is looked at
    out = output_folder(out, "fit-forced", recordings_label(recordings))
    check_target(out, force)
    for p, d in zip(recordings, result.work.datasets, strict=True):
        echo_import_warnings(p, d.import_warnings)
    result.write(out, force=force, figures=figures)
    echo(f"his fit-forced: {len(recordings)} sweep(s) of {result.vehicle} -> {out}")
    t = result.table().drop(columns=["recording", "k_v_config"])
    t["verdict"] = t.verdict.str.split(":").str[0]
    echo(t.to_string(index=False, float_format=lambda x: f"{x:.5g}"))  # k_v and its interval apart
    echo(f"  k_v intervals: {result.theory2.interval_method}")
    for r in result.recordings:
        for e in r.steps_excluded:
            what = f"output {e['output']}" if "output" in e else f"step {e.get('step')}"
            echo(f"  {r.setup}: {what}: {e['problem']}")
        if r.verdict != "ok":
            echo(f"  {r.setup}: {r.verdict}")
    if result.joint is not None and result.joint.verdict != "ok":
        echo(f"  joint: {result.joint.verdict}")
    for w in result.all_warnings():
        echo(f"warning: {w}")
