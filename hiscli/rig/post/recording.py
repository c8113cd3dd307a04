"""The post rig's recordings as HDF5 files of format version 3 (`specs/recording-format.md`, "Version 3"), and
the named drive patterns of `his simulate --drive`.

A minimum writer, here until the io layer's version-3 writer exists: root attributes `format`,
`format_version` 3, `kind`, `vehicle`, `stations`, `mean_pressure_Pa` (every circuit alike) or
`circuit_pressures_Pa`, `sample_rate_Hz`, `channels`, `channel_units`, `dampers_installed` and the optional
ones; members `/events/NNN` (attribute `impulse_station`, `impulse_time_s`) or `/steps/NNN`
(`frequency_Hz`, `amplitude_m`, `drive_pattern` as a JSON string), each holding the dataset `acceleration`.
The file is written to a temporary name beside the target and moved into place: whole or not at all.
"""

from __future__ import annotations

import json
import os
import uuid
from pathlib import Path

import h5py
import numpy as np

from hiscli.errors import InputError
from hiscli.rig.post.experiments import PostRecording

GROUPS = {"free-decay": "events", "stepped-sine": "steps", "broadband": "runs"}
NAMED_PATTERNS = ("bounce", "roll", "pitch", "warp")


def drive_pattern(name: str, stations: dict) -> dict[str, float]:
    """station → gain of a named pattern (bounce all +1, roll left +1 right −1, pitch front +1 rear −1, warp
    the product of the two) or of one station's name; `stations` the config's (x forward, y left)."""
    if name in stations:
        return {name: 1.0}
    if name not in NAMED_PATTERNS:
        raise InputError("--drive", f"unknown drive {name!r} (patterns: {', '.join(NAMED_PATTERNS)}; "
                         f"stations: {', '.join(stations)})")
    side = {s: float(np.sign(st.y)) for s, st in stations.items()}
    end = {s: float(np.sign(st.x)) for s, st in stations.items()}
    gain = {"bounce": dict.fromkeys(stations, 1.0), "roll": side, "pitch": end,
            "warp": {s: side[s] * end[s] for s in stations}}[name]
    out = {s: g for s, g in gain.items() if g != 0}
    if not out or (name in ("pitch", "warp") and len(set(end.values()) - {0.0}) < 2) or (
            name in ("roll", "warp") and len(set(side.values()) - {0.0}) < 2):
        raise InputError("--drive", f"{name}: this vehicle's stations do not span that pattern "
                         "(its stations' positions have no such sides)")
    return out


def write_post_recording(rec: PostRecording, path: str | os.PathLike) -> None:
    """Write `rec` (format version 3) to `path`, replacing any file there, whole or not at all."""
    dest = Path(path)
    tmp = dest.with_name(f".{dest.name}.{uuid.uuid4().hex[:12]}.tmp")
    strs = h5py.string_dtype()
    try:
        with h5py.File(tmp, "x") as f:
            for k, v in rec.attrs.items():
                f.attrs[k] = v
            f.attrs["format"] = "his-recording"
            f.attrs["format_version"] = np.int64(3)
            f.attrs["kind"] = rec.kind
            f.attrs["vehicle"] = rec.vehicle
            f.attrs.create("stations", data=list(rec.stations), dtype=strs)
            p = np.asarray(rec.circuit_pressures_Pa, dtype=float)
            if p.size and np.all(p == p[0]):
                f.attrs["mean_pressure_Pa"] = np.float64(p[0])
            else:
                f.attrs["circuit_pressures_Pa"] = p
            f.attrs["dampers_installed"] = np.bool_(True)
            f.attrs["sample_rate_Hz"] = np.float64(rec.sample_rate_Hz)
            f.attrs.create("channels", data=list(rec.channels), dtype=strs)
            f.attrs.create("channel_units", data=list(rec.channel_units), dtype=strs)
            group = f.create_group(GROUPS[rec.kind])
            for m in rec.members:
                g = group.create_group(m.name)
                g.create_dataset("acceleration", data=np.asarray(m.data), compression="gzip",
                                 compression_opts=4, shuffle=True)
                for k, v in m.attrs.items():
                    g.attrs[k] = json.dumps(v) if isinstance(v, dict) else v
        os.replace(tmp, dest)
    except OSError as exc:
        raise InputError(str(path), f"cannot write ({exc})") from None
    finally:
        if tmp.exists():
            tmp.unlink()
