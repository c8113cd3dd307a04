"""Recording format version 3 (specs/recording-format.md, "Version 3"): a vehicle of a topology config on a
post rig.  The typed in-memory recording (`VehicleRecording` with `VehicleEvent`, `VehicleStep`,
`VehicleRun`), the format's names and checks (shared by the reader and the writer, each refusing with one
`InputError` naming the file or object and the one thing wrong), and the named drive patterns.

`hiscli.io.read_recording` returns a `VehicleRecording` for a version-3 file (a `Recording` for versions 1
and 2), and `write_recording` writes one as version 3; the reading and writing are in
`io/vehicle_recording.py`.

Channels (SI after reading; `channel_units` as in version 2): `body_<station>` and `wheel_<station>`
(m/s², up positive), `drive_<station>` (m, the post's displacement), `pressure_<circuit>` (Pa gauge),
`force_<station>` (N); other names are kept and ignored.  Each stepped-sine step and broadband run carries
`drive_pattern`, a JSON object station → gain (a post not named stands still), and needs the `drive_`
channel of every post it moves.

Named patterns (`drive_pattern`), from the stations' positions relative to the c.g. (x forward, y left):
`bounce` every post +1; `roll` left (y > 0) +1, right (y < 0) −1; `pitch` front (x > 0) +1, rear −1;
`warp` sign(x)·sign(y) (fl, rr +1; fr, rl −1); or a station's name, that post alone.  A station on the
centre line (y = 0) stands still in roll and warp, one at x = 0 in pitch and warp.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hiscli.errors import InputError
from hiscli.io.recording_format import (
    FORMAT,
    KINDS,
    _as_bool,
    _as_channels,
    _as_int,
    _as_real,
    _as_str,
    _describe,
    _one_of,
    check_event_time,
    check_member,
)
from hiscli.io.types import SI_UNIT, Channels
from hiscli.units import MAX_PRESSURE

FORMAT_VERSION_3 = 3
REQUIRED_ATTRS_V3 = ("format", "format_version", "kind", "vehicle", "stations", "dampers_installed",
                     "sample_rate_Hz", "channels")
PRESSURE_ATTRS = ("mean_pressure_Pa", "circuit_pressures_Pa")  # exactly one of them
V3_ATTRS = ("channel_units", *PRESSURE_ATTRS)  # read and written by the v3 code, not kept in `attrs`
MEMBER_ATTRS_V3 = {
    "free-decay": ("impulse_station", "impulse_time_s"),
    "stepped-sine": ("frequency_Hz", "amplitude_m", "drive_pattern"),
    "broadband": ("excitation", "band_Hz", "amplitude_m", "drive_pattern"),
}
# channel prefixes: <prefix>_<station> (or _<circuit> for pressures) and their dimension
PREFIX_DIMENSION = {"body": "acceleration", "wheel": "acceleration", "drive": "length", "force": "force",
                    "pressure": "pressure"}
STATION_PREFIXES = ("body", "wheel", "drive", "force")
NAMED_PATTERNS = ("bounce", "roll", "pitch", "warp")


# ---------------------------------------------------------------------------------------------------------
# The typed recording


@dataclass
class VehicleEvent:
    """One free decay: the body struck (or released) at `impulse_station`."""

    acceleration: np.ndarray  # (n_samples, n_channels), every channel despite the name
    impulse_station: str
    impulse_time_s: float | None = None
    name: str = ""


@dataclass
class VehicleStep:
    """One stepped-sine step: the posts move as gain × the reference displacement, amplitude `amplitude_m`."""

    acceleration: np.ndarray
    frequency_hz: float
    amplitude_m: float
    drive_pattern: dict[str, float]
    name: str = ""


@dataclass
class VehicleRun:
    """One broadband run (random or chirp reference displacement over `band_hz`) of a drive pattern."""

    acceleration: np.ndarray
    excitation: str
    band_hz: tuple[float, float]
    amplitude_m: float
    drive_pattern: dict[str, float]
    name: str = ""


@dataclass
class VehicleRecording(Channels):
    """A version-3 recording: a vehicle of a topology config on a post rig (see the module docstring).

    The circuits' mean pressures are `mean_pressure_Pa` (every circuit) or `circuit_pressures_Pa` (one per
    circuit in the config's order), exactly one of them not None (`circuit_pressures`).  `channel_units`:
    None means each channel in the SI unit of its name; `read_recording` sets the SI strings."""

    kind: str  # "free-decay" | "stepped-sine" | "broadband"
    vehicle: str  # the config's `name`
    stations: list[str]
    dampers_installed: bool
    sample_rate_Hz: float
    channels: list[str]
    mean_pressure_Pa: float | None = None
    circuit_pressures_Pa: list[float] | None = None
    events: list[VehicleEvent] = field(default_factory=list)
    steps: list[VehicleStep] = field(default_factory=list)
    runs: list[VehicleRun] = field(default_factory=list)
    attrs: dict = field(default_factory=dict)  # optional and unknown root attributes, kept as read
    source: str = ""
    channel_units: list[str] | None = None

    format_version = FORMAT_VERSION_3

    @staticmethod
    def unit_of(name: str) -> str:
        """A channel's SI unit by its name (a file without `channel_units`)."""
        return default_unit_v3(name)

    def stations_with(self, prefix: str) -> list[str]:
        """The stations (in `stations` order) with a `<prefix>_<station>` channel, e.g. prefix "body"."""
        return [s for s in self.stations if f"{prefix}_{s}" in self.channels]

    def columns(self, data: np.ndarray, prefix: str, stations: list[str] | None = None) -> np.ndarray:
        """(n, k) the `<prefix>_<station>` columns of `data` for `stations` (default all that have one)."""
        stations = self.stations_with(prefix) if stations is None else stations
        return data[:, [self.channels.index(f"{prefix}_{s}") for s in stations]]

    @property
    def synthetic(self) -> bool:
        return bool(self.attrs.get("synthetic", False))

    def circuit_pressures(self, circuits: list[str] | tuple[str, ...]) -> dict[str, float]:
        """Each circuit's mean pressure (gauge Pa) for a config whose circuits are `circuits` (its order);
        InputError when `circuit_pressures_Pa` holds another number of them."""
        if self.circuit_pressures_Pa is None:
            return dict.fromkeys(circuits, float(self.mean_pressure_Pa or 0.0))
        if len(self.circuit_pressures_Pa) != len(circuits):
            raise InputError(self.source or "recording", f"root attribute circuit_pressures_Pa holds "
                             f"{len(self.circuit_pressures_Pa)} pressures, but the vehicle has "
                             f"{len(circuits)} circuits ({', '.join(circuits) or 'none'})")
        return dict(zip(circuits, map(float, self.circuit_pressures_Pa), strict=True))

    def label(self) -> str:
        """The pressures in bar, for tables and legends."""
        if self.circuit_pressures_Pa is None:
            return f"{(self.mean_pressure_Pa or 0.0) / 1e5:g} bar"
        return "/".join(f"{p / 1e5:g}" for p in self.circuit_pressures_Pa) + " bar"


