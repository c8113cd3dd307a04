"""Processed data as CSV (specs/recording-format.md, "Processed data (CSV)").

A file is: optional leading comment lines, a header row, then one data row per line::

    # Table 3 of the source paper: free text, ignored
    # arrangement: anti-oppositional
    # mean_pressure_Pa: 1.0e6
    mass_config,mode,omega_n_rad_s,zeta
    1,bounce,7.85,0.409

Only a comment of the form `# key: value`, with `key` an identifier (`[A-Za-z_][A-Za-z0-9_]*`), gives
metadata; other comment lines are free text.  Values that read as numbers become int or float.  Comment
lines must come before the header.  Columns other than the ones a table defines are allowed and ignored.

Every defect raises `InputError(str(path), what)`, `what` naming the line and column where there is one.
"""

from __future__ import annotations

import csv
import math
import os
import re
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from hiscli.config.setup import ARRANGEMENT_NAMES, OUTPUTS
from hiscli.errors import InputError
from hiscli.output.provenance import META_RE as _META_RE
from hiscli.units import MAX_PRESSURE

MODAL_COLUMNS = ("mass_config", "mode", "omega_n_rad_s", "zeta")
MODAL_OPTIONAL_COLUMNS = ("omega_n_std", "zeta_std")
MODES = ("bounce", "roll")
MAX_MAGNITUDE = 1e4  # |T| (m/m, rad/m) beyond this is no suspension's transmissibility
MAX_FREQUENCY_HZ = 1e4
ZETA_RANGE = (1e-4, 2.0)  # plausible damping ratios of a suspension mode
OMEGA_RANGE = (1e-2, 1e4)  # rad/s: plausible natural frequencies

TRANSMISSIBILITY_COLUMNS = ("frequency_Hz", *OUTPUTS)
TRANSMISSIBILITY_STD = tuple(f"{c}_std" for c in OUTPUTS)  # optional, all or none: σ of each |T|
TRANSMISSIBILITY_META = ("arrangement", "mass_config", "mean_pressure_Pa")  # all required

_KEY_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass
class CSVTable:
    """A validated CSV table: `data` (a DataFrame of its columns), `meta` (its `# key: value` comments,
    numbers parsed) and `source` (the file).

    Modal results (`read_modal_csv`): one row per (mass_config, mode), in file order; columns mass_config
    (int), mode ("bounce" | "roll"), omega_n_rad_s (float, in [0.01, 1e4]), zeta (float, in [1e-4, 2)), and
    omega_n_std, zeta_std (float >= 0, NaN where left empty) when the file has them.

    Transmissibilities (`read_transmissibility_csv`; measured ones are read as
    `hiscli.analysis.frf.FRFData` through `load_frf`): sorted by frequency; columns frequency_Hz (> 0,
    distinct), wheel_right and bounce (dimensionless, >= 0), roll (rad/m, >= 0), and wheel_right_std,
    bounce_std, roll_std (>= 0) when the file has them; `meta` has at least arrangement (str), mass_config
    (int) and mean_pressure_Pa (float).
    """

    data: pd.DataFrame
    meta: dict = field(default_factory=dict)
    source: str = ""


# ---------------------------------------------------------------------------------------------------------
# Public API


def read_modal_csv(path: str | os.PathLike) -> CSVTable:
    """Read and validate a modal-results CSV (columns mass_config, mode, omega_n_rad_s, zeta)."""
    src = str(path)
    header, rows, meta = _read_csv(path)
    _require_columns(header, MODAL_COLUMNS, src)
    _check_meta(meta, src, required=())
    optional = [c for c in MODAL_OPTIONAL_COLUMNS if c in header]
    col = {name: header.index(name) for name in (*MODAL_COLUMNS, *optional)}

    out: dict[str, list] = {name: [] for name in col}
    seen: dict[tuple[int, str], int] = {}
    for line, fields in rows:
        mass = _integer(fields[col["mass_config"]], src, line, "mass_config")
        mode = fields[col["mode"]].strip().lower()
        if mode not in MODES:
            raise InputError(src, f"line {line}, column mode: {mode!r} is not one of {', '.join(MODES)}")
        omega = _number(fields[col["omega_n_rad_s"]], src, line, "omega_n_rad_s")
        if not OMEGA_RANGE[0] <= omega <= OMEGA_RANGE[1]:
            raise InputError(src, f"line {line}, column omega_n_rad_s: {omega:g} is not in "
                             f"[{OMEGA_RANGE[0]:g}, {OMEGA_RANGE[1]:g}] rad/s")
        zeta = _number(fields[col["zeta"]], src, line, "zeta")
        if not ZETA_RANGE[0] <= zeta < ZETA_RANGE[1]:
            raise InputError(src, f"line {line}, column zeta: {zeta:g} is not in "
                             f"[{ZETA_RANGE[0]:g}, {ZETA_RANGE[1]:g})")
        if (mass, mode) in seen:
            raise InputError(
                src, f"line {line}: mass_config {mass}, mode {mode} repeats line {seen[mass, mode]}"
            )
        seen[mass, mode] = line
        out["mass_config"].append(mass)
        out["mode"].append(mode)
        out["omega_n_rad_s"].append(omega)
        out["zeta"].append(zeta)
        for name in optional:
            out[name].append(_std(fields[col[name]], src, line, name))

    data = pd.DataFrame(out)
    try:
        data["mass_config"] = data["mass_config"].astype("int64")
    except OverflowError:
        raise InputError(src, "column mass_config holds a number too large for a mass config") from None
    return CSVTable(data=data, meta=meta, source=src)


