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
from hiscli.io.types import CHANNELS, SI_UNIT, SPRUNG, known_dimension
from hiscli.units import DIMENSIONS, article, normalize_unit, parse_quantity, ureg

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


def _registry():
    reg = ureg()
    if "g0" not in reg:
        reg.define("g0 = 9.80665 m/s^2")
    return reg


def unit_factor(unit: str, dimension: str) -> float:
    """Factor from `unit` to the SI unit of `dimension` ("acceleration", "voltage" or a DIMENSIONS key).

    Files' spellings are read (`m/s2`, `m/s²`, `bar(g)`: hiscli.units.normalize_unit).  For an
    acceleration a `g` token means g₀ ("g" -> 9.80665; "mg" is milli-g₀); on any other channel a `g`
    token is an error (pint would read it as the gram)."""
    if not str(unit).strip():
        raise ValueError("empty unit")
    try:
        return _factor(unit, dimension)
    except _GOnly:
        raise ValueError(f"unit {unit!r}: `g` (standard gravity) is only for acceleration channels, and "
                         f"this channel is {article(dimension)} {dimension}") from None
    except Exception as exc:  # pint: undefined unit, dimensionality
        if type(exc).__name__ == "DimensionalityError":
            raise ValueError(_wrong_dimension(unit, dimension)) from None
        raise ValueError(_unknown_unit(unit, exc, dimension)) from None


class _GOnly(Exception):
    pass


def _factor(unit: str, dimension: str) -> float:
    """unit_factor without the messages: pint's exceptions, or _GOnly."""
    text = normalize_unit(str(unit))
    if dimension == "acceleration":
        if text in ("g", "g0", "g_0", "gn", "g_n"):
            return G0
        text = _G_PREFIXED.sub(r"\1g0", text)
    elif dimension != "voltage" and _G_UNIT.search(text):
        raise _GOnly
    reg = _registry()
    q = reg.parse_expression(text)
    q = q if hasattr(q, "to") else reg.Quantity(float(q))
    return float(q.to(DIMENSIONS[dimension]).magnitude)


def unit_dimension(unit: str) -> str | None:
    """The dimension (a DIMENSIONS key or "acceleration") of a unit as a file states it; None if it is
    not a unit (an empty label, "EU", "-")."""
    if not str(unit).strip():
        return None
    for dim in ("acceleration", "voltage", *DIMENSIONS):
        try:
            _factor(unit, dim)
            return dim
        except Exception:  # noqa: BLE001 - pint's many types: not this dimension
            continue
    return None


def _wrong_dimension(unit: str, dimension: str) -> str:
    """`unit 'G' is not an acceleration (...; did you mean 'g'?)`, and what a voltage needs."""
    target = DIMENSIONS[dimension]
    known = ("g", "mg", "m/s^2", "mm/s^2") if dimension == "acceleration" else \
        ("mm", "m", "cm", "um") if dimension == "length" else ("bar", "Pa", "kPa", "MPa", "psi", "mbar")
    near = [k for k in known if k.lower() == str(unit).strip().lower() and k != str(unit).strip()]
    hint = f"; did you mean {near[0]!r}?" if near else ""
    if dimension != "voltage" and unit_dimension(unit) == "voltage":
        hint += (f"; a voltage channel needs a sensitivity in volts per {target} (e.g. sensitivity: "
                 f"{SENSITIVITY_EXAMPLES.get(dimension, '0.5 V/' + target)})")
    return f"unit {unit!r} is not {article(dimension)} {dimension} (expected units of {target}){hint}"


SENSITIVITY_EXAMPLES = {"acceleration": "10.2 mV/(m/s^2)", "length": "0.5 V/mm", "pressure": "0.1 V/bar",
                        "force": "2 mV/N"}


def _unknown_unit(unit: str, exc: Exception, dimension: str) -> str:
    """`unknown unit 'barr' in 'barr' (did you mean 'bar'?)`: the nearest unit (hiscli.units), and for
    an acceleration `g`, `mg`, `m/s^2` first."""
    import difflib

    from hiscli.units import _unknown_unit as nearest

    text = str(unit).strip()
    near = difflib.get_close_matches(text, ["g", "mg", "m/s^2", "mm/s^2"], n=1, cutoff=0.5) \
        if dimension == "acceleration" else []
    if near:
        return f"unknown unit {text!r} (did you mean {near[0]!r}?)"
    return nearest(text, exc, dimension)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", populate_by_name=True)


