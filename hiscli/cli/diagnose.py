"""`his diagnose`: find where model and measurement disagree, name the missing effect, show the gap shrink."""

from __future__ import annotations

from pathlib import Path

import click
import yaml

from hiscli.cli.common import (
    config_argument,
    echo,
    echo_import_warnings,
    figures_option,
    load,
    out_option,
    output_folder,
    progress_bar,
    recordings_label,
    set_option,
)
from hiscli.config import config_to_si_dict, read_yaml
from hiscli.output.folders import atomic_output, check_target
from hiscli.output.provenance import provenance
from hiscli.output.tables import write_table


def _updated_config(config: Path, overrides, diag) -> dict:
    """The input config (as written, with the --set overrides) plus the fitted k_v, the named effects and
    the recalibrated values."""
    from hiscli.config import apply_overrides
    from hiscli.config.uncertain import set_value
    from hiscli.diagnosis.recalibration import is_recalibration
    from hiscli.fitting.params import cylinder_valves

    data = apply_overrides(read_yaml(config), overrides)
    state = diag.selection.state
    cfg = diag.config_after
    for name in cylinder_valves(cfg):
        data["hydraulics"]["components"][name]["loss_coefficient"] = float(state.k_v)
    effects = data.get("effects") or {}
    rig = cfg.effects.model_dump(exclude_none=True)
    for name in diag.named:
        if name in rig:  # the measurement chain's faults are not rig config
            effects[name] = rig[name]
        cand = diag.library[name]
        if is_recalibration(name) and diag.effects.get(name):  # a recalibrated value, in its unit
            set_value(data, cand.uncertain.key, cand.uncertain.shown(diag.effects[name]["value"]))
    data["effects"] = effects
    named = ", ".join(diag.named_effects) or "no effect named"
    data["name"] = f"{data.get('name', 'rig')} (diagnosed: {named})"
    return data


def _figures(diag, tmp: Path, fmax: float) -> dict[str, str]:
    """The residual map before and after, and one overlay per sweep (baseline, augmented, measured); returns
    {caption: PNG file} for report.md."""
    from hiscli.analysis.frf import unique_labels
    from hiscli.output.style import save
    from hiscli.plots.figures import plot_residual_maps, plot_transmissibility

    figs = {}
    save(plot_residual_maps(diag.residual_before, diag.residual_after, remainder=diag.remainder),
         tmp / "residual_map")
    figs["residual map before and after"] = "residual_map.png"
    for i, (d, label) in enumerate(zip(diag.data.frf, unique_labels(diag.data.frf), strict=True)):
        stem = f"overlay_{i:02d}_{Path(d.source).stem}"
        fig = plot_transmissibility(
            [diag.curves["nominal"][i], diag.curves["augmented"][i]],
            ["baseline",
             f"with {', '.join(diag.named_effects)}" if diag.named else "after (no effect named)"],
            measured=[d.as_transmissibility()],
            measured_labels=["measured"],
            title=f"{label} ({diag.data.split[i]})",
            fmax_hz=fmax,
            styles=[{"color": "C1", "ls": "--"}, {"color": "C0"}],
        )
        save(fig, tmp / stem)
        figs[label] = f"{stem}.png"  # a caption per file: two sweeps of one setup keep both
    return figs


@click.command("diagnose")
@config_argument
@click.argument("recordings", nargs=-1, required=True, type=click.Path(dir_okay=False, path_type=Path))
@click.option("--fmax", type=float, default=20.0, show_default=True, help="Highest frequency used (Hz).")
@set_option
@figures_option
@out_option("diagnose")
def command(config, recordings, fmax, overrides, figures, out, force):
    """Diagnose what the model misses: outcome named, partial, ambiguous, unexplained or none.

    RECORDINGS are stepped-sine sweeps (HDF5 or transmissibility CSVs with an amplitude_m line), at
    several pressures or arrangements, and optionally free decays.  The baseline (k_v fitted; the gas
    law as a describing function at the drive amplitude) is compared with the data; candidate effects
    (the rig effects of the library, and the measurement chain per channel: sensor_gain, sensor_delay,
    sensor_offset_error) are screened, refitted with k_v and scored on whole sweeps held out from the
    fit.  `partial`: effects were named but the held-out gap stays; `remainder` says where it sits.
    Writes report.md, residual maps before and after, overlays, the candidate table, config_out.yaml
    (the rig config with the named effects: `his predict` with it reproduces the augmented curves) and
    summary.json.

    \b
    Examples:
      his diagnose configs/uts-halfcar.yaml rig_data/valve_nonlinearity/*.h5
      his diagnose configs/uts-halfcar.yaml rig_data/nominal/stepped-sine_mc4_*.h5 --out runs/diag-nominal
    """
    from hiscli.diagnosis.results import DiagnosisResult, printout
    from hiscli.diagnosis.workflow import run_diagnosis
    cfg = load(config, overrides)
    out = output_folder(out, "diagnose", recordings_label(recordings))
    check_target(out, force)
    # one stage per recording read, the baseline, a screening and three refits per effect, the curves
    bar = progress_bar("diagnose", len(recordings) + 6, unit="stage")

    def progress(msg: str) -> None:
        if bar.n >= bar.total - 1:  # more forward steps than foreseen
            bar.total += 4
        bar.set_postfix_str(msg, refresh=False)
        bar.update(1)

    with bar:
        diag = run_diagnosis(cfg, recordings, progress=progress, fmax_hz=fmax)
    for file, warnings in diag.data.import_warnings().items():
        echo_import_warnings(file, warnings)
    with atomic_output(out, force) as tmp:
        figs = _figures(diag, tmp, fmax) if figures else {}
        cand = diag.candidates_table()
        write_table(cand, tmp / "candidates", formats=("csv", "md"))
        write_table(diag.residual_before, tmp / "residual_map_before", formats=("csv",))
        write_table(diag.residual_after, tmp / "residual_map_after", formats=("csv",))
        if not diag.peaks.empty:
            write_table(diag.peaks, tmp / "peaks", formats=("csv", "md"))
        if not diag.distortion.empty:
            write_table(diag.distortion, tmp / "distortion", formats=("csv",))
        if not diag.homogeneity.empty:
            write_table(diag.homogeneity, tmp / "amplitude_dependence", formats=("csv", "md"))
        if not diag.modal.empty:
            write_table(diag.modal, tmp / "free_decay_modes", formats=("csv", "md"))
        if not diag.zeta_trend.empty:
            write_table(diag.zeta_trend, tmp / "zeta_vs_amplitude", formats=("csv", "md"))
        updated = _updated_config(config, overrides, diag)
        (tmp / "config_out.yaml").write_text(
            "# written by `his diagnose`: the input rig config with the fitted k_v and the named effects\n"
            + yaml.safe_dump(updated, sort_keys=False, allow_unicode=True),
            encoding="utf-8",
        )
        (tmp / "report.md").write_text(diag.to_markdown(figs), encoding="utf-8")
        result = DiagnosisResult.from_diagnosis(
            diag, str(out / "config_out.yaml"),
            provenance(config, list(recordings), config_to_si_dict(cfg)))
        result.write(tmp / "summary.json")
    for line in printout(result, str(out)):
        echo(line)