def read_transmissibility_csv(path: str | os.PathLike) -> CSVTable:
    """Read and validate a transmissibility CSV (columns frequency_Hz, wheel_right, bounce, roll).

    Requires the meta comments arrangement, mass_config and mean_pressure_Pa.  Rows come back sorted by
    frequency.  The standard deviations wheel_right_std, bounce_std, roll_std (as `his fit-forced` writes
    them) are read when present, all three or none; other extra columns (phases, fitted curves) are ignored.
    """
    src = str(path)
    header, rows, meta = _read_csv(path)
    _require_columns(header, TRANSMISSIBILITY_COLUMNS, src)
    _check_meta(meta, src, required=TRANSMISSIBILITY_META)
    stds = [c for c in TRANSMISSIBILITY_STD if c in header]
    if stds and len(stds) < len(TRANSMISSIBILITY_STD):
        missing = ", ".join(c for c in TRANSMISSIBILITY_STD if c not in header)
        raise InputError(src, f"has {', '.join(stds)} but not {missing} (standard deviations come together)")
    names = (*TRANSMISSIBILITY_COLUMNS, *stds)
    col = {name: header.index(name) for name in names}

    values = {name: [] for name in names}
    lines = []
    for line, fields in rows:
        for name in names:
            v = _number(fields[col[name]], src, line, name)
            if name in stds and v < 0:
                raise InputError(src, f"line {line}, column {name}: {v:g} is negative")
            values[name].append(v)
        lines.append(line)
    _check_transmissibility(values, src, lines)

    data = pd.DataFrame(values).sort_values("frequency_Hz", kind="stable").reset_index(drop=True)
    return CSVTable(data=data, meta=meta, source=src)


def write_transmissibility_csv(
    path: str | os.PathLike,
    frequency_hz: Sequence[float] | np.ndarray,
    wheel_right: Sequence[float] | np.ndarray,
    bounce: Sequence[float] | np.ndarray,
    roll: Sequence[float] | np.ndarray,
    meta: Mapping[str, Any],
    extra_columns: Mapping[str, Sequence[Any] | np.ndarray] | None = None,
) -> None:
    """Write a transmissibility CSV that `read_transmissibility_csv` reads back to the same numbers.

    `meta` must hold arrangement, mass_config and mean_pressure_Pa; other keys (identifiers, one-line
    values) are written too.  `extra_columns` (e.g. phases, fitted curves) follow the four defined
    columns.  Rows are written in frequency order, floats in their shortest exact form.  The data are
    checked as the reader checks them (`InputError` naming `path`; nothing written then) and the file is
    replaced atomically.
    """
    src = str(path)
    values = {
        "frequency_Hz": frequency_hz,
        "wheel_right": wheel_right,
        "bounce": bounce,
        "roll": roll,
    }
    arrays = {name: np.asarray(v, dtype=float).ravel() for name, v in values.items()}
    extras = {str(k): np.asarray(v).ravel() for k, v in (extra_columns or {}).items()}
    for name in extras:
        if not _KEY_RE.match(name) or name in TRANSMISSIBILITY_COLUMNS:
            raise InputError(src, f"extra column name {name!r} is not an identifier or is a defined column")
    columns = {**arrays, **extras}
    n = len(arrays["frequency_Hz"])
    for name, a in columns.items():
        if len(a) != n:
            raise InputError(src, f"column {name} has {len(a)} values, frequency_Hz has {n}")
    _check_transmissibility({k: a.tolist() for k, a in arrays.items()}, src, lines=None)
    meta = dict(meta)
    _check_meta(meta, src, required=TRANSMISSIBILITY_META)

    keys = [*TRANSMISSIBILITY_META, *(k for k in meta if k not in TRANSMISSIBILITY_META)]
    comments = [f"# {k}: {_one_line(_cell(meta[k]), f'meta {k}', src)}" for k in _keys_checked(keys, src)]
    order = np.argsort(arrays["frequency_Hz"], kind="stable")
    rows = [[_one_line(_cell(columns[c][i]), f"column {c}", src) for c in columns] for i in order]
    _atomic_write_csv(Path(path), comments, list(columns), rows)


