"""Options and helpers shared by the subcommands, so names and meanings stay consistent."""

from __future__ import annotations

import logging
from pathlib import Path

import click

from hiscli.api.options import (  # noqa: F401 (the commands import them from here)
    parse_free,
    parse_kv,
    parse_pressure,
    read_any_recording,
    setup_from_options,
)
from hiscli.config import load_config
from hiscli.config.setup import ABBREVIATIONS, ARRANGEMENT_NAMES

log = logging.getLogger("hiscli")


def config_argument(f):
    return click.argument("config", type=click.Path(dir_okay=False, path_type=Path))(f)


def set_option(f):
    return click.option("--set", "overrides", multiple=True, metavar="PATH=VALUE",
                        help='Override a config key, e.g. --set hydraulics.mean_pressure="20 bar".')(f)


def out_option(command: str, label: str = "<setup>", note: str = ""):
    """--out (default: a fresh `runs/<command>-<label>-<time>`, see `output_folder`) and --force."""
    def deco(f):
        f = click.option("--force", is_flag=True,
                         help="Replace the output folder if it exists (that folder only).")(f)
        return click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), default=None,
                            help=f"Output folder{note}.  [default: a new runs/{command}-{label}-<time>]")(f)
    return deco


def figures_option(f):
    """--figures/--no-figures: the PNG and PDF figures are written unless a scripted batch turns them off."""
    return click.option("--figures/--no-figures", "figures", default=True, show_default=True,
                        help="Write the figures (PNG and PDF).  --no-figures: no PNG or PDF, everything "
                             "else as usual (faster scripted batches).")(f)


def output_folder(out: Path | None, command: str, label: str = "") -> Path:
    """The --out folder, or a fresh one under runs/ that no earlier run (nor `make all`) has written."""
    from hiscli.output.folders import fresh_folder

    return out if out is not None else fresh_folder(command, label)


def recordings_label(recordings) -> str:
    """A short name for a set of inputs: the file's stem for one, else their common folder's name."""
    paths = [Path(p) for p in recordings]
    if len(paths) == 1:
        return paths[0].stem
    parents = {p.resolve().parent.name for p in paths}
    return parents.pop() if len(parents) == 1 else f"{len(paths)}-inputs"


def setup_label(mass_config: int, arrangement: str, pressures) -> str:
    """`mc4-ao-20bar` (several pressures joined by `+`)."""
    arr = ABBREVIATIONS.get(arrangement, arrangement)
    return f"mc{mass_config}-{arr}-" + "+".join(f"{p / 1e5:g}bar" for p in pressures)


def setup_options(f):
    """--mass-config, --arrangement, --pressure (repeatable), as every subcommand names them."""
    f = click.option("--pressure", "pressures", multiple=True, metavar="P",
                     help='Mean system pressure, gauge, with units ("20 bar"); repeat for several.')(f)
    f = click.option("--arrangement", type=click.Choice(ARRANGEMENT_NAMES),
                     default=None, help="HIS arrangement (default: the config's).")(f)
    return click.option("--mass-config", "mass_config", type=int, default=None,
                        help="Mass configuration number (default: the config's first).")(f)


def progress_bar(desc: str, total: int, unit: str = "file"):
    """A tqdm bar on stderr, hidden when stderr is not a terminal.

    The size comes from `shutil.get_terminal_size` (80×24 when the terminal reports none, as a bare pty
    in a container does; tqdm would then hide the bar)."""
    import shutil
    import sys

    from tqdm import tqdm

    cols, rows = shutil.get_terminal_size()
    return tqdm(desc=desc, total=total, unit=unit, file=sys.stderr, disable=not sys.stderr.isatty(),
                ncols=min(cols, 100), nrows=max(rows, 2), leave=False,
                bar_format="{desc}: {percentage:3.0f}%|{bar:20}| {n_fmt}/{total_fmt} {elapsed}{postfix}")


def load(config: Path, overrides) -> object:
    return load_config(config, overrides)


def echo(msg: str = "") -> None:
    """Human summary on stdout."""
    click.echo(msg)


def echo_import_warnings(file, warnings) -> None:
    """A recording's import warnings (specs/daq-import.md, "Warnings travel"), one a line on stderr."""
    for w in warnings:
        click.echo(f"his: warning: {file} (from its import): {w}", err=True)


def load_forced(path: Path, fmax_hz: float = 20.0):
    """A stepped-sine or broadband HDF5 recording or a transmissibility CSV, as `FRFData` (the library's
    one loader, `hiscli.analysis.frf.load_frf`)."""
    from hiscli.analysis.frf import load_frf

    return load_frf(path, fmax_hz)
