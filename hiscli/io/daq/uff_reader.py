"""UFF/UNV universal files, dataset 58 (time histories, function type 1), read with pyuff.

A channel is named by its `id1` text (with its record number where two records share it), and also by
its `node:direction` such as `11:+3`; a name two records share is refused when the map uses it.  The
rate is 1/abscissa spacing (`abscissa_inc`; uneven abscissae: the median step), the start
`abscissa_min`, the unit the ordinate's label.  A record holding fewer points than its header declares
(`num_pts`) is a warning: a truncated file.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np

from hiscli.errors import InputError
from hiscli.io.daq.base import Source, SourceChannel, SourceOptions, time_base


def node_dir(ds: dict) -> str:
    d = int(ds.get("rsp_dir", 0))
    return f"{int(ds.get('rsp_node', 0))}:{'+' if d >= 0 else '-'}{abs(d)}"


def _time(ds: dict, opts: SourceOptions, where: str) -> tuple[float | None, float, str | None]:
    """(rate, t0, non-uniformity) of one record."""
    t0 = float(ds.get("abscissa_min", 0.0) or 0.0)
    inc = float(ds.get("abscissa_inc") or 0.0)
    x = np.asarray(ds.get("x", []), dtype=float)
    if (int(ds.get("abscissa_spacing", 1)) == 0 or not inc > 0) and x.size > 1:
        rate, t0, _, note = time_base(x, where)
        return rate, t0, note
    return (1.0 / inc if inc > 0 else opts.sample_rate_hz), t0, None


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
    bases = [str(ds.get("id1", "")).strip() or node_dir(ds) for ds in series]
    count = Counter(bases)
    src = Source(str(path), "uff", {})
    for k, (ds, base) in enumerate(zip(series, bases, strict=True)):
        name = base if count[base] == 1 else f"{base} (record {k + 1})"
        rate, t0, note = _time(ds, opts, f"{path}: {name} (abscissa)")
        vals = np.real(np.asarray(ds["data"])).astype(float)
        unit = str(ds.get("ordinate_axis_units_lab", "") or "").strip()
        src.channels[name] = SourceChannel(name, vals, "" if unit == "NONE" else unit, rate, t0)
        src.add_alias(base, name)
        src.add_alias(node_dir(ds), name)
        if note:
            src.warnings.append((name, None, note))
        declared = int(ds.get("num_pts") or 0)
        if declared > vals.size:
            src.warnings.append((name, t0 + vals.size / rate if rate else None,
                                 f"the record's header declares {declared} points but it holds {vals.size}"
                                 " (a truncated file?)"))
    return src
