"""`diagnose` on a vehicle topology config: the selector and outcomes on post-rig sweeps (format version 3,
`hiscli.diagnosis.vehicle_workflow`); called by `hiscli.api.diagnose` for a config with `stations:`."""

from __future__ import annotations

from pathlib import Path

import yaml

from hiscli.api._common import noop
from hiscli.config import read_yaml
from hiscli.config.topology import load_vehicle_config, vehicle_config_to_si_dict
from hiscli.diagnosis.results import DiagnosisResult
from hiscli.output.provenance import provenance
from hiscli.output.tables import write_table


def diagnose_vehicle(config, recordings, *, fmax: float = 20.0, overrides=(), progress=noop,
                     jobs: int | None = None) -> DiagnosisResult:
    """Diagnose what the vehicle model misses on its post-rig sweeps (`his diagnose VEHICLE.yaml REC...`):
    the half-car's outcomes and summary.json; `config_out.yaml` the vehicle config with the fitted valve
    k_v, the recalibrated values and the named effects in its `effects:` block (SI), the starting model
    when it is diagnosed again."""
    from hiscli.diagnosis.vehicle_workflow import run_vehicle_diagnosis

    path = Path(config) if isinstance(config, str | Path) else None
    cfg = load_vehicle_config(path, tuple(overrides)) if path else config
    recordings = [Path(p) for p in recordings]
    diag = run_vehicle_diagnosis(cfg, recordings, progress=progress, fmax_hz=fmax, jobs=jobs)
    result = DiagnosisResult.from_diagnosis(
        diag, "config_out.yaml", provenance(path, recordings, vehicle_config_to_si_dict(cfg)))
    result._work = diag

    def files(tmp: Path, out: Path, figures: bool) -> None:
        write_table(diag.candidates_table(), tmp / "candidates", formats=("csv", "md"))
        write_table(diag.residual_before, tmp / "residual_map_before", formats=("csv",))
        write_table(diag.residual_after, tmp / "residual_map_after", formats=("csv",))
        figs = {}
        if figures:
            from hiscli.output.style import save
            from hiscli.plots.figures import plot_residual_maps

            save(plot_residual_maps(diag.residual_before, diag.residual_after, remainder=diag.remainder),
                 tmp / "residual_map")
            figs["residual map before and after"] = "residual_map.png"
        data = updated_vehicle_config(path, cfg, overrides, diag)
        (tmp / "config_out.yaml").write_text(
            "# written by `his diagnose`: the input vehicle config with the fitted valve k_v, the "
            "recalibrated values and the named effects\n"
            + yaml.safe_dump(data, sort_keys=False, allow_unicode=True), encoding="utf-8")
        (tmp / "report.md").write_text(diag.to_markdown(figs), encoding="utf-8")
        result.config_out = str(out / "config_out.yaml")

    result._files = files
    return result


def updated_vehicle_config(path: Path | None, cfg, overrides, diag) -> dict:
    """The input config (as written, with the --set overrides) with the fitted valve groups' k_v, the
    recalibrated values in their units and the named effects in its `effects:` block (SI, as the rig
    config's `api.diagnosis._updated_config` writes them)."""
    from hiscli.config import apply_overrides
    from hiscli.config.uncertain import set_value
    from hiscli.diagnosis.recalibration import is_recalibration

    data = (apply_overrides(read_yaml(path), overrides) if path is not None
            else cfg.model_dump(mode="json", exclude_none=True))
    after = diag.config_after.cfg
    for name, comp in after.components.items():
        if getattr(comp, "type", None) == "valve" and name in data.get("components", {}):
            data["components"][name]["loss_coefficient"] = f"{comp.loss_coefficient:.6g} kg/s/m^4"
    effects = data.get("effects") or {}
    for name in diag.named:
        cand = diag.library[name]
        if is_recalibration(name) and diag.effects.get(name):
            set_value(data, cand.uncertain.key, cand.uncertain.shown(diag.effects[name]["value"]))
        elif diag.effects.get(name):
            effects[name] = dict(diag.effects[name])
    if effects:
        data["effects"] = effects
    named = ", ".join(diag.named_effects) or "no effect named"
    data["name"] = f"{data.get('name', 'vehicle')} (diagnosed: {named})"
    return data
