"""Reading and writing recording format version 3 (vehicles on a post rig; names and checks in
`io/vehicle_format.py`).  Reached through `hiscli.io.read_recording` and `write_recording`, which dispatch on
the stored `format_version` (reading) or on the type `VehicleRecording` (writing), so that every file, of any
version, goes through one entry point with one set of messages.

Layout::

    /                     root: format, format_version = 3, kind, vehicle, stations, dampers_installed,
                          mean_pressure_Pa or circuit_pressures_Pa, sample_rate_Hz, channels [, channel_units]
    /events/000, ...      dataset acceleration; impulse_station [, impulse_time_s]
    /steps/000, ...       dataset acceleration; frequency_Hz, amplitude_m, drive_pattern (JSON string)
    /runs/000, ...        dataset acceleration; excitation, band_Hz, amplitude_m, drive_pattern
"""

from __future__ import annotations

import h5py
import numpy as np

from hiscli.errors import InputError
from hiscli.io.recording import (
    _extra_attrs,
    _get_attr,
    _load_samples,
    _member_metadata,
)
from hiscli.io.recording_format import (
    COMPRESSION_LEVEL,
    FORMAT,
    GROUP,
    OPTIONAL_STR_LIST_ATTRS,
    check_array_meta,
    check_finite,
    check_optional,
    check_units,
)
from hiscli.io.vehicle_format import (
    FORMAT_VERSION_3,
    MEMBER_ATTRS_V3,
    PRESSURE_ATTRS,
    REQUIRED_ATTRS_V3,
    V3_ATTRS,
    VehicleEvent,
    VehicleRecording,
    VehicleRun,
    VehicleStep,
    channel_dimension,
    check_member_v3,
    check_root_v3,
    default_unit_v3,
    pattern_json,
)


def read_open_vehicle_file(f: h5py.File, src: str, max_bytes: int) -> VehicleRecording:
    """A version-3 file already open (read-only), checked as the spec says; samples in SI."""
    raw = {}
    for name in REQUIRED_ATTRS_V3:
        if name not in f.attrs:
            raise InputError(src, f"root attribute {name} is missing (format_version 3: a vehicle recording)")
        raw[name] = _get_attr(f, name, src, "root attribute")
    for name in PRESSURE_ATTRS:
        if name in f.attrs:
            raw[name] = _get_attr(f, name, src, "root attribute")
    root = check_root_v3(raw, src)
    extras = _extra_attrs(f, src, skip=(*REQUIRED_ATTRS_V3, *V3_ATTRS))
    stored = _get_attr(f, "channel_units", src, "root attribute") if "channel_units" in f.attrs else None
    units, factors = check_units(stored, root["channels"], src, channel_dimension)
    stations, channels = root["stations"], root["channels"]

    def check(kind, attrs, n, fs, where):
        return check_member_v3(kind, attrs, n, fs, stations, channels, where)

    kind, fs = root["kind"], root["sample_rate_Hz"]
    members = _member_metadata(f, src, root, max_bytes, MEMBER_ATTRS_V3, check)
    rec = VehicleRecording(kind=kind, vehicle=root["vehicle"], stations=stations,
                           dampers_installed=root["dampers_installed"], sample_rate_Hz=fs, channels=channels,
                           mean_pressure_Pa=root["mean_pressure_Pa"],
                           circuit_pressures_Pa=root["circuit_pressures_Pa"], attrs=extras, source=src,
                           channel_units=units)
    for name, where, ds, a in members:
        data = _load_samples(ds, factors, channels, fs, where)
        if kind == "free-decay":
            rec.events.append(VehicleEvent(data, a["impulse_station"], a["impulse_time_s"], name=name))
        elif kind == "stepped-sine":
            rec.steps.append(VehicleStep(data, a["frequency_Hz"], a["amplitude_m"], a["drive_pattern"],
                                         name=name))
        else:
            rec.runs.append(VehicleRun(data, a["excitation"], a["band_Hz"], a["amplitude_m"],
                                       a["drive_pattern"], name=name))
    return rec


def _member_attrs(m) -> dict:
    """A member's attributes as the file names them."""
    if isinstance(m, VehicleEvent):
        return {"impulse_station": m.impulse_station, "impulse_time_s": m.impulse_time_s}
    out = {"amplitude_m": m.amplitude_m, "drive_pattern": dict(m.drive_pattern)}
    if isinstance(m, VehicleRun):
        return out | {"excitation": m.excitation, "band_Hz": np.asarray(m.band_hz, dtype=float)}
    return out | {"frequency_Hz": m.frequency_hz}


