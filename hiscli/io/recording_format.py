"""The recording format (specs/recording-format.md, versions 1 and 2): its names and limits, and the checks
the reader (values from a file) and the writer (values from a `Recording`) share, each refusing with an
`InputError` naming the object and the one thing wrong; HDF5 attribute values coerced to Python types."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from datetime import datetime
from typing import Any

import h5py
import numpy as np

from hiscli.config.setup import ARRANGEMENT_NAMES
from hiscli.errors import InputError
from hiscli.io.types import (
    CHANNELS,
    EXCITATIONS,
    SI_UNIT,
    SPRUNG,
    Event,
    Recording,
    Run,
    Step,
    known_dimension,
)
from hiscli.units import MAX_PRESSURE, ureg

FORMAT = "his-recording"
FORMAT_VERSION = 1  # the version written for a recording version 1 can hold
FORMAT_VERSION_2 = 2  # written for extra channels, channel_units or kind broadband
SUPPORTED_VERSIONS = (1, 2)  # the versions `check_root` reads; version 3 (vehicles) is io/vehicle_format.py's
READ_VERSIONS = (1, 2, 3)  # the versions `read_recording` reads
KINDS = ("free-decay", "stepped-sine", "broadband")
V2_KINDS = ("broadband",)
IMPULSE_SIDES = ("left", "right")

# Channels each kind needs; other known channels are allowed.
NEEDED_CHANNELS = {
    "free-decay": SPRUNG,
    "stepped-sine": CHANNELS,
    "broadband": (*CHANNELS, "drive"),
}
GROUP = {"free-decay": "events", "stepped-sine": "steps", "broadband": "runs"}
MEMBER_ATTRS = {
    "free-decay": ("impulse_side", "impulse_time_s"),
    "stepped-sine": ("frequency_Hz", "amplitude_m"),
    "broadband": ("excitation", "band_Hz", "amplitude_m"),
}

# Enough data to analyse.
MIN_DECAY_SAMPLES = 64  # per free-decay event
MIN_STEP_SAMPLES = 16  # per stepped-sine step
MIN_STEP_CYCLES = 2.0  # full cycles of the step frequency, duration = n_samples / sample_rate_Hz
MIN_RUN_CYCLES = 4.0  # broadband: cycles of the lowest band frequency in a run

STANDARD_GRAVITY = 9.80665  # m/s²: `g` on an acceleration channel (pint's `g` is the gram)
GRAVITY_NAMES = ("g", "g0", "g_0", "gn", "g_n")

COMPRESSION_LEVEL = 4  # gzip level of written datasets (with shuffle)

# Root attributes, in the order they are checked and written.
REQUIRED_ATTRS = (
    "format",
    "format_version",
    "kind",
    "arrangement",
    "dampers_installed",
    "mass_config",
    "mean_pressure_Pa",
    "sample_rate_Hz",
    "channels",
    "sprung_sensor_offset_m",
)
OPTIONAL_STR_ATTRS = ("rig", "description", "created", "software")
OPTIONAL_BOOL_ATTRS = ("synthetic",)
OPTIONAL_STR_LIST_ATTRS = ("import_warnings",)  # daq-import.md: the import's warnings, one str each
V2_ATTRS = ("channel_units",)  # root attributes version 2 defines (an unknown attribute in version 1)

# ---------------------------------------------------------------------------------------------------------
# Checks shared by the reader (values from a file) and the writer (values from a Recording)


def check_root(raw: Mapping[str, Any], where: str) -> dict:
    """Coerce and check the required root attributes; returns them as plain Python values."""
    a = "root attribute"
    version = check_format_version(raw, where)
    kind = _as_str(raw["kind"], where, f"{a} kind")
    _one_of(kind, KINDS, where, f"{a} kind")
    if kind in V2_KINDS and version < FORMAT_VERSION_2:
        raise InputError(where, f"{a} kind is {kind!r}, which needs format_version 2 (file says {version})")
    arrangement = _as_str(raw["arrangement"], where, f"{a} arrangement")
    _one_of(arrangement, ARRANGEMENT_NAMES, where, f"{a} arrangement")
    dampers = _as_bool(raw["dampers_installed"], where, f"{a} dampers_installed")
    mass_config = _as_int(raw["mass_config"], where, f"{a} mass_config")
    if mass_config < 1:
        raise InputError(where, f"{a} mass_config is {mass_config}, must be 1 or more")
    pressure = _as_real(raw["mean_pressure_Pa"], where, f"{a} mean_pressure_Pa")
    if not (math.isfinite(pressure) and 0 <= pressure <= MAX_PRESSURE):
        raise InputError(where, f"{a} mean_pressure_Pa is {pressure}, must be in [0, {MAX_PRESSURE:g}] Pa")
    if arrangement == "none" and pressure != 0:
        raise InputError(where, f"{a} mean_pressure_Pa is {pressure}, must be 0 when arrangement is 'none'")
    fs = _as_real(raw["sample_rate_Hz"], where, f"{a} sample_rate_Hz")
    if not (math.isfinite(fs) and fs > 0):
        raise InputError(where, f"{a} sample_rate_Hz is {fs}, must be finite and > 0")
    channels = _as_channels(raw["channels"], where, version)
    missing = [c for c in NEEDED_CHANNELS[kind] if c not in channels]
    if missing:
        raise InputError(where, f"{a} channels lacks {', '.join(missing)}, which a {kind} file needs")
    offset = _as_real(raw["sprung_sensor_offset_m"], where, f"{a} sprung_sensor_offset_m")
    if not (math.isfinite(offset) and offset > 0):
        raise InputError(where, f"{a} sprung_sensor_offset_m is {offset}, must be finite and > 0")
    return {
        "format_version": version,
        "kind": kind,
        "arrangement": arrangement,
        "dampers_installed": dampers,
        "mass_config": mass_config,
        "mean_pressure_Pa": pressure,
        "sample_rate_Hz": fs,
        "channels": channels,
        "sprung_sensor_offset_m": offset,
    }


def check_format_version(raw: Mapping[str, Any], where: str) -> int:
    """The root attributes format and format_version (of `SUPPORTED_VERSIONS`), checked first."""
    a = "root attribute"
    fmt = _as_str(raw["format"], where, f"{a} format")
    if fmt != FORMAT:
        raise InputError(where, f"{a} format is {fmt!r}, expected {FORMAT!r}")
    version = _as_int(raw["format_version"], where, f"{a} format_version")
    if version not in SUPPORTED_VERSIONS:
        supported = ", ".join(str(v) for v in READ_VERSIONS)
        raise InputError(
            where, f"{a} format_version is {version}, not supported (this version reads {supported})"
        )
    return version


def _as_channels(value: Any, where: str, version: int = FORMAT_VERSION) -> list[str]:
    """A 1-D array (or list) of channel names, bytes or unicode, each once; in version 1 known names only."""
    label = "root attribute channels"
    if isinstance(value, (list, tuple)):
        value = np.array(value, dtype=object)
    if not isinstance(value, np.ndarray) or value.ndim != 1:
        raise InputError(where, f"{label} must be a 1-D array of strings, got {_describe(value)}")
    names = []
    for item in value.tolist():
        if isinstance(item, bytes):
            try:
                item = item.decode("utf-8")
            except UnicodeDecodeError:
                raise InputError(where, f"{label} holds {item!r}, which is not UTF-8") from None
        if not isinstance(item, str):
            raise InputError(where, f"{label} must be an array of strings, got {_describe(value)}")
        names.append(item.rstrip(" \0"))  # fixed-length strings may be space- or NUL-padded
    for name in names:
        if version < FORMAT_VERSION_2 and name not in CHANNELS:
            extra = " (extra channels need format_version 2)" if known_dimension(name) else ""
            raise InputError(
                where, f"{label} holds unknown channel {name!r} (known: {', '.join(CHANNELS)}){extra}"
            )
        if not name:
            raise InputError(where, f"{label} holds an empty channel name")
        if names.count(name) > 1:
            raise InputError(where, f"{label} names channel {name!r} more than once")
    return names


def check_array_meta(shape: tuple | None, dtype: np.dtype, n_channels: int, where: str) -> None:
    """Dtype and shape of an `acceleration` array, from metadata only."""
    ds = "dataset acceleration"
    if dtype.kind != "f" or dtype.itemsize not in (4, 8):
        raise InputError(where, f"{ds} has dtype {dtype}; the format requires float32 or float64")
    if shape is None or (len(shape) == 2 and 0 in shape) or (len(shape) == 1 and shape[0] == 0):
        raise InputError(where, f"{ds} is empty")
    if len(shape) == 1:
        raise InputError(where, f"{ds} is one-dimensional {shape}; expected (n_samples, n_channels)")
    if len(shape) != 2:
        raise InputError(where, f"{ds} has shape {shape}; expected (n_samples, n_channels)")
    if shape[1] != n_channels:
        raise InputError(where, f"{ds} has {shape[1]} columns but root attribute channels names {n_channels}")


def check_units(value: Any, channels: list[str], where: str,
                dimension: Callable[[str], str | None] = known_dimension) -> tuple[list[str], list[float]]:
    """Version 2 `channel_units`: one pint string per channel.  Returns (units as held in memory, factors
    to SI per column).  Known channels must have their dimension (accelerometers m/s², where `g` is the
    standard gravity; drive length; pressure_* pressure; force_* force) and become SI; others are kept.
    Absent (None), every channel is taken in the SI unit of its name.  `dimension` maps a name to its
    dimension (version 3: `vehicle_format.channel_dimension`)."""
    label = "root attribute channel_units"
    if value is None:
        return [SI_UNIT[d] if (d := dimension(c)) else "" for c in channels], [1.0] * len(channels)
    if isinstance(value, (list, tuple)):
        value = np.array(value, dtype=object)
    if not isinstance(value, np.ndarray) or value.ndim != 1:
        raise InputError(where, f"{label} must be a 1-D array of strings, got {_describe(value)}")
    if value.size != len(channels):
        raise InputError(where, f"{label} holds {value.size} units but root attribute channels names "
                                f"{len(channels)} channels")
    units, factors = [], []
    for name, item in zip(channels, value.tolist(), strict=True):
        unit = _as_str(item, where, f"{label} of channel {name}").strip(" \0")
        dim = dimension(name)
        if dim is None:
            units.append(unit)
            factors.append(1.0)
            continue
        factors.append(_si_factor(unit, dim, where, f"{label} of channel {name}"))
        units.append(SI_UNIT[dim])
    return units, factors


def _si_factor(unit: str, dim: str, where: str, label: str) -> float:
    """The factor taking a value in `unit` to the SI unit of `dim` (pint; `g` for an acceleration is the
    standard gravity).  Offset units (°C) cannot occur: no known dimension has one."""
    target = SI_UNIT[dim]
    if dim == "acceleration" and unit in GRAVITY_NAMES:
        return STANDARD_GRAVITY
    if not unit:
        raise InputError(where, f"{label} is empty (a {dim} needs a unit compatible with {target})")
    try:
        factor = float(ureg().Quantity(1.0, unit).to(target).magnitude)
    except Exception as exc:  # pint raises several types for unparsable or incompatible units
        art = "an" if dim[0] in "aeiou" else "a"
        kind = f"is not {art}" if "Dimensionality" in type(exc).__name__ else f"cannot be read as {art}"
        raise InputError(where, f"{label} is {unit!r}, which {kind} {dim} unit (expected units "
                                f"compatible with {target})") from None
    if not (math.isfinite(factor) and factor > 0):
        raise InputError(where, f"{label} is {unit!r}, not a usable {dim} unit")
    return factor


def check_member(kind: str, attrs: Mapping[str, Any], n: int, fs: float, where: str) -> dict:
    """The attributes of one event or step, and whether it holds enough samples to analyse."""
    duration = n / fs
    if kind == "free-decay":
        if "impulse_side" not in attrs:
            raise InputError(where, "attribute impulse_side is missing")
        side = _as_str(attrs["impulse_side"], where, "attribute impulse_side")
        _one_of(side, IMPULSE_SIDES, where, "attribute impulse_side")
        return {"impulse_side": side, "impulse_time_s": check_event_time(attrs, n, fs, where)}
    if kind == "broadband":
        return _check_run(attrs, n, fs, where)

    for name in ("frequency_Hz", "amplitude_m"):
        if name not in attrs:
            raise InputError(where, f"attribute {name} is missing")
    freq = _as_real(attrs["frequency_Hz"], where, "attribute frequency_Hz")
    if not (math.isfinite(freq) and freq > 0):
        raise InputError(where, f"attribute frequency_Hz is {freq}, must be finite and > 0")
    if freq >= fs / 2:
        raise InputError(
            where, f"attribute frequency_Hz is {freq}, not below the Nyquist frequency {fs / 2:g} Hz"
        )
    amp = _as_real(attrs["amplitude_m"], where, "attribute amplitude_m")
    if not (math.isfinite(amp) and amp > 0):
        raise InputError(where, f"attribute amplitude_m is {amp}, must be finite and > 0")
    if n < MIN_STEP_SAMPLES:
        raise InputError(where, f"holds {n} samples, too few to analyse (at least {MIN_STEP_SAMPLES})")
    cycles = duration * freq
    if cycles < MIN_STEP_CYCLES * (1 - 1e-9):
        raise InputError(
            where,
            f"holds {cycles:.3g} cycles of {freq:g} Hz ({n} samples), "
            f"too few to analyse (at least {MIN_STEP_CYCLES:g} full cycles)",
        )
    return {"frequency_Hz": freq, "amplitude_m": amp}


def check_event_time(attrs: Mapping[str, Any], n: int, fs: float, where: str) -> float | None:
    """A free-decay event's optional impulse_time_s (within the recording), and enough samples."""
    duration = n / fs
    t_imp = None
    if attrs.get("impulse_time_s") is not None:
        t_imp = _as_real(attrs["impulse_time_s"], where, "attribute impulse_time_s")
        if not (math.isfinite(t_imp) and 0 <= t_imp < duration):
            raise InputError(
                where, f"attribute impulse_time_s is {t_imp}, outside the recording (0 to {duration:g} s)"
            )
    if n < MIN_DECAY_SAMPLES:
        raise InputError(where, f"holds {n} samples, too few to analyse (at least {MIN_DECAY_SAMPLES})")
    return t_imp


