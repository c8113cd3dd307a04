r"""The config's `uncertain:` block: which values a lab may have got wrong, and by how much (specs/effects.md,
"Recalibration").

    uncertain:
      mass_configs.*.roll_inertia: ±10 %                      # relative, every mass config
      mechanics.tyre_damping.left: 0 .. 2 kN*s/m              # absolute, in the key's units
      hydraulics.circuits.B.accumulator.gas_volume: ±50 %     # one circuit's own accumulator
      sprung_sensor_offset: ±5 cm                             # the recordings' stated offset

Keys are dotted config paths as `--set` takes them; a `*` stands for every key of the mapping at that place
(each mass config, each side, each circuit).  A circuit's `accumulator.gas_volume` is a key even where the
circuit has no accumulator of its own: its value is then the shared one.  A range is relative (`±10 %`: the
config's value × (1 ± 0.1)), a symmetric absolute `±5 cm`, or absolute `lo .. hi` (a bare number takes the
other bound's unit; both bare: SI).  Every bound is checked by the key's own quantity type (its unit, its
sign, its plausible range) and the range must hold the config's value.  `sprung_sensor_offset` is no config
value: it sets the bounds of the diagnosis' `sensor_offset_error` candidate around each recording's stated
offset.

Problems are listed as `(uncertain.<key>, what)` (`problems`), for `load_config` to report; `values` gives
each declared value expanded and in SI, `with_values` sets values into a config.
"""

from __future__ import annotations

import re
import types
import typing
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING, Annotated, Any

from pydantic import BaseModel, TypeAdapter, ValidationError

from hiscli.config.setup import SPRUNG_SENSOR_OFFSET_M
from hiscli.quantities import dimension_of

if TYPE_CHECKING:
    from hiscli.config.schema import RigConfig

OFFSET_KEY = "sprung_sensor_offset"  # the recordings' stated sprung-sensor offset (a length)
# dimension -> (unit shown in words and written to config_out.yaml, its size in SI)
DISPLAY = {"mass": ("kg", 1.0), "inertia": ("kg*m^2", 1.0), "stiffness": ("kN/m", 1e3),
           "damping": ("N*s/m", 1.0), "volume": ("cm^3", 1e-6), "length": ("mm", 1e-3),
           "pressure": ("bar", 1e5), "loss_coefficient": ("kg/s/m^4", 1.0), "viscosity": ("Pa*s", 1.0),
           "density": ("kg/m^3", 1.0), "dimensionless": ("", 1.0)}
_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_REL = re.compile(rf"^(?:±|\+-|\+/-)\s*({_NUM})\s*%$")
_SYM = re.compile(rf"^(?:±|\+-|\+/-)\s*({_NUM})\s*(.*)$")
_BARE = re.compile(rf"^{_NUM}$")
_UNIT = re.compile(rf"^{_NUM}\s*(\S.*)$")


@dataclass(frozen=True)
class UncertainValue:
    """One declared value, expanded (`key` has no wildcard) and in SI."""

    key: str  # the config path, e.g. mass_configs.4.roll_inertia
    declared: str  # as written under uncertain: (may hold a `*`)
    text: str  # the range as written
    value: float  # the config's value
    lower: float
    upper: float
    dimension: str

    @property
    def unit(self) -> tuple[str, float]:
        return DISPLAY.get(self.dimension, ("", 1.0))

    def shown(self, v: float) -> str:
        """`v` (SI) in the display unit: '282.2 kg*m^2'."""
        unit, size = self.unit
        return f"{v / size:.6g} {unit}".strip()

    @property
    def what(self) -> str:
        """The value in words: 'roll inertia of mass config 4', 'tyre damping (left)'."""
        parts = self.key.split(".")
        words = parts[-1].replace("_", " ")
        if len(parts) > 1 and parts[-2] == "accumulator":
            words = f"accumulator {words}"
        if parts[0] == "mass_configs" and len(parts) == 3:
            return f"{words} of mass config {parts[1]}"
        if parts[0] == "stations" and len(parts) >= 3:  # a vehicle's station: 'fl spring stiffness'
            return " ".join([parts[1], *(p.replace("_", " ") for p in parts[2:])])
        if parts[-1] in ("left", "right") and len(parts) >= 2:
            return f"{parts[-2].replace('_', ' ')} ({parts[-1]})"
        if "circuits" in parts:
            return f"circuit {parts[parts.index('circuits') + 1]}'s {words}"
        if parts[0] == OFFSET_KEY:
            return "sprung accelerometers' offset"
        return words


# --- the schema along a path -----------------------------------------------------------------------


def _strip_optional(t: Any) -> Any:
    if typing.get_origin(t) in (typing.Union, types.UnionType):
        members = [a for a in typing.get_args(t) if a is not type(None)]
        if len(members) == 1:
            return members[0]
    return t


