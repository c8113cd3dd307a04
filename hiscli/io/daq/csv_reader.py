"""CSV (and .txt) exports, read with pandas.

The header row holds the channel names (their header cells; a trailing `[unit]` or `(unit)` is the
unit the file states, and the name without it also names the channel).  The dialect comes from the
map's `source` section: `delimiter` (else sniffed among tab, ";" and ",": the one that splits the header
row and the data rows into the same number of fields), `decimal`, `encoding`, `skip_rows` (a preamble
before the header row).  The time base is `source.time_column`, in `source.time_unit` or else the unit
in its header's brackets or else seconds; or else `source.sample_rate`.
"""

from __future__ import annotations

import codecs
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from hiscli.errors import InputError
from hiscli.io.daq.base import Source, SourceChannel, SourceOptions, as_float, header_unit, time_base

HEAD_BYTES = 1 << 16  # the dialect is sniffed from the file's first 64 kB
DELIMITERS = ("\t", ";", ",")  # in this order where two split the rows alike


@dataclass
class Dialect:
    delimiter: str
    header_row: int  # lines before the header row (a preamble)
    encoding: str
    found_row: int  # where the header row seems to be (for messages)


def _encoding(path: Path, name: str) -> str:
    try:
        codecs.lookup(name)
    except LookupError:
        raise InputError(f"{path}: source.encoding", f"unknown encoding {name!r} (e.g. utf-8, latin-1, "
                                                     "cp1252)") from None
    if codecs.lookup(name).name == "utf-8":
        with open(path, "rb") as fh:
            if fh.read(3) == codecs.BOM_UTF8:
                return "utf-8-sig"
    return name


def head_lines(path: Path, encoding: str) -> list[str]:
    """The file's first lines (whole lines of its first HEAD_BYTES), undecodable bytes replaced."""
    with open(path, "rb") as fh:
        raw = fh.read(HEAD_BYTES)
        more = bool(fh.read(1))
    lines = raw.decode(encoding, errors="replace").splitlines()
    return lines[:-1] if more and len(lines) > 1 else lines


def sniff(lines: list[str], delimiter: str | None, decimal: str, skip_rows: int | None) -> tuple[str, int]:
    """(delimiter, index of the header row): the header row is `skip_rows`, or else the first row
    holding as many delimiters as every one of the last data rows of the head."""
    first = skip_rows or 0
    rows = [i for i, ln in enumerate(lines) if ln.strip() and i >= first]
    data = [lines[i] for i in rows[1:][-20:]]
    cands = [delimiter] if delimiter else [d for d in DELIMITERS if d != decimal]
    best = None
    for d in cands:
        counts = {ln.count(d) for ln in data}
        if len(counts) != 1 or not (n := counts.pop()):
            continue
        h = next((i for i in rows if lines[i].count(d) == n), first)
        if best is None or h < best[1]:
            best = (d, h)
    if best is not None:
        return best[0], (best[1] if skip_rows is None else skip_rows)
    head = lines[rows[0]] if rows else ""
    d = delimiter or max(cands, key=head.count)
    return (d if head.count(d) or delimiter else ","), first


def dialect(path: Path, opts: SourceOptions) -> Dialect:
    """The dialect the map gives, the rest sniffed; a preamble the map does not skip is an error."""
    enc = _encoding(path, opts.encoding)
    lines = head_lines(path, enc)
    d, h = sniff(lines, opts.delimiter, opts.decimal, opts.skip_rows)
    found = sniff(lines, d, opts.decimal, None)[1]
    if opts.skip_rows is None and any(ln.strip() for ln in lines[:h]):
        n = lines[h].count(d) + 1
        raise InputError(str(path), f"the first {h} line(s) are a preamble (line {h + 1} is the first "
                                    f"with the {n} fields of the data rows): set source.skip_rows: {h} "
                                    "in the map")
    return Dialect(d, h, enc, found)


def _decode_error(path: Path, enc: str) -> InputError:
    raw = path.read_bytes()
    try:
        raw.decode(enc)
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        return InputError(str(path), f"byte 0x{raw[exc.start]:02x} at offset {exc.start} (line {line}) "
                                     f"is not {enc} text: set source.encoding in the map (e.g. latin-1 "
                                     "or cp1252)")
    return InputError(str(path), f"cannot read as {enc} text: set source.encoding in the map")