def _check_run(attrs: Mapping[str, Any], n: int, fs: float, where: str) -> dict:
    """The attributes of one broadband run: excitation, band_Hz [low, high] and amplitude_m."""
    for name in MEMBER_ATTRS["broadband"]:
        if name not in attrs:
            raise InputError(where, f"attribute {name} is missing")
    exc = _as_str(attrs["excitation"], where, "attribute excitation")
    _one_of(exc, EXCITATIONS, where, "attribute excitation")
    band = attrs["band_Hz"]
    band = np.asarray(band) if isinstance(band, (list, tuple, np.ndarray)) else band
    if not (isinstance(band, np.ndarray) and band.shape == (2,) and band.dtype.kind in "fiu"):
        raise InputError(where, f"attribute band_Hz must be two numbers [low, high], got {_describe(band)}")
    lo, hi = float(band[0]), float(band[1])
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise InputError(where, f"attribute band_Hz is [{lo:g}, {hi:g}], need 0 < low < high")
    if hi >= fs / 2:
        raise InputError(where, f"attribute band_Hz is [{lo:g}, {hi:g}], its high end not below the "
                                f"Nyquist frequency {fs / 2:g} Hz")
    amp = _as_real(attrs["amplitude_m"], where, "attribute amplitude_m")
    if not (math.isfinite(amp) and amp > 0):
        raise InputError(where, f"attribute amplitude_m is {amp}, must be finite and > 0")
    cycles = n / fs * lo
    if cycles < MIN_RUN_CYCLES * (1 - 1e-9):
        raise InputError(where, f"holds {n / fs:g} s ({n} samples), too short for the band's low end "
                                f"{lo:g} Hz (at least {MIN_RUN_CYCLES:g} cycles, {MIN_RUN_CYCLES / lo:g} s)")
    return {"excitation": exc, "band_Hz": (lo, hi), "amplitude_m": amp}


