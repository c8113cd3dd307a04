"""Options and helpers shared by the subcommands, so names and meanings stay consistent."""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import click

from hiscli.config import load_config
from hiscli.errors import InputError
from hiscli.units import parse_quantity

log = logging.getLogger("hiscli")


def config_argument(f):
    return click.argument("config", type=click.Path(dir_okay=False, path_type=Path))(f)


def set_option(f):
    return click.option("--set", "overrides", multiple=True, metavar="PATH=VALUE",
                        help='Override a config key, e.g. --set hydraulics.mean_pressure="20 bar".')(f)


def out_option(default: str):
    def deco(f):
        f = click.option("--force", is_flag=True, help="Replace the output folder if it exists.")(f)
        return click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path),
                            default=default, show_default=True, help="Output folder.")(f)
    return deco


def setup_options(f):
    """--mass-config, --arrangement, --pressure (repeatable), as every subcommand names them."""
    f = click.option("--pressure", "pressures", multiple=True, metavar="P",
                     help='Mean system pressure, gauge, with units ("20 bar"); repeat for several.')(f)
    f = click.option("--arrangement", type=click.Choice(["anti-oppositional", "anti-synchronous", "none"]),
                     default=None, help="HIS arrangement (default: the config's).")(f)
    return click.option("--mass-config", "mass_config", type=int, default=None,
                        help="Mass configuration number (default: the config's first).")(f)


def parse_pressure(text: str, option: str = "--pressure") -> float:
    try:
        return parse_quantity(text, "pressure")
    except ValueError as exc:
        raise InputError(option, str(exc)) from None


def load(config: Path, overrides) -> object:
    return load_config(config, overrides)


def resolve_setup(cfg, mass_config, arrangement, pressures):
    mc = mass_config if mass_config is not None else min(cfg.mass_configs)
    if mc not in cfg.mass_configs:
        raise InputError("--mass-config",
                         f"{mc} is not a mass config of this rig (has {sorted(cfg.mass_configs)})")
    arr = arrangement or cfg.hydraulics.arrangement
    ps = [parse_pressure(p) for p in pressures] or [cfg.hydraulics.mean_pressure]
    if arr != "none":
        for p in ps:
            if p <= cfg.hydraulics.accumulator.precharge:
                raise InputError("--pressure", f"{p / 1e5:g} bar gauge is at or below the accumulator "
                                 f"precharge ({cfg.hydraulics.accumulator.precharge / 1e5:g} bar)")
    return mc, arr, ps


def echo(msg: str = "") -> None:
    """Human summary on stdout."""
    click.echo(msg)


def progress_enabled() -> bool:
    return sys.stderr.isatty() and log.getEffectiveLevel() <= logging.INFO
