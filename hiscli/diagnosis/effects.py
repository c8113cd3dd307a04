"""The library of candidate effects (specs/effects.md), kept apart from the selector that chooses.

Each effect of the registry (hiscli.effects: the built-ins and any plug-in of entry-point group
`hiscli.effects`) brings its candidate: its free parameters with bounds and null values, the grid of its
alt-only parameters for screening, and how fitted values become the effect's config parameters.
Parameters are written so that "absent" is a value inside or on the edge of the range (a compliance of
0, a force of 0, a slope ratio of 1, the assumed polytropic index), the null reproduces the nominal model
exactly, and every value inside the bounds maps to a config the validator accepts (near-null values map
to the null).
"""

from __future__ import annotations

from hiscli.config.schema import RigConfig
from hiscli.effects.base import Candidate, CandidateParam
from hiscli.effects.registry import effects

__all__ = ["Candidate", "CandidateParam", "library", "with_effects"]


def library(cfg: RigConfig) -> list[Candidate]:
    """Every registered effect's candidate, in registry order (the five of specs/effects.md first)."""
    return [eff.candidate(cfg) for eff in effects().values()]


def with_effects(cfg: RigConfig, effects: dict[str, dict | None], k_v: float | None = None) -> RigConfig:
    """A copy of `cfg` with these effects set (None removes one) and, optionally, k_v,cyl.  A
    `recalibrate:<key>` entry (`diagnosis.recalibration`) sets its config value instead (None: as is).
    One dump and one validation: it runs at every model evaluation of a diagnosis."""
    from hiscli.config.uncertain import set_value
    from hiscli.diagnosis.recalibration import is_recalibration
    from hiscli.fitting.params import set_params

    data = cfg.model_dump()
    for name, params in effects.items():
        if not is_recalibration(name):
            data["effects"][name] = params
        elif params is not None:
            set_value(data, params["key"], float(params["value"]))
    if k_v is not None:
        set_params(data, cfg, {"k_v_cyl": k_v})
    return RigConfig.model_validate(data)