def check_finite(data: np.ndarray, channels: list[str], fs: float, where: str) -> None:
    bad = ~np.isfinite(data)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        what = "NaN" if np.isnan(data[i, j]) else "an infinite value"
        raise InputError(
            where, f"dataset acceleration, channel {channels[j]}, has {what} at sample {i} (t = {i / fs:g} s)"
        )


def check_optional(attrs: dict, where: str) -> None:
    """Check (and convert in place) the optional root attributes the spec names; unknown ones are kept."""
    for name in OPTIONAL_STR_ATTRS:
        if name in attrs:
            attrs[name] = _as_str(attrs[name], where, f"root attribute {name}")
    for name in OPTIONAL_BOOL_ATTRS:
        if name in attrs:
            attrs[name] = _as_bool(attrs[name], where, f"root attribute {name}")
    for name in OPTIONAL_STR_LIST_ATTRS:
        if name in attrs:
            attrs[name] = _as_str_list(attrs[name], where, f"root attribute {name}")
    if "created" in attrs:
        try:
            datetime.fromisoformat(attrs["created"])
        except ValueError:
            raise InputError(
                where, f"root attribute created is {attrs['created']!r}, not an ISO 8601 date and time"
            ) from None


def version_of(rec: Recording) -> int:
    """The format version `write_recording` writes: 2 for extra channels, channel_units or broadband."""
    extra = any(c not in CHANNELS for c in rec.channels)
    v2 = extra or rec.channel_units is not None or rec.kind in V2_KINDS
    return FORMAT_VERSION_2 if v2 else FORMAT_VERSION


