"""What every api function shares: a config given as a path or as a loaded RigConfig, and its provenance."""

from __future__ import annotations

from pathlib import Path

from hiscli.config import config_to_si_dict, load_config
from hiscli.output.provenance import provenance


def rig_config(config, overrides=()) -> tuple[object, Path | None]:
    """(RigConfig, its file or None): a path is loaded with the `--set` overrides, a RigConfig used as is."""
    if isinstance(config, str | Path):
        return load_config(Path(config), tuple(overrides)), Path(config)
    return config, None


def run_provenance(path: Path | None, inputs, cfg) -> dict:
    """The summary's provenance: the config file (if any), the inputs, the resolved config in SI."""
    return provenance(path, [Path(p) for p in inputs], config_to_si_dict(cfg))


def noop(msg: str) -> None:
    """The default progress callback: says nothing."""