def refuse_vehicle(rec, where: str) -> None:
    """InputError for a `VehicleRecording` given to a half-car analysis (a rig config, not a vehicle's)."""
    if isinstance(rec, VehicleRecording):
        raise InputError(where, f"is a vehicle recording (format version 3, vehicle {rec.vehicle!r}); "
                                "analyse it with the vehicle's topology config (one with stations:), not a "
                                "half-car rig config")


def channel_dimension(name: str) -> str | None:
    """The dimension a version-3 channel name implies (`PREFIX_DIMENSION`), or None (kept, ignored)."""
    prefix, _, rest = name.partition("_")
    return PREFIX_DIMENSION.get(prefix) if rest else None


def default_unit_v3(name: str) -> str:
    dim = channel_dimension(name)
    return SI_UNIT[dim] if dim is not None else ""


# ---------------------------------------------------------------------------------------------------------
# Checks shared by the reader and the writer


def check_root_v3(raw: Mapping[str, Any], where: str) -> dict:
    """Coerce and check version 3's root attributes (`raw` holds the required ones and any present of
    `PRESSURE_ATTRS`); returns them as plain Python values."""
    a = "root attribute"
    fmt = _as_str(raw["format"], where, f"{a} format")
    if fmt != FORMAT:
        raise InputError(where, f"{a} format is {fmt!r}, expected {FORMAT!r}")
    version = _as_int(raw["format_version"], where, f"{a} format_version")
    if version != FORMAT_VERSION_3:
        raise InputError(where, f"{a} format_version is {version}, expected {FORMAT_VERSION_3}")
    kind = _as_str(raw["kind"], where, f"{a} kind")
    _one_of(kind, KINDS, where, f"{a} kind")
    vehicle = _as_str(raw["vehicle"], where, f"{a} vehicle")
    if not vehicle.strip():
        raise InputError(where, f"{a} vehicle is empty (the vehicle config's name)")
    stations = _as_names(raw["stations"], where, f"{a} stations")
    dampers = _as_bool(raw["dampers_installed"], where, f"{a} dampers_installed")
    fs = _as_real(raw["sample_rate_Hz"], where, f"{a} sample_rate_Hz")
    if not (math.isfinite(fs) and fs > 0):
        raise InputError(where, f"{a} sample_rate_Hz is {fs}, must be finite and > 0")
    mean, per_circuit = _check_pressures(raw, where)
    channels = _as_channels(raw["channels"], where, FORMAT_VERSION_3)
    for ch in channels:
        prefix, _, rest = ch.partition("_")
        if prefix in STATION_PREFIXES and rest and rest not in stations:
            raise InputError(where, f"{a} channels holds {ch!r}, but {rest!r} is not one of the root "
                                    f"attribute stations ({', '.join(stations)})")
    if not any(ch.startswith("body_") for ch in channels):
        raise InputError(where, f"{a} channels holds no body_<station> channel (a {kind} file needs the "
                                "body's accelerations)")
    return {"format_version": version, "kind": kind, "vehicle": vehicle, "stations": stations,
            "dampers_installed": dampers, "sample_rate_Hz": fs, "channels": channels,
            "mean_pressure_Pa": mean, "circuit_pressures_Pa": per_circuit}