def check_recording(rec: Recording, where: str) -> None:
    """Check an in-memory recording as the reader checks a file (used before writing)."""
    version = version_of(rec)
    raw = {
        "format": FORMAT,
        "format_version": version,
        "kind": rec.kind,
        "arrangement": rec.arrangement,
        "dampers_installed": rec.dampers_installed,
        "mass_config": rec.mass_config,
        "mean_pressure_Pa": rec.mean_pressure_Pa,
        "sample_rate_Hz": rec.sample_rate_Hz,
        "channels": rec.channels,
        "sprung_sensor_offset_m": rec.sprung_sensor_offset_m,
    }
    root = check_root(raw, where)
    check_optional(dict(rec.attrs), where)
    if version == FORMAT_VERSION_2:
        check_units(rec.channel_units, root["channels"], where)
    kind, fs, gname = root["kind"], root["sample_rate_Hz"], GROUP[root["kind"]]
    members = rec.members
    if not members:
        raise InputError(f"{where}:/{gname}", f"group has no members (a {kind} recording needs {gname})")
    for i, m in enumerate(members):
        mwhere = f"{where}:/{gname}/{i:03d}"
        data = np.asarray(m.acceleration)
        check_array_meta(data.shape, data.dtype, len(root["channels"]), mwhere)
        check_member(kind, _member_attrs(m), data.shape[0], fs, mwhere)
        check_finite(data, root["channels"], fs, mwhere)


