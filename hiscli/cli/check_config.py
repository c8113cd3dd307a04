"""`his check-config`: validate a rig or vehicle config and print it resolved, in SI."""

from __future__ import annotations

import click
import yaml

from hiscli.cli.common import config_argument, echo, load, set_option
from hiscli.config import config_to_si_dict
from hiscli.output.tables import clean_floats


@click.command("check-config")
@config_argument
@set_option
def command(config, overrides):
    """Validate CONFIG (a rig config, or a vehicle topology config with `stations:`) and print it
    resolved, every quantity in SI.

    \b
    Examples:
      his check-config configs/uts-halfcar.yaml
      his check-config configs/uts-halfcar.yaml --set hydraulics.cylinder.bore="32 mm"
      his check-config configs/vehicles/fullcar-roll-his.yaml
    """
    from hiscli.config.topology import is_vehicle_config, load_vehicle_config, vehicle_config_to_si_dict

    if is_vehicle_config(config):
        si = vehicle_config_to_si_dict(load_vehicle_config(config, overrides))
    else:
        si = config_to_si_dict(load(config, overrides))
    echo(f"# {config}: valid (all quantities SI: m, kg, N, Pa, m^3, s)")
    echo(yaml.safe_dump(clean_floats(si), sort_keys=False, allow_unicode=True).rstrip())  # ± as written
