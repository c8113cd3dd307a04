"""Load a rig config from YAML, apply `--set` overrides, validate, and report errors by YAML path."""

from __future__ import annotations

import copy
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from hiscli.config.schema import RigConfig
from hiscli.errors import InputError


def read_yaml(path: Path) -> dict:
    """Read a YAML mapping with the safe loader (no tags construct objects)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(str(path), "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(str(path), f"cannot read ({exc.__class__.__name__})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise InputError(str(path), f"YAML syntax error{where}: {problem}") from None
    if not isinstance(data, dict):
        raise InputError(str(path), "the top level must be a mapping of keys")
    return data


def apply_overrides(data: dict, overrides: Iterable[str], source: str = "--set") -> dict:
    """Return a copy of `data` with each "a.b.c=value" applied; the value is read as YAML."""
    out = copy.deepcopy(data)
    for item in overrides:
        if "=" not in item:
            raise InputError(source, f"{item!r} is not of the form path.to.key=value")
        path, raw = item.split("=", 1)
        keys = [k for k in path.strip().split(".") if k]
        if not keys:
            raise InputError(source, f"{item!r} has an empty key path")
        try:
            value = yaml.safe_load(raw) if raw.strip() else ""
        except yaml.YAMLError:
            value = raw
        node: Any = out
        for k in keys[:-1]:
            key = _key(node, k)
            if not isinstance(node, dict):
                raise InputError(source, f"{path}: {k!r} is not a mapping")
            node = node.setdefault(key, {})
        if not isinstance(node, dict):
            raise InputError(source, f"{path}: parent is not a mapping")
        node[_key(node, keys[-1])] = value
    return out


def _key(node: Any, k: str):
    """Integer-keyed mappings (mass_configs) accept '4' for 4."""
    if isinstance(node, dict) and k not in node and k.isdigit() and int(k) in node:
        return int(k)
    return k


def format_validation_error(err: ValidationError, source: str) -> InputError:
    """The first pydantic error as one line naming the YAML path."""
    e = err.errors()[0]
    loc = [str(x) for x in e["loc"]]
    # discriminated unions put the tag ('hose', 'pipe', 'valve') into the path
    if "components" in loc:
        i = loc.index("components")
        if i < len(loc) - 2 and loc[i + 2] in ("valve", "pipe", "hose"):
            del loc[i + 2]  # the discriminated union's tag
    path = ".".join(loc) or "(top level)"
    msg = e["msg"]
    for prefix in ("Value error, ", "Assertion failed, "):
        if msg.startswith(prefix):
            msg = msg[len(prefix):]
    if e["type"] == "missing":
        msg = "missing required key"
    elif e["type"] == "extra_forbidden":
        msg = "unknown key"
    elif e["type"] == "union_tag_invalid":
        msg = f"unknown component type {e.get('ctx', {}).get('tag')!r} (expected valve, pipe or hose)"
    n = err.error_count()
    more = f" (and {n - 1} more problem{'s' if n > 2 else ''})" if n > 1 else ""
    return InputError(f"{source}: {path}", msg + more)


def validate(data: dict, source: str) -> RigConfig:
    try:
        return RigConfig.model_validate(data)
    except ValidationError as err:
        raise format_validation_error(err, source) from None


def load_config(path: str | Path, overrides: Iterable[str] = ()) -> RigConfig:
    """Read, override and validate a rig config.  Raises InputError naming the YAML path."""
    data = read_yaml(Path(path))
    data = apply_overrides(data, overrides)
    return validate(data, str(path))


def config_to_si_dict(cfg: RigConfig) -> dict:
    """The resolved config as plain SI numbers (what `his check-config` prints)."""
    return cfg.model_dump(mode="json", exclude_none=True)