def read_frame(path: Path, opts: SourceOptions) -> pd.DataFrame:
    dia = dialect(path, opts)
    try:
        df = pd.read_csv(path, sep=dia.delimiter, decimal=opts.decimal, encoding=dia.encoding,
                         skiprows=dia.header_row, engine="c", skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise InputError(str(path), "is empty") from None
    except UnicodeDecodeError:
        raise _decode_error(path, dia.encoding) from None
    except (pd.errors.ParserError, ValueError) as exc:
        import re

        n = dia.found_row if dia.found_row != dia.header_row else "(its lines)"
        why = str(exc).splitlines()[0][:120]
        if m := re.search(r"Expected (\d+) fields in line (\d+), saw (\d+)", why):
            why = (f"line {m[2]} has {m[3]} fields, the header row (line "
                   f"{dia.header_row + 1}) {m[1]}")
        raise InputError(str(path), f"cannot read as CSV ({why}); a preamble before the header row? set "
                                    f"source.skip_rows: {n}") from None
    df.columns = [str(c).strip() for c in df.columns]
    empty = [c for c in df.columns if c.startswith("Unnamed:") and df[c].isna().all()]
    return df.drop(columns=empty)  # a trailing delimiter on every row


def time_factor(unit: str, where: str) -> float:
    """Seconds per `unit` of the time column (`time_unit`, or its header's [unit], or s)."""
    from hiscli.units import parse_quantity

    try:
        return parse_quantity(f"1 {unit}", "time")
    except ValueError as exc:
        raise InputError(where, f"time unit {unit!r}: {exc} (set source.time_unit: s or ms)") from None


def _not_a_column(path: Path, opts: SourceOptions, columns) -> InputError:
    where = f"{path}: source.time_column"
    lines = head_lines(path, _encoding(path, opts.encoding))
    at = next((i for i, ln in enumerate(lines) if opts.time_column in ln), None)
    read_at = opts.skip_rows or 0  # the header row read (a preamble is found before this is called)
    hint = f"; it is on line {at + 1}: set source.skip_rows: {at}" if at not in (None, read_at) else ""
    cols = ", ".join(columns[:12])
    return InputError(where, f"{opts.time_column!r} is not a column (columns: {cols}){hint}")


def read(path: Path, opts: SourceOptions) -> Source:
    df = read_frame(path, opts)
    if len(df) == 0:
        raise InputError(str(path), "is empty (a header but no data rows)")
    if len(set(df.columns)) != len(df.columns):
        raise InputError(str(path), "two columns have the same header")
    rate, t0, gaps, note = opts.sample_rate_hz, 0.0, [], None
    tcol = opts.time_column
    if tcol is not None:
        if tcol not in df.columns:  # named without its [unit], as channels may be
            bare = [c for c in df.columns if header_unit(c)[1] and _bare(c) == tcol]
            if len(bare) != 1:
                raise _not_a_column(path, opts, list(df.columns))
            tcol = bare[0]
        where = f"{path}: {tcol}"
        unit = opts.time_unit or header_unit(tcol)[1] or "s"
        t = as_float(df[tcol], where) * time_factor(unit, f"{path}: source.time_unit")
        rate, t0, gaps, note = time_base(t, where)
    src = Source(str(path), "csv", {})
    if tcol is not None:
        src.time_column = (tcol, unit, len(df))
    if note:
        src.warnings.append((tcol, None, note))
    for col in df.columns:
        if col == tcol:
            continue
        label, unit = header_unit(col)
        vals = as_float(df[col], f"{path}: {col}")
        src.channels[col] = SourceChannel(col, np.ascontiguousarray(vals), unit, rate, t0, gaps)
        if unit:
            src.add_alias(_bare(col), col)
    return src


def _bare(label: str) -> str:
    """'AI0 body L [g]' -> 'AI0 body L' (the label without its trailing [unit] or (unit))."""
    s, unit = label.strip(), header_unit(label)[1]
    return s[: s.rindex(unit) - 1].strip() if unit else s


TIME_WORDS = ("time", "zeit", "temps", "tiempo", "tempo", "t")


def guess_options(path: Path) -> SourceOptions:
    """The dialect and time column of a CSV as far as its text tells (for `--list` and `--init`):
    encoding utf-8 or else latin-1, the delimiter and preamble sniffed, a decimal comma where the data
    cells have one, the first column named like a time."""
    import re

    try:
        path.read_bytes().decode("utf-8")
        enc = "utf-8"
    except UnicodeDecodeError:
        enc = "latin-1"
    lines = head_lines(path, _encoding(path, enc))
    d, h = sniff(lines, None, ".", None)
    cells = [c.strip().strip('"') for ln in lines[h + 1:h + 21] for c in ln.split(d)]
    comma = d != "," and any(re.fullmatch(r"[-+]?\d*,\d+([eE][-+]?\d+)?", c) for c in cells)
    if comma:
        d, h = sniff(lines, None, ",", None)
    header = [c.strip().strip('"') for c in lines[h].split(d)] if h < len(lines) else []
    words = [re.split(r"[\s\[(_/]", c.lower(), maxsplit=1)[0] for c in header]
    tcol = next((c for c, w in zip(header, words, strict=True) if w in TIME_WORDS), None)
    return SourceOptions(format="csv", time_column=tcol, delimiter=d, decimal="," if comma else ".",
                         encoding=enc, skip_rows=h)
