"""NI TDMS files (LabVIEW), read with npTDMS.

A channel is named `group/channel`, or `channel` when the file has one group (or the map's
`source.group` picks one); the bare `channel` also names it where no other group has one so named.
The rate is 1/`wf_increment`, the start `wf_start_offset`, the unit `unit_string`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hiscli.errors import InputError
from hiscli.io.daq.base import Source, SourceChannel, SourceOptions


def read(path: Path, opts: SourceOptions) -> Source:
    from nptdms import TdmsFile

    try:
        f = TdmsFile.read(path)
    except Exception as exc:  # npTDMS raises ValueError/KeyError/struct.error on a broken file
        raise InputError(str(path), f"cannot read as TDMS ({type(exc).__name__}: {str(exc)[:100]})") from None
    groups = f.groups()
    if opts.group is not None:
        groups = [g for g in groups if g.name == opts.group]
        if not groups:
            raise InputError(f"{path}: source.group", f"no group {opts.group!r} (groups: "
                                                      f"{', '.join(g.name for g in f.groups())})")
    single = len(groups) == 1
    src = Source(str(path), "tdms", {})
    for g in groups:
        for ch in g.channels():
            name = ch.name if single else f"{g.name}/{ch.name}"
            props = ch.properties
            inc = props.get("wf_increment")
            rate = 1.0 / float(inc) if inc else opts.sample_rate_hz
            t0 = float(props.get("wf_start_offset", 0.0) or 0.0)
            vals = np.asarray(ch[:], dtype=float)
            src.channels[name] = SourceChannel(name, vals, str(props.get("unit_string", "") or ""), rate, t0)
            src.add_alias(ch.name, name)
            src.add_alias(f"{g.name}/{ch.name}", name)
    return src