def leaf_type(parts: list[str], data: Any, root: Any = None) -> Any:
    """The schema's type of the value at `parts` (its quantity type: Annotated), None if no such key;
    `root` the config's model (default `RigConfig`; a vehicle's `VehicleConfig`)."""
    from hiscli.config.load import _unwrap
    from hiscli.config.schema import RigConfig

    t: Any = root or RigConfig
    node = data
    for i, part in enumerate(parts):
        t = _unwrap(t, node) if i else t
        if isinstance(t, type) and issubclass(t, BaseModel):
            field = t.model_fields.get(part)
            if field is None:
                return None
            # pydantic keeps a field's Annotated metadata (its quantity type) apart from its annotation
            t = Annotated[(field.annotation, *field.metadata)] if field.metadata else field.annotation
        elif typing.get_origin(t) is dict:
            if not isinstance(node, dict) or _key(node, part) not in node:
                return None
            t = typing.get_args(t)[1]
        else:
            return None
        node = node.get(_key(node, part)) if isinstance(node, dict) else None
    return _strip_optional(t)


def _nearest(parts: list[str], data: dict) -> str:
    """' (did you mean `x`?)' for a last key that is a typo of one at its place."""
    import difflib

    node = _get(data, parts[:-1])
    near = difflib.get_close_matches(parts[-1], [str(k) for k in node], n=1) if isinstance(node, dict) else []
    return f" (did you mean `{near[0]}`?)" if near else ""


def _key(node: dict, k: str):
    return int(k) if k not in node and k.isdigit() and int(k) in node else k


def expand(key: str, data: dict) -> list[list[str]]:
    """The concrete paths of `key`, each `*` replaced by every key of the mapping at that place."""
    out: list[list[str]] = [[]]
    for part in key.split("."):
        nxt = []
        for path in out:
            if part != "*":
                nxt.append([*path, part])
                continue
            node = _get(data, path)
            if isinstance(node, dict):
                nxt += [[*path, str(k)] for k in node]
        out = nxt
    return out


def _get(data: Any, path: list[str]) -> Any:
    node = data
    for part in path:
        if not isinstance(node, dict):
            return None
        node = node.get(_key(node, part))
    return node


def config_value(data: dict, path: list[str]) -> float | None:
    """The value at `path` of a config's dump (SI); a circuit's accumulator volume falls back on the
    shared accumulator's."""
    v = _get(data, path)
    if v is None and len(path) == 5 and path[:2] == ["hydraulics", "circuits"] and path[3] == "accumulator":
        v = _get(data, ["hydraulics", "accumulator", path[4]])
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else None


def set_value(data: dict, key: str, value: Any) -> None:
    """Set `key` (dotted) in a config mapping in place; missing mappings (a circuit's own accumulator)
    are created; integer keys (mass configs) accept their digits."""
    parts = key.split(".")
    node = data
    for part in parts[:-1]:
        k = _key(node, part)
        if not isinstance(node.get(k), dict):
            node[k] = {}
        node = node[k]
    node[_key(node, parts[-1])] = value


def with_values(cfg: RigConfig, values: dict[str, float]) -> RigConfig:
    """A copy of `cfg` (a rig or a vehicle config) with each dotted key set to its SI value, validated
    again."""
    data = cfg.model_dump()
    for k, v in values.items():
        set_value(data, k, float(v))
    return type(cfg).model_validate(data)


# --- ranges ---------------------------------------------------------------------------------------


def _bound(adapter: TypeAdapter, text: str) -> float:
    try:
        return float(adapter.validate_python(text))
    except ValidationError as err:
        msg = err.errors()[0]["msg"]
        raise ValueError(msg.removeprefix("Value error, ")) from None


def _adapter(annotation: Any) -> TypeAdapter:
    """The validator of a quantity type (building one costs ~0.4 ms; a config asks for the same few)."""
    try:
        return _cached_adapter(annotation)
    except TypeError:  # an unhashable annotation: built each time
        return TypeAdapter(annotation)


@lru_cache(maxsize=64)
def _cached_adapter(annotation: Any) -> TypeAdapter:
    return TypeAdapter(annotation)


