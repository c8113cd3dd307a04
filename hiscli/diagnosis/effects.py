"""The library of candidate effects (specs/effects.md), kept apart from the selector that chooses.

Each candidate names an effect of the config's `effects:` block, its free parameters with bounds and
null values, and how fitted values become the effect's parameters.  Parameters are written so that
"absent" is a value inside or on the edge of the range (a compliance of 0, a force of 0, a slope ratio
of 1, the assumed polytropic index), and the null reproduces the nominal model exactly.  The frequency-
domain model embeds each where it acts (hiscli.model): the mount in series with each strut, the valve
law in each valve and friction across each strut as describing functions, the gas index in each
accumulator, the compliance in every line and chamber.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from hiscli.config.schema import RigConfig

# A valve whose knee sits below ~14 mm/s of piston speed (1e-5 m³/s on the rig's 30 mm bore) is not a
# bleed → blow-off valve but a dry-friction element in disguise: the bound keeps the two identifiable.
KNEE_MIN = 1e-5


@dataclass(frozen=True)
class CandidateParam:
    name: str
    null: float
    lower: float
    upper: float
    scale: float
    start: float  # where a fit starts (a modest strength, so the gradient is informative)
    unit: str = ""


@dataclass(frozen=True)
class Candidate:
    """One named effect with its parameters and how they enter the config."""

    name: str
    params: tuple[CandidateParam, ...]
    to_effect: Callable[[dict[str, float]], dict | None]  # fitted values -> effect params (None: absent)
    where: str  # where it acts, in words
    signature: str  # what it does to the data, in words

    @property
    def param_names(self) -> list[str]:
        return [p.name for p in self.params]

    def null_values(self) -> dict[str, float]:
        return {p.name: p.null for p in self.params}

    def is_null(self, values: dict[str, float], rtol: float = 1e-6) -> bool:
        return all(abs(values[p.name] - p.null) <= rtol * p.scale for p in self.params)


def _top_mount(v):
    c = v["compliance"]
    return None if c <= 0 else {"stiffness": 1.0 / c}


def _valve(v):
    return None if v["slope_ratio"] >= 1.0 else {"knee_flow": v["knee_flow"], "slope_ratio": v["slope_ratio"]}


def _friction(v):
    return None if v["force"] <= 0 else {"force": v["force"]}


def _fluid(v):
    x = v["compliance"]
    return None if x <= 0 else {"bulk_modulus": 1.0 / x}


def library(cfg: RigConfig) -> list[Candidate]:
    """The five effects of specs/effects.md, parametrised for fitting."""
    n0 = cfg.hydraulics.accumulator.polytropic_index

    def gas(v):
        return None if abs(v["n"] - n0) < 1e-12 else {"n": v["n"]}

    return [
        Candidate(
            "top_mount_compliance",
            (CandidateParam("compliance", 0.0, 0.0, 1e-5, 1e-7, 5e-8, "m/N"),),
            _top_mount,
            "rubber mount in series between each rod and the sprung mass",
            "amplitude-independent; softens the gas spring's path (roll in AO, bounce in AS) and "
            "detunes the valves' damping of wheel hop",
        ),
        Candidate(
            "valve_nonlinearity",
            (
                CandidateParam("knee_flow", 1e-4, KNEE_MIN, 1e-3, 1e-4, 1e-4, "m^3/s"),
                CandidateParam("slope_ratio", 1.0, 0.05, 1.0, 0.1, 0.7, ""),
            ),
            _valve,
            "cylinder damper valves (bleed → blow-off past a knee flow)",
            "damping falls at high flow: wheel-hop and resonant peaks rise with amplitude",
        ),
        Candidate(
            "coulomb_friction",
            (CandidateParam("force", 0.0, 0.0, 500.0, 10.0, 2.0, "N"),),
            _friction,
            "dry friction across each strut (seals)",
            "damping grows as amplitude falls; odd harmonics; decays lose amplitude linearly",
        ),
        Candidate(
            "gas_polytropic",
            (CandidateParam("n", n0, 1.0, 1.67, 0.1, n0 - 0.05, ""),),
            gas,
            "accumulator gas process (heat transfer)",
            "amplitude-independent shift of the gas-spring modes (AO roll, AS bounce)",
        ),
        Candidate(
            "fluid_compliance",
            (CandidateParam("compliance", 0.0, 0.0, 1e-8, 1e-9, 1e-9, "1/Pa"),),
            _fluid,
            "every line and chamber (entrained air, hose walls)",
            "broadband softening of the hydraulic stiffness",
        ),
    ]


def with_effects(cfg: RigConfig, effects: dict[str, dict | None], k_v: float | None = None) -> RigConfig:
    """A copy of `cfg` with these effects set (None removes one) and, optionally, k_v,cyl."""
    from hiscli.fitting.params import with_params

    data = cfg.model_dump()
    for name, params in effects.items():
        data["effects"][name] = params
    out = RigConfig.model_validate(data)
    return with_params(out, {"k_v_cyl": k_v}) if k_v is not None else out
