"""Read and write rig recordings: HDF5 files in the format of specs/recording-format.md (versions 1 to 3;
version 3, vehicles on a post rig, in io/vehicle_format.py and io/vehicle_recording.py).

`read_recording` accepts any file that follows the format, whoever wrote it, and refuses one that breaks
it with an `InputError` naming the file, the object (root, group or member) and the one thing wrong.
`write_recording` checks a `Recording` the same way, then writes it atomically.

Layout (see the spec for meanings)::

    /                     root attributes: format, format_version, kind, arrangement, ...
    /events/000, 001, ... free decay: dataset `acceleration`, attrs impulse_side [, impulse_time_s]
    /steps/000, 001, ...  stepped sine: dataset `acceleration`, attrs frequency_Hz, amplitude_m
    /runs/000, 001, ...   broadband (v2): dataset `acceleration`, attrs excitation, band_Hz, amplitude_m

Version 2 adds channels beyond the four accelerometers, with units in the root attribute
`channel_units`.  The reader converts every channel of a known name to SI (the four accelerometers to
m/s², `drive` to m, `pressure_*` to Pa, `force_*` to N) and sets `channel_units` to those SI strings;
channels of other names keep their values and unit strings.  `write_recording` writes version 1 when the
recording is one (four-or-fewer accelerometer channels, no `channel_units`, not broadband), else 2.
The optional root attribute `import_warnings` (array of str, either version; specs/daq-import.md) holds the
warnings of the `his import` that made the file; `rec.attrs["import_warnings"]` is a list of str.
"""

from __future__ import annotations

import os
import uuid
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from hiscli.errors import InputError
from hiscli.io.recording_format import (
    COMPRESSION_LEVEL,
    FORMAT,
    FORMAT_VERSION_2,
    GROUP,
    MEMBER_ATTRS,
    OPTIONAL_BOOL_ATTRS,
    OPTIONAL_STR_ATTRS,
    OPTIONAL_STR_LIST_ATTRS,
    REQUIRED_ATTRS,
    V2_ATTRS,
    check_array_meta,
    check_finite,
    check_format_version,
    check_member,
    check_optional,
    check_recording,
    check_root,
    check_units,
    first_line,
    plain,
    version_of,
)
from hiscli.io.types import Event, Recording, Run, Step, default_unit
from hiscli.io.vehicle_format import FORMAT_VERSION_3, VehicleRecording

__all__ = ["MAX_BYTES", "REQUIRED_ATTRS", "read_recording", "version_of", "write_recording"]


# Refuse a file whose datasets would need more memory than this (bytes, all datasets together).
# Looked up at each call, so tests and callers may change it.
MAX_BYTES = 2 * 1024**3



# ---------------------------------------------------------------------------------------------------------
# Public API


def read_recording(path: str | os.PathLike, *, max_bytes: int | None = None) -> Recording | VehicleRecording:
    """Read and validate a recording file.  Opens it read-only and never changes it.

    A version-3 file (a vehicle on a post rig) gives a `VehicleRecording` (`io/vehicle_format.py`; read by
    `io/vehicle_recording.py` with the same checks and messages); versions 1 and 2 give a `Recording`
    whose `events` (free decay), `steps` (stepped sine) or `runs` (broadband,
    version 2) are in numeric member order, each `acceleration` of the stored dtype (float32 or float64)
    with columns in the order of `channels`.  Version 2: columns of known channels converted to SI and
    `channel_units` set to the SI strings (others as stored); version 1: `channel_units` is None.
    Optional and unknown root attributes go to `rec.attrs`; `rec.source` is `str(path)`.
    Raises `InputError(where, what)` for the first defect found; `where` is "<file>" for root attributes
    and "<file>:/events/003" (or group) for an object inside.  `max_bytes` (default `MAX_BYTES`) bounds
    the memory all datasets together may claim; it is checked from their shapes before any data is read.
    """
    src = str(path)
    p = Path(path)
    if not p.exists():
        raise InputError(src, "no such file")
    if p.is_dir():
        raise InputError(src, "is a directory, not a recording file")
    try:
        is_hdf5 = h5py.is_hdf5(p)
    except OSError as exc:
        raise InputError(src, f"cannot read ({first_line(exc)})") from None
    if not is_hdf5:
        raise InputError(src, "not an HDF5 file")
    try:
        f = h5py.File(p, "r")
    except OSError as exc:
        raise InputError(src, f"cannot open as HDF5 ({first_line(exc)})") from None
    with f:
        rec = _read_open_file(f, src, MAX_BYTES if max_bytes is None else max_bytes)
    rec.source = src
    return rec