def parse_range(text: str, value: float, annotation: Any) -> tuple[float, float]:
    """(lower, upper) in SI of a range as written, for a value `value` of the quantity type `annotation`."""
    s = str(text).strip()
    adapter = _adapter(annotation)
    m = _REL.match(s)
    if m:
        r = float(m.group(1)) / 100.0
        if not 0 < r < 1:
            raise ValueError(f"a relative range must be between 0 and 100 %, got {s!r}")
        if value == 0:
            raise ValueError("a relative range of a value that is 0 is empty; give an absolute range "
                             "(e.g. '0 .. 2 kN*s/m')")
        lo, hi = sorted((value * (1 - r), value * (1 + r)))
        return _bound(adapter, repr(lo)), _bound(adapter, repr(hi))
    m = _SYM.match(s)
    if m:
        half = _half_width(annotation, m.group(1), m.group(2))
        return _bound(adapter, repr(value - half)), _bound(adapter, repr(value + half))
    if ".." in s:
        a, b = (p.strip() for p in s.split("..", 1))
        if _BARE.match(a) and not _BARE.match(b) and _UNIT.match(b):
            a = f"{a} {_UNIT.match(b).group(1)}"
        if _BARE.match(b) and not _BARE.match(a) and _UNIT.match(a):
            b = f"{b} {_UNIT.match(a).group(1)}"
        lo, hi = _bound(adapter, a), _bound(adapter, b)
        if not lo < hi:
            raise ValueError(f"the range {s!r} is empty (its lower bound must be below its upper)")
        return lo, hi
    raise ValueError(f"cannot read {s!r} as a range: give '±10 %', '±5 cm' or '0 .. 2 kN*s/m'")


def _half_width(annotation: Any, number: str, unit: str) -> float:
    """The SI half-width of '±5 cm' in the dimension of `annotation` (a width may be 0 or above)."""
    from hiscli.units import parse_quantity

    half = parse_quantity(f"{number} {unit}".strip(), dimension_of(annotation))
    if not half > 0:
        raise ValueError(f"a ± range needs a positive half-width, got {number} {unit}")
    return half


def _offset_type():
    from hiscli.quantities import Length

    return Length


def values(cfg: RigConfig) -> list[UncertainValue]:
    """Every declared value, expanded and in SI (the config must be free of `problems`)."""
    out, problems = _resolve(cfg)
    if problems:
        from hiscli.config.load import problems_error

        raise problems_error("uncertain", problems)
    return out


def problems(cfg: RigConfig) -> list[tuple[str, str]]:
    """What is wrong with the `uncertain:` block: (uncertain.<key>, what), one per problem."""
    return _resolve(cfg)[1]


def _resolve(cfg: RigConfig) -> tuple[list[UncertainValue], list[tuple[str, str]]]:
    data = cfg.model_dump()
    out, bad = [], []
    for declared, text in cfg.uncertain.items():
        where = f"uncertain.{declared}"
        if declared == OFFSET_KEY:
            try:
                lo, hi = parse_range(text, SPRUNG_SENSOR_OFFSET_M, _offset_type())  # on a typical offset
            except ValueError as exc:
                bad.append((where, str(exc)))
                continue
            out.append(UncertainValue(OFFSET_KEY, declared, str(text), float("nan"), float("nan"),
                                      float("nan"), "length"))
            continue
        paths = expand(declared, data)
        if not paths:
            bad.append((where, "the wildcard matches no key of the config"))
        for parts in paths:
            key = ".".join(parts)
            t = leaf_type(parts, data, type(cfg))
            v = config_value(data, parts)
            dim = dimension_of(t) if t is not None else None
            if t is None or v is None or dim is None:
                bad.append((where, f"unknown key: {key} is not a value of the config{_nearest(parts, data)}"
                            if t is None or v is None else f"{key} is not a quantity of the config"))
                break  # one error for a wildcard's every match
            try:
                lo, hi = parse_range(text, v, t)
            except ValueError as exc:
                bad.append((where, f"{text!r}: {exc}"))
                continue
            if not lo <= v <= hi:
                u = UncertainValue(key, declared, str(text), v, lo, hi, dim)
                bad.append((where, f"the range {text!r} ({u.shown(lo)} .. {u.shown(hi)}) excludes the "
                            f"config's value {u.shown(v)}" + (f" of {key}" if key != declared else "")))
                continue
            out.append(UncertainValue(key, declared, str(text), v, lo, hi, dim))
    return out, bad


def offset_bounds(cfg: RigConfig, stated: float) -> tuple[float, float] | None:
    """The sprung-sensor offset's range around the recordings' `stated` offset (m), if declared."""
    text = cfg.uncertain.get(OFFSET_KEY)
    if text is None:
        return None
    lo, hi = parse_range(text, stated, _offset_type())
    return max(lo, 1e-3), hi


def accepted_bounds(cfg: RigConfig, u: UncertainValue, iterations: int = 40) -> tuple[float, float]:
    """`u`'s range narrowed to what the whole config accepts (a gas volume no larger than its shell):
    each refused bound is moved toward the config's value by bisection."""
    def ok(x: float) -> bool:
        try:
            with_values(cfg, {u.key: x})
            return True
        except (ValidationError, ValueError):
            return False

    out = []
    for b in (u.lower, u.upper):
        if ok(b):
            out.append(b)
            continue
        good, bad = u.value, b
        for _ in range(iterations):
            mid = 0.5 * (good + bad)
            good, bad = (mid, bad) if ok(mid) else (good, mid)
        out.append(good)
    return out[0], out[1]