def _check_pressures(raw: Mapping[str, Any], where: str) -> tuple[float | None, list[float] | None]:
    """Exactly one of mean_pressure_Pa (a number) and circuit_pressures_Pa (one number per circuit), each
    in [0, MAX_PRESSURE] Pa gauge."""
    a = "root attribute"
    given = [n for n in PRESSURE_ATTRS if raw.get(n) is not None]
    if len(given) != 1:
        what = "both" if given else "neither"
        raise InputError(where, f"{a}s mean_pressure_Pa and circuit_pressures_Pa: {what} given (exactly "
                                "one: every circuit's mean pressure, or one per circuit)")
    if given[0] == "mean_pressure_Pa":
        values = [_as_real(raw["mean_pressure_Pa"], where, f"{a} mean_pressure_Pa")]
    else:
        v = raw["circuit_pressures_Pa"]
        v = np.asarray(v) if isinstance(v, (list, tuple, np.ndarray)) else v
        if not (isinstance(v, np.ndarray) and v.ndim == 1 and v.size >= 1 and v.dtype.kind in "fiu"):
            raise InputError(where, f"{a} circuit_pressures_Pa must be a 1-D array of numbers, got "
                                    f"{_describe(v)}")
        values = [float(x) for x in v]
    for p in values:
        if not (math.isfinite(p) and 0 <= p <= MAX_PRESSURE):
            raise InputError(where, f"{a} {given[0]} holds {p}, must be in [0, {MAX_PRESSURE:g}] Pa")
    return (values[0], None) if given[0] == "mean_pressure_Pa" else (None, values)


def _as_names(value: Any, where: str, label: str) -> list[str]:
    """A 1-D array of distinct, non-empty names without spaces (bytes or unicode)."""
    if isinstance(value, (list, tuple)):
        value = np.array(value, dtype=object)
    if not isinstance(value, np.ndarray) or value.ndim != 1 or value.size == 0:
        raise InputError(where, f"{label} must be a non-empty 1-D array of strings, got {_describe(value)}")
    names = [_as_str(v, where, label).strip(" \0") for v in value.tolist()]
    for name in names:
        if not name or any(c.isspace() for c in name):
            raise InputError(where, f"{label} holds {name!r}, not a station name (non-empty, no spaces)")
        if names.count(name) > 1:
            raise InputError(where, f"{label} names {name!r} more than once")
    return names


def check_member_v3(kind: str, attrs: Mapping[str, Any], n: int, fs: float, stations: list[str],
                    channels: list[str], where: str) -> dict:
    """The attributes of one event, step or run of a version-3 file, checked; as plain Python values."""
    if kind == "free-decay":
        if "impulse_station" not in attrs:
            raise InputError(where, "attribute impulse_station is missing")
        station = _as_str(attrs["impulse_station"], where, "attribute impulse_station")
        _one_of(station, tuple(stations), where, "attribute impulse_station")
        return {"impulse_station": station, "impulse_time_s": check_event_time(attrs, n, fs, where)}
    out = check_member(kind, {k: v for k, v in attrs.items() if k != "drive_pattern"}, n, fs, where)
    if "drive_pattern" not in attrs:
        raise InputError(where, "attribute drive_pattern is missing")
    pattern = parse_drive_pattern(attrs["drive_pattern"], stations, where)
    missing = [s for s in pattern if f"drive_{s}" not in channels]
    if missing:
        raise InputError(where, f"attribute drive_pattern moves post {missing[0]}, but root attribute "
                                f"channels has no drive_{missing[0]} (every driven post needs its drive_ "
                                "channel)")
    return out | {"drive_pattern": pattern}