class SourceSection(_Strict):
    format: Literal["csv", "tdms", "uff", "mdf"] | None = None
    time_column: str | None = None
    sample_rate: float | None = None  # Hz
    group: str | None = None
    resample: bool | float = False  # True: to the highest rate; a number: to that rate (Hz)
    delimiter: str | None = None  # csv: None sniffed among ",", ";", tab
    decimal: Literal[".", ","] = "."  # csv
    encoding: str = "utf-8"  # csv
    skip_rows: int | None = Field(None, ge=0)  # csv: preamble lines before the header row
    time_unit: str | None = None  # csv: the time column's unit (None: its header's [unit], else s)

    @field_validator("delimiter")
    @classmethod
    def _delimiter(cls, v):
        if v is None:
            return v
        v = {"tab": "\t", "\\t": "\t"}.get(v, v)
        if len(v) != 1 or v in "\"\r\n" or v.isalnum() or v == ".":
            raise ValueError(f"delimiter {v!r} must be one character such as ',', ';' or tab")
        return v

    @field_validator("time_unit")
    @classmethod
    def _time_unit(cls, v):
        if v is not None:
            _quantity(f"1 {v}", "time")
        return v

    @model_validator(mode="after")
    def _dialect(self):
        if self.delimiter is not None and self.delimiter == self.decimal:
            raise ValueError(f"delimiter and decimal are both {self.decimal!r}")
        return self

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
    unit: str | None = None  # None: the unit the file states, else SI; "SI": in the SI unit already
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
        need = SPRUNG if self.setup.kind == "free-decay" else CHANNELS
        missing = [c for c in need if c not in self.channels]
        if missing:
            raise ValueError(f"a {self.setup.kind} recording needs channels {', '.join(missing)}")
        return self


def channel_factor(rig_name: str, ch: ChannelMap) -> tuple[float, str]:
    """(factor to SI, SI unit) of mapped channel `rig_name`: x_SI = factor · v (see the module docstring).
    Without a map unit the values are taken as SI (resolve_unit uses the file's unit then)."""
    dim = known_dimension(rig_name)
    si = SI_UNIT.get(dim, "") if dim else ""
    unit = ch.unit or "SI"
    if unit == "SI" or (dim is None and ch.sensitivity is None):
        if dim is None and unit != "SI":
            return ch.scale, unit  # an unknown channel keeps its unit
        return ch.scale, si
    if ch.sensitivity is not None:
        volts = unit_factor(unit, "voltage")
        sens = _sensitivity(ch.sensitivity, dim)
        return ch.scale * volts / sens, si
    return ch.scale * unit_factor(unit, dim), si


def resolve_unit(rig: str, ch: ChannelMap, file_unit: str, what: str) -> tuple[float, str, str | None]:
    """(factor to SI, SI unit, warning or None) of rig channel `rig` read from a source channel whose
    file states `file_unit` (`what` names that channel and file in the messages).

    The file's unit, where it states a readable one, is the unit of the values: a map unit of another
    dimension is an error, one of the same dimension is converted from the file's unit (a warning where
    the two differ); without a map unit the file's unit is used.  A voltage needs a `sensitivity`."""
    dim = known_dimension(rig)
    fdim = unit_dimension(file_unit) if file_unit else None
    if dim is None or not file_unit.strip():
        return (*channel_factor(rig, ch), None)
    if fdim is None:
        if ch.unit is None:
            raise ValueError(f"{what} states unit {file_unit!r}, which is not a unit: give the map's unit")
        return (*channel_factor(rig, ch), f"{what} states unit {file_unit!r}, not a unit: the map's "
                                          f"{ch.unit!r} is used")
    want = "voltage" if ch.sensitivity is not None else dim
    if fdim != want:
        said = f"the map says {ch.unit!r}" if ch.unit else f"channel {rig} is {article(dim)} {dim}"
        example = SENSITIVITY_EXAMPLES.get(dim, "0.5 V/" + SI_UNIT.get(dim, ""))
        need = (f"; a voltage channel needs a sensitivity (channels.{rig}.sensitivity, e.g. {example})"
                if fdim == "voltage" else "")
        raise ValueError(f"{said}, but {what} is in {file_unit!r} ({article(fdim)} {fdim}){need}")
    if ch.unit not in (None, "SI"):
        channel_factor(rig, ch)  # the map's own unit must read too
    as_file = ch.model_copy(update={"unit": file_unit})
    fac, si = channel_factor(rig, as_file)
    note = None
    if ch.unit is not None:
        mine = channel_factor(rig, ch)[0]
        if abs(mine - fac) > 1e-9 * abs(fac):
            note = (f"the map says unit {ch.unit!r} but {what} is in {file_unit!r}: read in "
                    f"{file_unit!r}")
    return fac, si, note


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