def write_recording(rec: Recording | VehicleRecording, path: str | os.PathLike) -> None:
    """Write `rec` to `path` in the recording format, replacing any file there (a `VehicleRecording` as
    version 3).

    The recording is first checked exactly as `read_recording` checks a file (an `InputError` naming
    `path` and the object if it is not valid; nothing is written then).  The file is written to a
    temporary file in the same directory and moved into place with `os.replace`, so `path` is either
    the old file or the complete new one.  Members are named 000, 001, ... in list order; datasets keep
    their dtype (float32 or float64) and are gzip-compressed (level 4, shuffle).  Root attributes in
    `rec.attrs` (optional and unknown ones) are written too; the required ones come from the fields.
    """
    dest = Path(path)
    if isinstance(rec, VehicleRecording):
        from hiscli.io.vehicle_recording import check_vehicle_recording, write_open_vehicle_file

        check_vehicle_recording(rec, str(path))
        write = write_open_vehicle_file
    else:
        check_recording(rec, str(path))
        write = _write_open_file
    tmp = dest.with_name(f".{dest.name}.{uuid.uuid4().hex[:12]}.tmp")
    try:
        with h5py.File(tmp, "x") as f:  # "x": never clobber anything
            write(f, rec)
        _fsync(tmp)
        os.replace(tmp, dest)
    except OSError as exc:
        raise InputError(str(path), f"cannot write ({first_line(exc)})") from None
    finally:
        if tmp.exists():
            tmp.unlink()


# ---------------------------------------------------------------------------------------------------------
# Reading


def _read_open_file(f: h5py.File, src: str, max_bytes: int) -> Recording | VehicleRecording:
    if _stored_version(f) == FORMAT_VERSION_3:
        from hiscli.io.vehicle_recording import read_open_vehicle_file

        return read_open_vehicle_file(f, src, max_bytes)
    root, extras, units, factors = _read_root(f, src)
    kind, fs = root["kind"], root["sample_rate_Hz"]
    members = _member_metadata(f, src, root, max_bytes)
    events, steps, runs = [], [], []
    for name, where, ds, attrs in members:
        data = _load_samples(ds, factors, root["channels"], fs, where)
        if kind == "free-decay":
            events.append(Event(data, attrs["impulse_side"], attrs["impulse_time_s"], name=name))
        elif kind == "stepped-sine":
            steps.append(Step(data, attrs["frequency_Hz"], attrs["amplitude_m"], name=name))
        else:
            runs.append(Run(data, attrs["excitation"], attrs["band_Hz"], attrs["amplitude_m"], name=name))

    return Recording(
        kind=kind,
        arrangement=root["arrangement"],
        dampers_installed=root["dampers_installed"],
        mass_config=root["mass_config"],
        mean_pressure_Pa=root["mean_pressure_Pa"],
        sample_rate_Hz=fs,
        channels=root["channels"],
        sprung_sensor_offset_m=root["sprung_sensor_offset_m"],
        events=events,
        steps=steps,
        attrs=extras,
        source=src,
        runs=runs,
        channel_units=units,
    )


def _stored_version(f: h5py.File) -> object:
    """The root attribute format_version as stored (None if absent or unreadable); checked later."""
    try:
        v = f.attrs.get("format_version")
    except (OSError, TypeError, ValueError):
        return None
    v = v.reshape(-1)[0] if isinstance(v, np.ndarray) and v.size == 1 else v
    return int(v) if isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)) else None