def parse_drive_pattern(value: Any, stations: list[str], where: str) -> dict[str, float]:
    """A `drive_pattern` attribute (a JSON object as a string; a mapping in memory) as {station: gain},
    the gains that are not 0, in `stations` order."""
    label = "attribute drive_pattern"
    if isinstance(value, Mapping):
        obj = dict(value)
    else:
        text = _as_str(value, where, label)
        try:
            obj = json.loads(text)
        except ValueError as exc:
            raise InputError(where, f"{label} is not JSON ({exc.msg} at character {exc.pos}): "
                                    f"{text[:40]!r}") from None
        if not isinstance(obj, dict):
            raise InputError(where, f"{label} must be a JSON object station -> gain, got {text[:40]!r}")
    for s, g in obj.items():
        if s not in stations:
            raise InputError(where, f"{label} names {s!r}, not one of the root attribute stations "
                                    f"({', '.join(stations)})")
        if isinstance(g, bool) or not isinstance(g, (int, float, np.integer, np.floating)) \
                or not math.isfinite(float(g)):
            raise InputError(where, f"{label}: the gain of {s} is {g!r}, must be a finite number")
    gains = {s: float(obj[s]) for s in stations if s in obj and float(obj[s]) != 0.0}
    if not gains:
        raise InputError(where, f"{label} moves no post (every gain is 0 or none given)")
    return gains


def pattern_json(pattern: Mapping[str, float]) -> str:
    """The attribute's text: integers where the gain is one (`{"fl": 1, "fr": -1}`)."""
    return json.dumps({s: int(g) if float(g).is_integer() else float(g) for s, g in pattern.items()})


# ---------------------------------------------------------------------------------------------------------
# Named drive patterns


def drive_pattern(name: str, positions: Mapping[str, tuple[float, float]]) -> dict[str, float]:
    """The posts' gains {station: gain} of a named pattern (`NAMED_PATTERNS`) or of one station's name.

    `positions` maps each station to (x, y) relative to the c.g. (x forward, y left), e.g.
    `station_positions(cfg)`.  bounce: +1 every post; roll: sign(y); pitch: sign(x); warp: sign(x)·sign(y)
    (posts on the centre line at 0 are left out: they stand still).  InputError (naming `--drive`) for an
    unknown name, or a pattern the layout cannot make (roll with every station on one side, pitch on a
    roll-plane vehicle, ...)."""
    stations = list(positions)
    if name in stations and name not in NAMED_PATTERNS:
        return {name: 1.0}
    sign = {s: (float(np.sign(x)), float(np.sign(y))) for s, (x, y) in positions.items()}
    law = {"bounce": lambda sx, sy: 1.0, "roll": lambda sx, sy: sy, "pitch": lambda sx, sy: sx,
           "warp": lambda sx, sy: sx * sy}.get(name)
    if law is None:
        raise InputError("--drive", f"unknown drive pattern {name!r} (expected {', '.join(NAMED_PATTERNS)} "
                                    f"or a station: {', '.join(stations)})")
    gains = {s: law(*sign[s]) for s in stations}
    gains = {s: g for s, g in gains.items() if g != 0.0}
    if name != "bounce" and not (any(g > 0 for g in gains.values()) and any(g < 0 for g in gains.values())):
        need = {"roll": "stations left (y > 0) and right (y < 0) of the c.g.",
                "pitch": "stations in front of (x > 0) and behind (x < 0) the c.g.",
                "warp": "stations in at least two diagonal corners (x·y > 0 and x·y < 0)"}[name]
        raise InputError("--drive", f"drive pattern {name!r} needs {need}; stations: "
                                    + ", ".join(f"{s} (x {x:g}, y {y:g})" for s, (x, y) in positions.items()))
    if not gains:
        raise InputError("--drive", "drive pattern 'bounce' needs at least one station")
    return gains


def station_positions(cfg) -> dict[str, tuple[float, float]]:
    """{station: (x, y)} relative to the c.g. of a `hiscli.config.topology.VehicleConfig` (m)."""
    cg = cfg.body.cg
    return {name: (st.x - cg.x, st.y - cg.y) for name, st in cfg.stations.items()}


def pattern_name(gains: Mapping[str, float], positions: Mapping[str, tuple[float, float]]) -> str:
    """The name of the pattern `gains` is (`NAMED_PATTERNS`, or a station driven alone, with gains as
    `drive_pattern` gives them), else its JSON text."""
    gains = {s: float(g) for s, g in gains.items() if float(g) != 0.0}
    if len(gains) == 1 and next(iter(gains.values())) == 1.0:
        return next(iter(gains))
    for name in NAMED_PATTERNS:
        try:
            if drive_pattern(name, positions) == gains:
                return name
        except InputError:
            continue
    return pattern_json(gains)
