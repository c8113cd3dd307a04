"""`his import`: acquisition files (CSV, TDMS, UFF-58, MDF) -> a rig recording, by an import map."""

from __future__ import annotations

import os
from pathlib import Path

import click

from hiscli.cli.common import echo
from hiscli.errors import InputError
from hiscli.output.provenance import provenance, sha256_file
from hiscli.results import InputRef


def sidecars(out: Path) -> tuple[Path, Path]:
    """(<out>.import.json, <out>.segmentation.png) beside the recording."""
    return out.with_name(out.name + ".import.json"), out.with_name(out.name + ".segmentation.png")


@click.command("import")
@click.argument("args", nargs=-1, required=True, metavar="MAP SOURCE...")
@click.option("--list", "list_only", is_flag=True, help="Show each SOURCE's channels, units and rates.")
@click.option("--init", "init", is_flag=True,
              help="Print a commented map skeleton for SOURCE (his import --init SOURCE > MAP.yaml).")
@click.option("--set", "overrides", multiple=True, metavar="PATH=VALUE",
              help='Override a map key, e.g. --set setup.mean_pressure="25 bar".')
@click.option("--out", "out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Recording to write (.h5); <out>.import.json and <out>.segmentation.png go beside it.")
@click.option("--force", is_flag=True, help="Replace the recording if it exists.")
@click.option("--config", "config", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Rig config to check the map's setup against (mass config, pressure); else the map's "
                   "`config:` key, if any.")
def command(args, list_only, init, overrides, out, force, config):
    """Import acquisition files into a recording: find the events or steps, check the data.

    MAP is the import map (YAML: source channels -> rig channels with units, the setup);
    SOURCE... are CSV, TDMS, UFF-58 or MDF files, joined in the order given.  `--list SOURCE...`
    prints the channels (unit, rate, samples) of each file, one a line; `--init SOURCE` prints a map
    skeleton to fill in.

    \b
    Examples:
      his import --list rig/test07.tdms
      his import --init rig/test07.tdms > rig/test07.map.yaml
      his import rig/map.yaml rig/test07.tdms --out rec/test07.h5
      his import map.yaml step01.csv step02.csv step03.csv --out rec/sweep.h5
    """
    from hiscli.io.daq import listing_options, read_source

    if list_only:
        for p in args:
            src = read_source(Path(p), listing_options(p))
            for line in src.listing():
                echo(line)
            _source_warnings(p, src)
        return
    if init:
        from hiscli.io.importinit import skeleton

        if len(args) != 1:
            raise InputError("--init", "takes one SOURCE")
        opts = listing_options(args[0])
        src = read_source(Path(args[0]), opts)
        click.echo(skeleton(src, opts), nl=False)
        _source_warnings(args[0], src)
        return
    if len(args) < 2:
        raise InputError("his import", "needs MAP and at least one SOURCE (or --list SOURCE...)")
    if out is None:
        raise InputError("--out", "give the recording to write (--out REC.h5)")
    if out.suffix not in (".h5", ".hdf5"):
        raise InputError(str(out), "the recording must be an .h5 file")
    js, png = sidecars(out)
    if any(p.exists() for p in (out, js, png)) and not force:
        raise InputError(str(out), "exists (use --force to replace it)")
    map_path, sources = Path(args[0]), [Path(a) for a in args[1:]]
    _import(map_path, sources, overrides, out, js, png, config)


def _source_warnings(path, src) -> None:
    """A source's own warnings on stderr: a truncated record, an uneven time base, the reader's own."""
    for name, _, msg in src.warnings:
        click.echo(f"his: warning: {path}: {name + ': ' if name else ''}{msg}", err=True)


def _import(map_path, sources, overrides, out, js, png, config=None):
    from hiscli.io.importer import run_import
    from hiscli.io.importmap import check_setup, load_map
    from hiscli.io.recording import write_recording
    from hiscli.io.results import ImportResult, MapRef
    from hiscli.plots.segmentation import plot_segmentation

    m = load_map(map_path, overrides)
    if config is not None or m.config is not None:
        check_setup(m, config if config is not None else Path(map_path).parent / m.config, str(map_path))
    for p in sources:
        if Path(p).resolve() in (out.resolve(), js.resolve(), png.resolve()):
            raise InputError(str(p), "is also the output")
    res = run_import(m, sources, str(map_path))
    for f in res.findings:  # every check on stderr (offsets and drifts removed are `info`)
        click.echo(f"his: {f.severity}: {f.line()}", err=True)
    if config is None and m.config is None:  # a mass config the rig lacks would show only at the fits
        click.echo(f"his: info: {map_path}: setup not checked against a rig config (--config CONFIG, or the "
                   "map's config: key, checks setup.mass_config and setup.mean_pressure)", err=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    tag = f".tmp-{os.getpid()}"
    tmp = [p.with_name(f".{p.name}{tag}") for p in (out, js, png)]
    try:
        write_recording(res.recording, tmp[0])
        ImportResult.from_import(
            res, MapRef(file=str(map_path), sha256=sha256_file(map_path), overrides=list(overrides)),
            [InputRef(file=str(p), sha256=sha256_file(p)) for p in sources], str(out),
            provenance(None, list(sources))).write(tmp[1])
        fig = plot_segmentation(res)
        fig.savefig(tmp[2], dpi=110, format="png")
        import matplotlib.pyplot as plt

        plt.close(fig)
        for t, p in zip(tmp, (out, js, png), strict=True):
            os.replace(t, p)
    finally:
        for t in tmp:
            t.unlink(missing_ok=True)
    n = len(res.members)
    warn = sum(f.severity == "warning" for f in res.findings)
    what = "events" if m.setup.kind == "free-decay" else "steps"
    echo(f"his import: {len(sources)} source(s), {n} {what}, {warn} warning(s) -> {out}")
