"""Rig configuration: schema (pydantic) and YAML loading with `--set` overrides."""

from hiscli.config.load import apply_overrides, config_to_si_dict, load_config, read_yaml, validate
from hiscli.config.schema import RigConfig

__all__ = ["RigConfig", "apply_overrides", "config_to_si_dict", "load_config", "read_yaml", "validate"]
