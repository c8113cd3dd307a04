"""`diagnose`: where model and measurement disagree, the missing effect named, the gap shrinking."""

from __future__ import annotations

from pathlib import Path

import yaml

from hiscli.api._common import noop, rig_config, run_provenance
from hiscli.config import read_yaml
from hiscli.diagnosis.results import DiagnosisResult
from hiscli.output.tables import write_table


def diagnose(config, recordings, *, fmax: float = 20.0, overrides=(), progress=noop) -> DiagnosisResult:
    """Diagnose what the model misses (`his diagnose`): outcome named, partial, ambiguous, unexplained or
    none.  `config` is a rig config file or a RigConfig; `recordings` stepped-sine sweeps (HDF5 or
    transmissibility CSVs) and optionally free decays.  `progress(msg)` is called once a stage.  The
    result's `.work` is the `Diagnosis`; `.write(folder)` writes what the CLI writes.  A vehicle topology
    config (`stations:`) takes post-rig sweeps (`hiscli.api.vehicle_diagnosis`)."""
    from hiscli.api.forced import _vehicle
    from hiscli.diagnosis.workflow import run_diagnosis

    if _vehicle(config):
        from hiscli.api.vehicle_diagnosis import diagnose_vehicle

        return diagnose_vehicle(config, recordings, fmax=fmax, overrides=overrides, progress=progress)

    cfg, path = rig_config(config, overrides)
    recordings = [Path(p) for p in recordings]
    diag = run_diagnosis(cfg, recordings, progress=progress, fmax_hz=fmax)
    result = DiagnosisResult.from_diagnosis(diag, "config_out.yaml", run_provenance(path, recordings, cfg))
    result._work = diag

    def files(tmp: Path, out: Path, figures: bool) -> None:
        figs = _figures(diag, tmp, fmax) if figures else {}
        _tables(diag, tmp)
        updated = _updated_config(path, cfg, overrides, diag)
        (tmp / "config_out.yaml").write_text(
            "# written by `his diagnose`: the input rig config with the fitted k_v and the named effects\n"
            + yaml.safe_dump(updated, sort_keys=False, allow_unicode=True),
            encoding="utf-8",
        )
        (tmp / "report.md").write_text(diag.to_markdown(figs), encoding="utf-8")
        result.config_out = str(out / "config_out.yaml")

    result._files = files
    return result


def _tables(diag, tmp: Path) -> None:
    write_table(diag.candidates_table(), tmp / "candidates", formats=("csv", "md"))
    write_table(diag.residual_before, tmp / "residual_map_before", formats=("csv",))
    write_table(diag.residual_after, tmp / "residual_map_after", formats=("csv",))
    for frame, stem, formats in ((diag.peaks, "peaks", ("csv", "md")),
                                 (diag.distortion, "distortion", ("csv",)),
                                 (diag.homogeneity, "amplitude_dependence", ("csv", "md")),
                                 (diag.modal, "free_decay_modes", ("csv", "md")),
                                 (diag.zeta_trend, "zeta_vs_amplitude", ("csv", "md"))):
        if not frame.empty:
            write_table(frame, tmp / stem, formats=formats)


def _updated_config(path: Path | None, cfg, overrides, diag) -> dict:
    """The input config (as written, with the --set overrides) plus the fitted k_v, the named effects and
    the recalibrated values."""
    from hiscli.config import apply_overrides
    from hiscli.config.uncertain import set_value
    from hiscli.diagnosis.recalibration import is_recalibration
    from hiscli.fitting.params import cylinder_valves

    data = (apply_overrides(read_yaml(path), overrides) if path is not None
            else cfg.model_dump(mode="json", exclude_none=True))
    state = diag.selection.state
    after = diag.config_after
    for name in cylinder_valves(after):
        data["hydraulics"]["components"][name]["loss_coefficient"] = float(state.k_v)
    effects = data.get("effects") or {}
    rig = after.effects.model_dump(exclude_none=True)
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