def check_vehicle_recording(rec: VehicleRecording, where: str) -> None:
    """Check an in-memory vehicle recording as the reader checks a file (before writing)."""
    raw = {"format": FORMAT, "format_version": FORMAT_VERSION_3, "kind": rec.kind, "vehicle": rec.vehicle,
           "stations": list(rec.stations), "dampers_installed": rec.dampers_installed,
           "sample_rate_Hz": rec.sample_rate_Hz, "channels": list(rec.channels),
           "mean_pressure_Pa": rec.mean_pressure_Pa, "circuit_pressures_Pa": rec.circuit_pressures_Pa}
    root = check_root_v3(raw, where)
    check_optional(dict(rec.attrs), where)
    check_units(rec.channel_units, root["channels"], where, channel_dimension)
    kind, fs, gname = root["kind"], root["sample_rate_Hz"], GROUP[root["kind"]]
    if not rec.members:
        raise InputError(f"{where}:/{gname}", f"group has no members (a {kind} recording needs {gname})")
    expected = {"free-decay": VehicleEvent, "stepped-sine": VehicleStep, "broadband": VehicleRun}[kind]
    for i, m in enumerate(rec.members):
        mwhere = f"{where}:/{gname}/{i:03d}"
        if not isinstance(m, expected):
            raise InputError(mwhere, f"is a {type(m).__name__}; a {kind} recording holds "
                                     f"{expected.__name__}s")
        data = np.asarray(m.acceleration)
        check_array_meta(data.shape, data.dtype, len(root["channels"]), mwhere)
        check_member_v3(kind, _member_attrs(m), data.shape[0], fs, root["stations"], root["channels"], mwhere)
        check_finite(data, root["channels"], fs, mwhere)


def write_open_vehicle_file(f: h5py.File, rec: VehicleRecording) -> None:
    """Write a checked `VehicleRecording` into an empty, open file."""
    for name, value in rec.attrs.items():
        if name in OPTIONAL_STR_LIST_ATTRS:
            if value:
                f.attrs.create(name, data=[str(v) for v in value], dtype=h5py.string_dtype())
        elif name not in REQUIRED_ATTRS_V3 and name not in V3_ATTRS and value is not None:
            f.attrs[name] = value
    f.attrs["format"] = FORMAT
    f.attrs["format_version"] = np.int64(FORMAT_VERSION_3)
    f.attrs["kind"] = rec.kind
    f.attrs["vehicle"] = rec.vehicle
    f.attrs.create("stations", data=[str(s) for s in rec.stations], dtype=h5py.string_dtype())
    f.attrs["dampers_installed"] = np.bool_(rec.dampers_installed)
    if rec.circuit_pressures_Pa is not None:
        f.attrs["circuit_pressures_Pa"] = np.asarray(rec.circuit_pressures_Pa, dtype=np.float64)
    else:
        f.attrs["mean_pressure_Pa"] = np.float64(rec.mean_pressure_Pa)
    f.attrs["sample_rate_Hz"] = np.float64(rec.sample_rate_Hz)
    f.attrs.create("channels", data=[str(c) for c in rec.channels], dtype=h5py.string_dtype())
    units = rec.channel_units or [default_unit_v3(c) for c in rec.channels]
    f.attrs.create("channel_units", data=[str(u) for u in units], dtype=h5py.string_dtype())
    group = f.create_group(GROUP[rec.kind])
    for i, m in enumerate(rec.members):
        g = group.create_group(f"{i:03d}")
        g.create_dataset("acceleration", data=np.asarray(m.acceleration), compression="gzip",
                         compression_opts=COMPRESSION_LEVEL, shuffle=True)
        if isinstance(m, VehicleEvent):
            g.attrs["impulse_station"] = m.impulse_station
            if m.impulse_time_s is not None:
                g.attrs["impulse_time_s"] = np.float64(m.impulse_time_s)
            continue
        g.attrs["amplitude_m"] = np.float64(m.amplitude_m)
        g.attrs["drive_pattern"] = pattern_json(m.drive_pattern)
        if isinstance(m, VehicleRun):
            g.attrs["excitation"] = m.excitation
            g.attrs["band_Hz"] = np.asarray(m.band_hz, dtype=np.float64)
        else:
            g.attrs["frequency_Hz"] = np.float64(m.frequency_hz)
