"""`his check-config`: validate a rig config and print it resolved, in SI."""

from __future__ import annotations

import click
import yaml

from hiscli.cli.common import config_argument, echo, load, set_option
from hiscli.config import config_to_si_dict
from hiscli.report.tables import clean_floats


@click.command("check-config")
@config_argument
@set_option
def command(config, overrides):
    """Validate CONFIG and print it resolved, every quantity in SI.

    \b
    Examples:
      his check-config configs/uts-halfcar.yaml
      his check-config configs/uts-halfcar.yaml --set hydraulics.cylinder.bore="32 mm"
    """
    cfg = load(config, overrides)
    echo(f"# {config}: valid (all quantities SI: m, kg, N, Pa, m^3, s)")
    echo(yaml.safe_dump(clean_floats(config_to_si_dict(cfg)), sort_keys=False).rstrip())