def _member_attrs(m: Event | Step | Run) -> dict:
    """A member's attributes as the file names them."""
    if isinstance(m, Event):
        return {"impulse_side": m.impulse_side, "impulse_time_s": m.impulse_time_s}
    if isinstance(m, Run):
        return {"excitation": m.excitation, "band_Hz": np.asarray(m.band_hz, dtype=float),
                "amplitude_m": m.amplitude_m}
    return {"frequency_Hz": m.frequency_hz, "amplitude_m": m.amplitude_m}


# ---------------------------------------------------------------------------------------------------------
# Value coercion: HDF5 attributes come back as numpy scalars, bytes or 1-element arrays


def _scalar(value: Any) -> Any:
    """Unwrap a 1-element array (as some writers, e.g. MATLAB, store scalars); other values unchanged."""
    if isinstance(value, np.ndarray) and value.size == 1:
        return value.reshape(-1)[0]
    return value


def _as_str(value: Any, where: str, label: str) -> str:
    v = _scalar(value)
    if isinstance(v, bytes):
        try:
            return v.decode("utf-8").rstrip("\0")
        except UnicodeDecodeError:
            raise InputError(where, f"{label} is not UTF-8 text") from None
    if isinstance(v, str):
        return str(v)
    raise InputError(where, f"{label} must be a string, got {_describe(value)}")


def _as_str_list(value: Any, where: str, label: str) -> list[str]:
    """An array of strings (or one string) as a list of str."""
    if isinstance(value, (str, bytes)) or (isinstance(value, np.ndarray) and value.ndim == 0):
        return [_as_str(value, where, label)]
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_as_str(v, where, label) for v in value]
    raise InputError(where, f"{label} must be an array of strings, got {_describe(value)}")


def _as_int(value: Any, where: str, label: str) -> int:
    v = _scalar(value)
    if isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)):
        return int(v)
    raise InputError(where, f"{label} must be an integer, got {_describe(value)}")


def _as_bool(value: Any, where: str, label: str) -> bool:
    v = _scalar(value)
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)) and v in (0, 1):
        return bool(v)
    raise InputError(where, f"{label} must be a boolean (or 0/1), got {_describe(value)}")


def _as_real(value: Any, where: str, label: str) -> float:
    v = _scalar(value)
    if isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_)):
        return float(v)
    raise InputError(where, f"{label} must be a number, got {_describe(value)}")


def _one_of(value: str, allowed: tuple[str, ...], where: str, label: str) -> None:
    if value not in allowed:
        raise InputError(where, f"{label} is {value!r}, expected one of {', '.join(allowed)}")


def plain(value: Any) -> Any:
    """Numpy scalars to Python ones and bytes to str, so `rec.attrs` is easy to use and to write back."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bytes):
        try:
            return value.decode("utf-8")
        except UnicodeDecodeError:
            return value
    return value


def _describe(value: Any) -> str:
    """A short description of a value for messages, e.g. "str 'four'" or "array of shape (2, 3)"."""
    if isinstance(value, h5py.Empty):
        return "an empty attribute"
    if isinstance(value, np.ndarray) and value.size != 1:
        return f"an array of shape {value.shape}"
    v = _scalar(value)
    text = repr(v.item() if isinstance(v, np.generic) else v)
    if len(text) > 40:
        text = text[:37] + "..."
    return f"{type(v).__name__} {text}"


def first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else exc.__class__.__name__
