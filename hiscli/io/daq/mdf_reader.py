"""ASAM MDF 3/4 files (vehicle loggers), read with asammdf.

A channel is named by its signal name; its time base is its group's master channel (time stamps), so
groups may differ in rate.  The importer refuses mixed rates unless the map asks for resampling.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hiscli.errors import InputError
from hiscli.io.daq.base import Source, SourceChannel, SourceOptions, time_base

MASTER_NAMES = {"t", "time", "timestamps"}


def read(path: Path, opts: SourceOptions) -> Source:
    from asammdf import MDF

    try:
        mdf = MDF(str(path))
    except Exception as exc:  # asammdf raises many types on a broken file
        raise InputError(str(path), f"cannot read as MDF ({type(exc).__name__}: {str(exc)[:100]})") from None
    chans = {}
    try:
        for name, places in mdf.channels_db.items():
            if name.lower() in MASTER_NAMES or name in chans:
                continue
            group, index = places[0]
            if mdf.masters_db.get(group) == index:  # the group's time channel
                continue
            sig = mdf.get(name, group=group, index=index)
            vals = np.asarray(sig.samples)
            if vals.dtype.kind not in "fiub" or vals.ndim != 1:
                continue  # text, arrays and structures are not channels to import
            where = f"{path}: {name} (time)"
            if len(sig.timestamps) == 0:
                rate, t0, gaps = None, 0.0, []
            else:
                rate, t0, gaps = time_base(sig.timestamps, where)
            chans[name] = SourceChannel(name, vals.astype(float), str(sig.unit or ""), rate, t0, gaps)
    finally:
        mdf.close()
    return Source(str(path), "mdf", chans)