# ---------------------------------------------------------------------------------------------------------
# Parsing


def _read_csv(path: str | os.PathLike) -> tuple[list[str], list[tuple[int, list[str]]], dict]:
    """Header fields, data rows as (line number, stripped fields), and the `# key: value` metadata."""
    src = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8-sig")  # -sig: tolerate a BOM from spreadsheets
    except FileNotFoundError:
        raise InputError(src, "no such file") from None
    except IsADirectoryError:
        raise InputError(src, "is a directory, not a CSV file") from None
    except UnicodeDecodeError:
        raise InputError(src, "is not UTF-8 text") from None
    except OSError as exc:
        raise InputError(src, f"cannot read ({exc.__class__.__name__})") from None

    meta: dict = {}
    meta_line: dict[str, int] = {}
    header: list[str] | None = None
    rows: list[tuple[int, list[str]]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        if line.lstrip().startswith("#"):
            if header is not None:
                raise InputError(src, f"line {number}: comment lines must come before the header row")
            m = _META_RE.match(line.strip())
            if m:
                key, value = m.groups()
                if key in meta:
                    raise InputError(
                        src, f"line {number}: {key} is given twice (first on line {meta_line[key]})"
                    )
                meta[key] = _parse_value(value)
                meta_line[key] = number
            continue
        fields = [f.strip() for f in next(csv.reader([line]))]
        if header is None:
            header = fields
            if any(not f for f in header):
                raise InputError(src, f"line {number}: the header row has an empty column name")
            dup = sorted({f for f in header if header.count(f) > 1})
            if dup:
                raise InputError(src, f"line {number}: the header row repeats column {', '.join(dup)}")
            continue
        if len(fields) != len(header):
            raise InputError(
                src, f"line {number}: has {len(fields)} fields, the header row has {len(header)}"
            )
        rows.append((number, fields))
    if header is None:
        raise InputError(src, "has no header row")
    if not rows:
        raise InputError(src, "has a header row but no data rows")
    return header, rows, meta


def _parse_value(text: str) -> Any:
    """A meta value: int if it reads as one, else float if it reads as one, else the text."""
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text


def _require_columns(header: list[str], needed: Sequence[str], src: str) -> None:
    missing = [c for c in needed if c not in header]
    if missing:
        word = "column" if len(missing) == 1 else "columns"
        raise InputError(
            src, f"missing {word} {', '.join(missing)} (the header row has: {', '.join(header)})"
        )


def _number(text: str, src: str, line: int, column: str) -> float:
    """A finite number from one cell."""
    if not text:
        raise InputError(src, f"line {line}, column {column}: the value is empty")
    try:
        value = float(text)
    except ValueError:
        raise InputError(src, f"line {line}, column {column}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise InputError(src, f"line {line}, column {column}: {text!r} is not a finite number")
    return value


def _integer(text: str, src: str, line: int, column: str) -> int:
    """An integer >= 1 (written as 3 or 3.0)."""
    value = _number(text, src, line, column)
    if not value.is_integer() or value < 1:
        raise InputError(src, f"line {line}, column {column}: {text!r} is not an integer >= 1")
    return int(value)


def _std(text: str, src: str, line: int, column: str) -> float:
    """A standard deviation: empty (unknown, NaN) or a finite number >= 0."""
    if not text:
        return math.nan
    value = _number(text, src, line, column)
    if value < 0:
        raise InputError(src, f"line {line}, column {column}: {value:g} is negative")
    return value


# ---------------------------------------------------------------------------------------------------------
# Checks shared by reader and writer


def _check_meta(meta: dict, src: str, required: Sequence[str]) -> None:
    """Check the meta keys this module knows (when present, or when required); normalises their types."""
    for key in required:
        if key not in meta:
            raise InputError(src, f"missing comment line '# {key}: ...' before the header row")
    if "arrangement" in meta:
        arr = meta["arrangement"]
        if arr not in ARRANGEMENT_NAMES:
            raise InputError(src, f"arrangement is {arr!r}, expected one of {', '.join(ARRANGEMENT_NAMES)}")
    if "mass_config" in meta:
        mc = meta["mass_config"]
        ok = isinstance(mc, (int, float, np.integer, np.floating)) and not isinstance(mc, bool)
        if not (ok and float(mc).is_integer() and mc >= 1):
            raise InputError(src, f"mass_config is {mc!r}, expected an integer >= 1")
        meta["mass_config"] = int(mc)
    if "mean_pressure_Pa" in meta:
        p = meta["mean_pressure_Pa"]
        ok = isinstance(p, (int, float, np.integer, np.floating)) and not isinstance(p, bool)
        if not (ok and math.isfinite(p) and 0 <= p <= MAX_PRESSURE):
            raise InputError(src, f"mean_pressure_Pa is {p!r}, expected a number in [0, {MAX_PRESSURE:g}] Pa")
        meta["mean_pressure_Pa"] = float(p)
        if meta.get("arrangement") == "none" and p != 0:
            raise InputError(src, f"mean_pressure_Pa is {p!r}, must be 0 when arrangement is 'none'")


def _check_transmissibility(values: Mapping[str, list[float]], src: str, lines: list[int] | None) -> None:
    """Finite values, frequencies > 0 and distinct, magnitudes >= 0.  `lines` maps rows to file lines."""

    def at(i: int, column: str) -> str:
        return f"line {lines[i]}, column {column}" if lines else f"row {i}, column {column}"

    if not values["frequency_Hz"]:
        raise InputError(src, "has no data rows")
    for name in TRANSMISSIBILITY_COLUMNS:
        for i, v in enumerate(values[name]):
            if not math.isfinite(v):
                raise InputError(src, f"{at(i, name)}: {v} is not a finite number")
            if name == "frequency_Hz" and v <= 0:
                raise InputError(src, f"{at(i, name)}: frequency {v:g} is not > 0")
            if name != "frequency_Hz" and v < 0:
                raise InputError(src, f"{at(i, name)}: magnitude {v:g} is negative")
            if name != "frequency_Hz" and v > MAX_MAGNITUDE:
                raise InputError(src, f"{at(i, name)}: magnitude {v:g} is implausible (> {MAX_MAGNITUDE:g})")
            if name == "frequency_Hz" and v > MAX_FREQUENCY_HZ:
                raise InputError(src, f"{at(i, name)}: frequency {v:g} Hz is implausible "
                                 f"(> {MAX_FREQUENCY_HZ:g} Hz)")
    first: dict[float, int] = {}
    for i, f in enumerate(values["frequency_Hz"]):
        if f in first:
            other = lines[first[f]] if lines else first[f]
            raise InputError(
                src, f"{at(i, 'frequency_Hz')}: frequency {f:g} repeats {'line' if lines else 'row'} {other}"
            )
        first[f] = i


# ---------------------------------------------------------------------------------------------------------
# Writing


def _keys_checked(keys: list[str], src: str) -> list[str]:
    for key in keys:
        if not _KEY_RE.match(key):
            raise InputError(src, f"meta key {key!r} is not an identifier")
    return keys


def _one_line(text: str, what: str, src: str) -> str:
    """The reader reads one row per line, so no value may hold a line break."""
    if "\n" in text or "\r" in text:
        raise InputError(src, f"{what}: value {text!r} holds a line break")
    return text


def _cell(value: Any) -> str:
    """Floats in their shortest exact (round-trip) form; everything else as str()."""
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    if isinstance(value, np.generic):
        return str(value.item())
    return str(value)


def _atomic_write_csv(path: Path, comments: list[str], header: list[str], rows: list[list[str]]) -> None:
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:12]}.tmp")
    try:
        with open(tmp, "x", encoding="utf-8", newline="") as fh:
            for line in comments:
                fh.write(line + "\n")
            writer = csv.writer(fh, lineterminator="\n")
            writer.writerow(header)
            writer.writerows(rows)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        raise InputError(
            str(path), f"cannot write ({exc.__class__.__name__}: {exc.strerror or exc})"
        ) from None
    finally:
        if tmp.exists():
            tmp.unlink()