def _read_root(f: h5py.File, src: str) -> tuple[dict, dict, list[str] | None, list[float] | None]:
    """The checked root attributes, the optional and unknown ones, and (version 2) the channel units with
    each channel's factor to SI."""
    raw = {}
    for name in REQUIRED_ATTRS:
        if name not in f.attrs:
            hint = " (not a his-recording file?)" if name == "format" else ""
            raise InputError(src, f"root attribute {name} is missing{hint}")
        raw[name] = _get_attr(f, name, src, "root attribute")
        if name == "format_version":  # a file of another version lacks this one's attributes: say so first
            check_format_version(raw, src)
    root = check_root(raw, src)
    v2 = root["format_version"] == FORMAT_VERSION_2
    extras = _extra_attrs(f, src, v2)
    units, factors = None, None
    if v2:
        stored = _get_attr(f, "channel_units", src, "root attribute") if "channel_units" in f.attrs else None
        units, factors = check_units(stored, root["channels"], src)
    return root, extras, units, factors


def _member_metadata(f: h5py.File, src: str, root: dict, max_bytes: int, member_attrs: dict = MEMBER_ATTRS,
                     check=None) -> list[tuple]:
    """Pass 1: structure, attributes and sizes from metadata only; no samples are read.  Each member as
    (name, where, dataset, checked attributes).  `member_attrs` (per kind) and `check(kind, attrs, n, fs,
    where)` are version 3's for a vehicle recording; by default versions 1 and 2's."""
    check = check or check_member
    kind, fs = root["kind"], root["sample_rate_Hz"]
    gname = GROUP[kind]
    gwhere = f"{src}:/{gname}"
    if gname not in f:
        raise InputError(gwhere, f"group is missing (a {kind} file keeps its data there)")
    group = _get_object(f, gname, gwhere)
    if not isinstance(group, h5py.Group):
        raise InputError(gwhere, "is not a group")
    members = []
    total = 0
    for name in _member_names(list(group.keys()), gwhere):
        where = f"{gwhere}/{name}"
        obj = _get_object(group, name, where)
        if not isinstance(obj, h5py.Group):
            raise InputError(where, "is not a group")
        if "acceleration" not in obj:
            raise InputError(where, "dataset acceleration is missing")
        ds = _get_object(obj, "acceleration", where)
        if not isinstance(ds, h5py.Dataset):
            raise InputError(where, "acceleration is not a dataset")
        check_array_meta(ds.shape, ds.dtype, len(root["channels"]), where)
        n = ds.shape[0]
        total += n * ds.shape[1] * ds.dtype.itemsize
        if total > max_bytes:
            raise InputError(
                where,
                f"dataset acceleration {ds.shape} of {ds.dtype} brings the file to {total} bytes, "
                f"more than the limit of {max_bytes} bytes",
            )
        attrs = {k: _get_attr(obj, k, where, "attribute") for k in member_attrs[kind] if k in obj.attrs}
        members.append((name, where, ds, check(kind, attrs, n, fs, where)))
    return members


def _load_samples(ds: h5py.Dataset, factors: list[float] | None, channels: list[str], fs: float,
                  where: str) -> np.ndarray:
    """Pass 2: a member's samples in native byte order, known channels converted to SI (version 2),
    checked finite."""
    try:
        data = ds[()]
    except (OSError, ValueError, TypeError) as exc:
        raise InputError(where, f"cannot read dataset acceleration ({first_line(exc)})") from None
    data = data.astype(data.dtype.newbyteorder("="), copy=False)  # native byte order
    if factors is not None:
        for j, k in enumerate(factors):
            if k != 1.0:
                data[:, j] *= k
    check_finite(data, channels, fs, where)
    return data


def _get_object(group: h5py.Group, name: str, where: str) -> Any:
    """`group[name]`, refusing a link that leads nowhere (a soft or external link can dangle)."""
    try:
        return group[name]
    except (KeyError, OSError) as exc:
        raise InputError(where, f"{name} cannot be opened, a broken link? ({first_line(exc)})") from None


def _get_attr(obj: h5py.HLObject, name: str, where: str, label: str) -> Any:
    try:
        return obj.attrs[name]
    except (OSError, TypeError, ValueError, KeyError) as exc:
        raise InputError(where, f"{label} {name} cannot be read ({first_line(exc)})") from None


