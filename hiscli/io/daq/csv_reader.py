"""CSV (and .txt) exports, read with pandas.

The first row holds the channel names (their header cells; a trailing `[unit]` or `(unit)` is shown as
the unit).  The separator (comma, semicolon or tab) is taken from the header row.  The time base is the
map's `source.time_column` (seconds) or else its `source.sample_rate`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from hiscli.errors import InputError
from hiscli.io.daq.base import Source, SourceChannel, SourceOptions, as_float, header_unit, time_base


def _separator(path: Path) -> str:
    with open(path, encoding="utf-8", errors="replace") as fh:
        head = fh.readline()
    counts = {sep: head.count(sep) for sep in (",", ";", "\t")}
    sep = max(counts, key=counts.get)
    return sep if counts[sep] else ","


def read(path: Path, opts: SourceOptions) -> Source:
    try:
        df = pd.read_csv(path, sep=_separator(path), engine="c", skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise InputError(str(path), "is empty") from None
    except (pd.errors.ParserError, UnicodeDecodeError, ValueError) as exc:
        raise InputError(str(path), f"cannot read as CSV ({str(exc).splitlines()[0][:120]})") from None
    if len(df) == 0:
        raise InputError(str(path), "is empty (a header but no data rows)")
    df.columns = [str(c).strip() for c in df.columns]
    if len(set(df.columns)) != len(df.columns):
        raise InputError(str(path), "two columns have the same header")
    rate, t0, gaps = opts.sample_rate_hz, 0.0, []
    if opts.time_column is not None:
        if opts.time_column not in df.columns:
            raise InputError(f"{path}: source.time_column", f"{opts.time_column!r} is not a column "
                                                            f"(columns: {', '.join(df.columns[:12])})")
        t = as_float(df[opts.time_column], f"{path}: {opts.time_column}")
        rate, t0, gaps = time_base(t, f"{path}: {opts.time_column}")
    chans = {}
    for col in df.columns:
        if col == opts.time_column:
            continue
        _, unit = header_unit(col)
        vals = as_float(df[col], f"{path}: {col}")
        chans[col] = SourceChannel(col, np.ascontiguousarray(vals), unit, rate, t0, gaps)
    return Source(str(path), "csv", chans)
