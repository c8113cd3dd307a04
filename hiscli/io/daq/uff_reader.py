"""UFF/UNV universal files, dataset 58 (time histories, function type 1), read with pyuff.

A channel is named by its `id1` text, or `node:direction` such as `11:+3`; both names are accepted.
The rate is 1/abscissa spacing (`abscissa_inc`), the start `abscissa_min`, the unit the ordinate's label.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hiscli.errors import InputError
from hiscli.io.daq.base import Source, SourceChannel, SourceOptions


def node_dir(ds: dict) -> str:
    d = int(ds.get("rsp_dir", 0))
    return f"{int(ds.get('rsp_node', 0))}:{'+' if d >= 0 else '-'}{abs(d)}"


def read(path: Path, opts: SourceOptions) -> Source:
    import pyuff

    try:
        sets = pyuff.UFF(str(path)).read_sets()
    except Exception as exc:  # pyuff raises bare Exceptions on a malformed file
        raise InputError(str(path), f"cannot read as UFF ({type(exc).__name__}: {str(exc)[:100]})") from None
    if isinstance(sets, dict):
        sets = [sets]
    series = [s for s in sets if s.get("type") == 58 and int(s.get("func_type", 1)) == 1]
    if not series:
        raise InputError(str(path), "holds no dataset 58 time history (function type 1)")
    chans, aliases = {}, {}
    for ds in series:
        name = str(ds.get("id1", "")).strip() or node_dir(ds)
        if name in chans:
            raise InputError(str(path), f"two time histories are named {name!r}")
        inc = float(ds.get("abscissa_inc") or 0.0)
        if not inc > 0:
            x = np.asarray(ds.get("x", []), dtype=float)
            inc = float(np.median(np.diff(x))) if x.size > 1 else 0.0
        rate = 1.0 / inc if inc > 0 else opts.sample_rate_hz
        vals = np.real(np.asarray(ds["data"])).astype(float)
        unit = str(ds.get("ordinate_axis_units_lab", "") or "").strip()
        chans[name] = SourceChannel(name, vals, unit, rate, float(ds.get("abscissa_min", 0.0) or 0.0))
        aliases[node_dir(ds)] = name
    return Source(str(path), "uff", chans, {k: v for k, v in aliases.items() if k not in chans})