def _extra_attrs(f: h5py.File, src: str, v2: bool = False, skip: tuple = REQUIRED_ATTRS) -> dict:
    """Optional root attributes (type-checked) and unknown ones (kept as read, unreadable ones skipped);
    the attributes in `skip` (the required ones) and, with `v2`, `V2_ATTRS` are left out."""
    out: dict = {}
    for name in f.attrs:
        if name in skip or (v2 and name in V2_ATTRS):
            continue
        if name in OPTIONAL_STR_ATTRS or name in OPTIONAL_BOOL_ATTRS or name in OPTIONAL_STR_LIST_ATTRS:
            out[name] = _get_attr(f, name, src, "root attribute")
            continue
        try:
            out[name] = plain(f.attrs[name])
        except (OSError, TypeError, ValueError):
            continue  # an unknown attribute of a type h5py cannot read: ignored, as the spec allows
    check_optional(out, src)
    return out


def _member_names(names: list[str], gwhere: str) -> list[str]:
    """Members in numeric order; each name must be a decimal number, and no number may repeat."""
    if not names:
        raise InputError(gwhere, "group has no members")
    seen: dict[int, str] = {}
    for name in names:
        if not (name.isascii() and name.isdigit()):
            raise InputError(f"{gwhere}/{name}", "member name is not a number (expected 000, 001, ...)")
        if int(name) in seen:
            raise InputError(gwhere, f"members {seen[int(name)]!r} and {name!r} have the same number")
        seen[int(name)] = name
    return [seen[k] for k in sorted(seen)]


# ---------------------------------------------------------------------------------------------------------
# Writing


def _write_open_file(f: h5py.File, rec: Recording) -> None:
    version = version_of(rec)
    for name, value in rec.attrs.items():
        if name in OPTIONAL_STR_LIST_ATTRS:
            if value:  # an empty list is no attribute
                f.attrs.create(name, data=[str(v) for v in value], dtype=h5py.string_dtype())
        elif name not in REQUIRED_ATTRS and value is not None and not (version == 2 and name in V2_ATTRS):
            f.attrs[name] = value
    f.attrs["format"] = FORMAT
    f.attrs["format_version"] = np.int64(version)
    f.attrs["kind"] = rec.kind
    f.attrs["arrangement"] = rec.arrangement
    f.attrs["dampers_installed"] = np.bool_(rec.dampers_installed)
    f.attrs["mass_config"] = np.int64(rec.mass_config)
    f.attrs["mean_pressure_Pa"] = np.float64(rec.mean_pressure_Pa)
    f.attrs["sample_rate_Hz"] = np.float64(rec.sample_rate_Hz)
    f.attrs.create("channels", data=[str(c) for c in rec.channels], dtype=h5py.string_dtype())
    f.attrs["sprung_sensor_offset_m"] = np.float64(rec.sprung_sensor_offset_m)
    if version == FORMAT_VERSION_2:
        units = rec.channel_units
        if units is None:
            units = [default_unit(c) for c in rec.channels]
        f.attrs.create("channel_units", data=[str(u) for u in units], dtype=h5py.string_dtype())

    group = f.create_group(GROUP[rec.kind])
    for i, m in enumerate(rec.members):
        g = group.create_group(f"{i:03d}")
        g.create_dataset(
            "acceleration",
            data=np.asarray(m.acceleration),
            compression="gzip",
            compression_opts=COMPRESSION_LEVEL,
            shuffle=True,
        )
        if isinstance(m, Event):
            g.attrs["impulse_side"] = m.impulse_side
            if m.impulse_time_s is not None:
                g.attrs["impulse_time_s"] = np.float64(m.impulse_time_s)
        elif isinstance(m, Run):
            g.attrs["excitation"] = m.excitation
            g.attrs["band_Hz"] = np.asarray(m.band_hz, dtype=np.float64)
            g.attrs["amplitude_m"] = np.float64(m.amplitude_m)
        else:
            g.attrs["frequency_Hz"] = np.float64(m.frequency_hz)
            g.attrs["amplitude_m"] = np.float64(m.amplitude_m)


def _fsync(path: Path) -> None:
    """Push a closed file's data to disk before it is renamed into place."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)

