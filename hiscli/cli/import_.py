"""`his import`: acquisition files (CSV, TDMS, UFF-58, MDF) -> a rig recording, by an import map."""

from __future__ import annotations

from pathlib import Path

import click

from hiscli.cli.common import echo
from hiscli.errors import InputError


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
    from hiscli.api import import_recordings
    from hiscli.api.importing import check_target, sidecars
    from hiscli.io.daq import listing_options, read_source
    from hiscli.io.importmap import load_map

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
    check_target(out, force)
    map_path, sources = Path(args[0]), [Path(a) for a in args[1:]]
    for p in sources:  # before any work
        if p.resolve() in (out.resolve(), *(s.resolve() for s in sidecars(out))):
            raise InputError(str(p), "is also the output")
    result = import_recordings(map_path, sources, config=config, overrides=overrides)
    res = result.work
    for f in res.findings:  # every check on stderr (offsets and drifts removed are `info`)
        click.echo(f"his: {f.severity}: {f.line()}", err=True)
    if config is None and load_map(map_path, overrides).config is None:  # else bad setups show at the fits
        click.echo(f"his: info: {map_path}: setup not checked against a rig config (--config CONFIG, or the "
                   "map's config: key, checks setup.mass_config and setup.mean_pressure)", err=True)
    result.write(out, force)
    n = len(res.members)
    warn = sum(f.severity == "warning" for f in res.findings)
    what = "events" if result.kind == "free-decay" else "steps"
    echo(f"his import: {len(sources)} source(s), {n} {what}, {warn} warning(s) -> {out}")


def _source_warnings(path, src) -> None:
    """A source's own warnings on stderr: a truncated record, an uneven time base, the reader's own."""
    for name, _, msg in src.warnings:
        click.echo(f"his: warning: {path}: {name + ': ' if name else ''}{msg}", err=True)
