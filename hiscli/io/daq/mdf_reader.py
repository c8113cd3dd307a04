"""ASAM MDF 3/4 files (vehicle loggers), read with asammdf.

A channel is named by its signal name, and by `group/name` (its channel group's index; `group/index/name`
where one group holds the name twice): a signal name held twice is refused when the map uses it, and its
long name names each.  Its time
base is its group's master channel (time stamps; the rate is the median step), so groups may differ in
rate.  The importer refuses mixed rates unless the map asks for resampling.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hiscli.errors import InputError
from hiscli.io.daq.base import Source, SourceChannel, SourceOptions, time_base

MASTER_NAMES = {"t", "time", "timestamps"}


def _places(mdf) -> list[tuple[str, int, int]]:
    """(signal name, group, index) of every channel but the groups' time channels."""
    out = []
    for name, places in mdf.channels_db.items():
        if name.lower() in MASTER_NAMES:
            continue
        for group, index in places:
            if mdf.masters_db.get(group) != index:
                out.append((name, group, index))
    return sorted(out, key=lambda p: (p[1], p[2]))


def read(path: Path, opts: SourceOptions) -> Source:
    from asammdf import MDF

    try:
        mdf = MDF(str(path))
    except Exception as exc:  # asammdf raises many types on a broken file
        raise InputError(str(path), f"cannot read as MDF ({type(exc).__name__}: {str(exc)[:100]})") from None
    src = Source(str(path), "mdf", {})
    try:
        places = _places(mdf)
        from collections import Counter

        per_name = Counter(p[0] for p in places)
        per_group = Counter(p[:2] for p in places)
        for name, group, index in places:
            sig = mdf.get(name, group=group, index=index)
            vals = np.asarray(sig.samples)
            if vals.dtype.kind not in "fiub" or vals.ndim != 1:
                continue  # text, arrays and structures are not channels to import
            long = f"{group}/{name}" if per_group[name, group] == 1 else f"{group}/{index}/{name}"
            key = long if per_name[name] > 1 else name
            rate, t0, gaps, note = None, 0.0, [], None
            if len(sig.timestamps) > 1:
                rate, t0, gaps, note = time_base(sig.timestamps, f"{path}: {key} (time)")
            src.channels[key] = SourceChannel(key, vals.astype(float), str(sig.unit or ""), rate, t0, gaps)
            src.add_alias(name, key)
            src.add_alias(long, key)
            if note:
                src.warnings.append((key, None, note))
    finally:
        mdf.close()
    return src
