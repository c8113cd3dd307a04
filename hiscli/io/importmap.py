"""The import map (specs/daq-import.md): which source channel is which rig channel, how to scale it,
the setup of the recording, and how to find its events or steps.

YAML, validated by pydantic; unknown keys are refused naming their path (`channels.sprung_left.form`).
Units are pint strings.  For a channel whose rig name is an acceleration (`known_dimension`), `g` is the
standard gravity g₀ = 9.80665 m/s² (pint alone reads `g` as the gram); `g` on any other channel is an
error.  A value v in the channel's `unit` becomes, in SI,

    x = scale · v · c_unit                       (unit of the channel's dimension)
    x = scale · v · c_unit / sensitivity         (unit a voltage; sensitivity in V per SI unit)

with c_unit the factor of `unit` to the SI unit (hiscli.units.parse_quantity).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from hiscli.config.load import apply_overrides, format_validation_error, read_yaml
from hiscli.config.schema import Arrangement
from hiscli.errors import InputError
from hiscli.io.types import SI_UNIT, known_dimension
from hiscli.units import DIMENSIONS, parse_quantity, ureg

G0 = 9.80665  # standard gravity, m/s² (exact by definition)
P_ATM = 101325.0  # standard atmosphere, Pa: an absolute pressure less this is the gauge pressure
KINDS = ("free-decay", "stepped-sine")
_G_UNIT = re.compile(r"(?<![A-Za-z_])g(?![A-Za-z_0-9])")  # a bare `g` token: standard gravity, not gram
_G_PREFIXED = re.compile(r"(?<![A-Za-z_])([mµu]?)g(?![A-Za-z_0-9])")  # g, mg, µg on an acceleration


def _quantity(value, dimension: str) -> float:
    try:
        return parse_quantity(value, dimension)
    except ValueError as exc:
        raise ValueError(str(exc)) from None


def unit_factor(unit: str, dimension: str) -> float:
    """Factor from `unit` to the SI unit of `dimension` ("acceleration", "voltage" or a DIMENSIONS key).

    For an acceleration a `g` token means g₀ ("g" -> 9.80665; "mg" is milli-g₀); on any other channel a
    `g` token is an error (pint would read it as the gram)."""
    text = str(unit).strip()
    if not text:
        raise ValueError("empty unit")
    if dimension == "acceleration":
        if text in ("g", "g0", "g_0", "gn", "g_n"):
            return G0
        text = _G_PREFIXED.sub(r"\1g0", text)
        target = "m/s^2"
    elif dimension == "voltage":
        target = "V"
    else:
        if _G_UNIT.search(text):
            raise ValueError(f"unit {unit!r}: `g` (standard gravity) is only for acceleration channels, and "
                             f"this channel is a {dimension}")
        target = DIMENSIONS[dimension]
    reg = ureg()
    if "g0" not in reg:
        reg.define("g0 = 9.80665 m/s^2")
    try:
        q = reg.parse_expression(text)
        q = q if hasattr(q, "to") else reg.Quantity(float(q))
        return float(q.to(target).magnitude)
    except Exception as exc:  # pint: undefined unit, dimensionality
        kind = type(exc).__name__
        if kind == "DimensionalityError":
            raise ValueError(f"unit {unit!r} is not a {dimension} (expected units of {target})") from None
        raise ValueError(f"cannot read unit {unit!r} ({kind})") from None


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", populate_by_name=True)


class SourceSection(_Strict):
    format: Literal["csv", "tdms", "uff", "mdf"] | None = None
    time_column: str | None = None
    sample_rate: float | None = None  # Hz
    group: str | None = None
    resample: bool | float = False  # True: to the highest rate; a number: to that rate (Hz)

    @field_validator("sample_rate", mode="before")
    @classmethod
    def _rate(cls, v):
        if v is None:
            return v
        f = _quantity(v, "frequency")
        if not 0 < f < 1e7:
            raise ValueError(f"sample rate {v!r} must be positive")
        return f

    @field_validator("resample", mode="before")
    @classmethod
    def _resample(cls, v):
        if isinstance(v, bool):
            return v
        f = _quantity(v, "frequency")
        if not 0 < f < 1e7:
            raise ValueError(f"resample rate {v!r} must be positive")
        return f


class ChannelMap(_Strict):
    source: str = Field(alias="from")
    unit: str = "SI"  # "SI": the values are in the rig channel's SI unit already
    scale: float = 1.0
    sensitivity: str | float | None = None  # voltage per physical unit, e.g. "10.2 mV/(m/s^2)"
    absolute: bool = False  # a pressure channel that reads absolute pressure: stored as gauge (− P_ATM)

    @field_validator("scale")
    @classmethod
    def _scale(cls, v):
        if not (math.isfinite(v) and v != 0):
            raise ValueError("scale must be finite and not zero")
        return v


class StepSpec(_Strict):
    frequency: float | None = None  # Hz; None: estimated from the data
    start: float  # s, in the time of the source file
    end: float
    file: int = 0  # which SOURCE (0: the first given)

    @field_validator("frequency", mode="before")
    @classmethod
    def _f(cls, v):
        return None if v is None else _quantity(v, "frequency")

    @field_validator("start", "end", mode="before")
    @classmethod
    def _t(cls, v):
        return _quantity(v, "time")

    @model_validator(mode="after")
    def _order(self):
        if not self.end > self.start:
            raise ValueError(f"end ({self.end:g} s) must be after start ({self.start:g} s)")
        if self.frequency is not None and not self.frequency > 0:
            raise ValueError("frequency must be positive")
        return self


class ExcludeSpec(_Strict):
    """A stretch left out: a time range (source time, s) or an event/step by its name in .import.json."""

    start: float | None = None
    end: float | None = None
    event: str | None = None
    step: str | None = None
    file: int | None = None  # which SOURCE (None: every one)
    reason: str

    @field_validator("start", "end", mode="before")
    @classmethod
    def _t(cls, v):
        return None if v is None else _quantity(v, "time")

    @field_validator("event", "step", mode="before")
    @classmethod
    def _name(cls, v):
        return f"{v:03d}" if isinstance(v, int) and not isinstance(v, bool) else v

    @model_validator(mode="after")
    def _what(self):
        by_time = self.start is not None or self.end is not None
        by_name = self.event is not None or self.step is not None
        if by_time == by_name or (self.event is not None and self.step is not None):
            raise ValueError("give either start and end (a time range) or event (or step): a name")
        if by_time and not (self.start is not None and self.end is not None and self.end > self.start):
            raise ValueError("a time range needs start and end, end after start")
        if not self.reason.strip():
            raise ValueError("reason must say why it is left out")
        return self

    @property
    def name(self) -> str | None:
        return self.event if self.event is not None else self.step


class SetupSection(_Strict):
    kind: Literal["free-decay", "stepped-sine"]
    arrangement: Arrangement
    dampers_installed: bool = True
    mass_config: int
    mean_pressure: float = 0.0  # Pa gauge
    sprung_sensor_offset: float  # m
    amplitude: float | None = None  # m, stepped sine: nominal drive amplitude
    impulse_sides: list[Literal["left", "right"]] | None = None
    steps: list[StepSpec] | None = None
    rig: str | None = None
    description: str | None = None
    synthetic: bool | None = None

    @field_validator("mean_pressure", mode="before")
    @classmethod
    def _p(cls, v):
        return _quantity(v, "pressure")

    @field_validator("sprung_sensor_offset", "amplitude", mode="before")
    @classmethod
    def _len(cls, v):
        if v is None:
            return v
        x = _quantity(v, "length")
        if not x > 0:
            raise ValueError(f"{v!r} must be positive")
        return x


class SegmentSection(_Strict):
    """How events and steps are found (defaults suit most rigs)."""

    pre_trigger: float = 0.5  # s before a push's onset
    threshold: float = 8.0  # a push: sprung RMS envelope above this many times the idle noise
    settle: float | None = None  # s dropped after a step's drive reaches its plateau (None: found)
    min_step: float = 1.0  # s: shorter stretches of constant frequency are transitions

    @field_validator("pre_trigger", "settle", "min_step", mode="before")
    @classmethod
    def _t(cls, v):
        return None if v is None else _quantity(v, "time")


class ChecksSection(_Strict):
    """What a failed check does: `error` (exit 2) or `warn` (a warning; the data are used)."""

    polarity: Literal["error", "warn"] = "error"


class ImportMap(_Strict):
    source: SourceSection = SourceSection()
    channels: dict[str, ChannelMap]
    setup: SetupSection
    segment: SegmentSection = SegmentSection()
    checks: ChecksSection = ChecksSection()
    exclude: list[ExcludeSpec] = []
    config: str | None = None  # the rig config the setup is checked against (path, from the map's folder)

    @model_validator(mode="after")
    def _channels(self):
        need = ("sprung_left", "sprung_right") if self.setup.kind == "free-decay" else (
            "sprung_left", "sprung_right", "wheel_left", "wheel_right")
        missing = [c for c in need if c not in self.channels]
        if missing:
            raise ValueError(f"a {self.setup.kind} recording needs channels {', '.join(missing)}")
        return self


def channel_factor(rig_name: str, ch: ChannelMap) -> tuple[float, str]:
    """(factor to SI, SI unit) of mapped channel `rig_name`: x_SI = factor · v (see the module docstring)."""
    dim = known_dimension(rig_name)
    si = SI_UNIT.get(dim, "") if dim else ""
    if ch.unit == "SI" or (dim is None and ch.sensitivity is None):
        if dim is None and ch.unit != "SI":
            return ch.scale, ch.unit  # an unknown channel keeps its unit
        return ch.scale, si
    dim_key = dim
    if ch.sensitivity is not None:
        volts = unit_factor(ch.unit, "voltage")
        sens = _sensitivity(ch.sensitivity, dim_key)
        return ch.scale * volts / sens, si
    return ch.scale * unit_factor(ch.unit, dim_key), si


def _sensitivity(value, dim: str) -> float:
    """A sensitivity "10.2 mV/(m/s^2)" or "100 mV/g" in V per SI unit of `dim`."""
    if isinstance(value, int | float):
        s = float(value)
    else:
        text = str(value).strip()
        if dim == "acceleration":
            text = _G_PREFIXED.sub(r"\1g0", text)
        reg = ureg()
        if "g0" not in reg:
            reg.define("g0 = 9.80665 m/s^2")
        target = f"V/({SI_UNIT.get(dim, DIMENSIONS.get(dim, ''))})"
        try:
            s = float(reg.Quantity(text).to(target).magnitude)
        except Exception as exc:
            raise ValueError(f"sensitivity {value!r} is not in volts per {SI_UNIT.get(dim)} "
                             f"({type(exc).__name__})") from None
    if not (math.isfinite(s) and s > 0):
        raise ValueError(f"sensitivity {value!r} must be positive")
    return s


def check_setup(m: ImportMap, config: str | Path, where: str) -> None:
    """The map's setup against a rig config: the mass config must be one of the config's, and the mean
    pressure above its accumulator precharge (the checks his simulate and the fits make)."""
    from hiscli.config.load import load_config
    from hiscli.config.setup import check_mass_config, check_precharge

    cfg = load_config(config)
    check_mass_config(cfg, m.setup.mass_config, f"{where}: setup.mass_config")
    if m.setup.arrangement != "none" and m.setup.mean_pressure > 0:
        check_precharge(cfg, m.setup.mean_pressure, f"{where}: setup.mean_pressure")


def load_map(path: str | Path, overrides=()) -> ImportMap:
    """Read, override and validate an import map.  Errors name the map file and the key path."""
    data = read_yaml(Path(path))
    data = apply_overrides(data, overrides)
    try:
        m = ImportMap.model_validate(data)
    except ValidationError as err:
        raise format_validation_error(err, str(path)) from None
    for name, ch in m.channels.items():
        try:
            channel_factor(name, ch)
        except ValueError as exc:
            raise InputError(f"{path}: channels.{name}.unit", str(exc)) from None
        if ch.absolute and known_dimension(name) != "pressure":
            raise InputError(f"{path}: channels.{name}.absolute", "is for pressure channels (pressure_A, …)")
    return m
