"""Quantity types of the config schema: unit-aware, range-checked floats (pydantic Annotated types).

Below both `hiscli.config` and `hiscli.effects`: the effect modules build their parameter schemas from the
same types as the config, and the config's `effects:` block is made of those schemas.
"""

from __future__ import annotations

from functools import partial
from typing import Annotated

from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict

from hiscli.units import MAX_PRESSURE, P_ATM, parse_quantity


def _q(dimension: str):
    """Parse a number or unit string to SI of `dimension` (read back by `dimension_of`)."""
    return BeforeValidator(partial(parse_quantity, dimension=dimension))


def dimension_of(annotation) -> str | None:
    """The dimension a quantity type (`Length`, `Volume`, ...) parses, or None for other types."""
    for meta in getattr(annotation, "__metadata__", ()):
        func = getattr(meta, "func", None)
        if isinstance(func, partial) and func.func is parse_quantity:
            return func.keywords["dimension"]
    return None


def _positive(v: float) -> float:
    if not v > 0:
        raise ValueError(f"must be positive, got {v:g}")
    return v


def _nonnegative(v: float) -> float:
    if v < 0:
        raise ValueError(f"must not be negative, got {v:g}")
    return v


def _within(lo: float, hi: float, unit: str):
    """A plausibility range for a rig of this kind: outside it the model is meaningless (and may fail)."""

    def check(v: float) -> float:
        if not lo <= v <= hi:
            u = f" {unit}" if unit else ""
            raise ValueError(f"{v:g}{u} is outside the plausible range [{lo:g}, {hi:g}]{u}")
        return v

    return AfterValidator(check)


Pos = AfterValidator(_positive)
NonNeg = AfterValidator(_nonnegative)

Length = Annotated[float, _q("length"), Pos, _within(1e-3, 100.0, "m")]
Bore = Annotated[float, _q("length"), Pos, _within(1e-4, 1.0, "m")]
Volume = Annotated[float, _q("volume"), Pos, _within(1e-9, 1.0, "m^3")]
VolumeNonNeg = Annotated[float, _q("volume"), NonNeg, _within(0.0, 1.0, "m^3")]
Mass = Annotated[float, _q("mass"), Pos, _within(1e-2, 1e6, "kg")]
Inertia = Annotated[float, _q("inertia"), Pos, _within(1e-3, 1e6, "kg m^2")]
Stiffness = Annotated[float, _q("stiffness"), Pos, _within(1.0, 1e10, "N/m")]
Damping = Annotated[float, _q("damping"), NonNeg, _within(0.0, 1e7, "N s/m")]
Pressure = Annotated[float, _q("pressure"), _within(-P_ATM, MAX_PRESSURE, "Pa")]
BulkModulus = Annotated[float, _q("pressure"), Pos, _within(1e5, 1e11, "Pa")]
Density = Annotated[float, _q("density"), Pos, _within(100.0, 3e4, "kg/m^3")]
Viscosity = Annotated[float, _q("viscosity"), Pos, _within(1e-6, 100.0, "Pa s")]
LossCoefficient = Annotated[float, _q("loss_coefficient"), NonNeg, _within(0.0, 1e14, "kg/s/m^4")]
Dimensionless = Annotated[float, _q("dimensionless")]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=False, validate_assignment=False)
