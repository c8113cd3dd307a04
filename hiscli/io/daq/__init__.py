"""Readers for data-acquisition files (specs/daq-import.md): CSV, NI TDMS, UFF-58 and ASAM MDF.

Each reader turns one file into the same typed `Source`: named channels, each with its samples, the unit
the file states and its time base (sample rate and start, or the stored time stamps).  Nothing after the
readers (map, segmentation, checks) knows which format a file had.
"""

from __future__ import annotations

from pathlib import Path

from hiscli.errors import InputError
from hiscli.io.daq.base import Source, SourceChannel, SourceOptions, quiet, time_base

__all__ = ["FORMATS", "Source", "SourceChannel", "SourceOptions", "format_of", "listing_options",
           "read_source", "time_base"]

# format -> (extensions, module)
FORMATS = {
    "csv": ((".csv", ".txt"), "csv"),
    "tdms": ((".tdms",), "tdms"),
    "uff": ((".uff", ".unv"), "uff"),
    "mdf": ((".mf4", ".mdf"), "mdf"),
}


LIBRARY = {"csv": "pandas", "tdms": "nptdms", "uff": "pyuff", "mdf": "asammdf"}


def format_of(path: Path, fmt: str | None = None) -> str:
    """The format named by `fmt` (the map's source.format), or else by the file's extension."""
    if fmt is not None:
        if fmt not in FORMATS:
            raise InputError("source.format", f"unknown format {fmt!r} (known: {', '.join(FORMATS)})")
        return fmt
    suffix = Path(path).suffix.lower()
    for name, (exts, _) in FORMATS.items():
        if suffix in exts:
            return name
    known = ", ".join(e for exts, _ in FORMATS.values() for e in exts)
    raise InputError(str(path), f"unknown file type {suffix or '(no extension)'!r} (known: {known}; "
                                "or set source.format in the map)")


def read_source(path: str | Path, options: SourceOptions | None = None) -> Source:
    """Read one acquisition file (opened read-only) into a `Source`."""
    import importlib

    path = Path(path)
    opts = options or SourceOptions()
    fmt = format_of(path, opts.format)
    if not path.is_file():
        raise InputError(str(path), "no such file")
    if path.stat().st_size == 0:
        raise InputError(str(path), "is empty")
    mod = importlib.import_module(f"hiscli.io.daq.{FORMATS[fmt][1]}_reader")
    importlib.import_module(LIBRARY[fmt])  # its loggers made before `quiet` sets them aside
    notes: list[str] = []
    with quiet(notes):
        src = mod.read(path, opts)
    src.warnings += [("", None, f"the {fmt} reader says: {n[:200]}") for n in notes]
    if not src.channels:
        raise InputError(str(path), "holds no channels")
    if all(len(ch.values) == 0 for ch in src.channels.values()):
        raise InputError(str(path), "is empty (no samples)")
    return src


def listing_options(path: str | Path) -> SourceOptions:
    """Options to read `path` for `--list` and `--init`: a CSV's dialect guessed, the defaults else."""
    path = Path(path)
    if format_of(path) == "csv" and path.is_file() and path.stat().st_size:
        from hiscli.io.daq.csv_reader import guess_options

        return guess_options(path)
    return SourceOptions()
