"""Load a rig config from YAML, apply `--set` overrides, validate, and report errors by YAML path."""

from __future__ import annotations

import copy
import difflib
import logging
import types
import typing
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from hiscli.config.schema import EffectsBlock, RigConfig, plausibility
from hiscli.errors import InputError, read_text

log = logging.getLogger("hiscli")
SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml's, ten times faster, where built


def read_yaml(path: Path) -> dict:
    """Read a YAML mapping with the safe loader (no tags construct objects)."""
    path = Path(path)
    text = read_text(path)
    try:
        data = yaml.load(text, Loader=SAFE_LOADER)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise InputError(str(path), f"YAML syntax error{where}: {problem}") from None
    if not isinstance(data, dict):
        raise InputError(str(path), "the top level must be a mapping of keys")
    return data


MAX_PROBLEMS = 20  # listed one per line; beyond this a count


def problems_error(source: str, problems, limit: int = MAX_PROBLEMS) -> InputError:
    """An InputError for every problem of one input, each `(path or None, what)`.

    One problem stays one line (`source: path: what`).  Several give a first line naming the source and
    the count, then one line per problem, up to `limit`.  Reusable for any input with keyed problems
    (configs, `--set`, import maps)."""
    problems = list(dict.fromkeys(problems))  # the same problem twice is one problem
    lines = [f"{path}: {what}" if path else what for path, what in problems]
    if len(problems) == 1:
        path, what = problems[0]
        return InputError(f"{source}: {path}" if path else source, what)
    details = lines[:limit] + ([f"... and {len(lines) - limit} more"] if len(lines) > limit else [])
    return InputError(source, f"{len(problems)} problems", details)


def apply_overrides(data: dict, overrides: Iterable[str], source: str = "--set") -> dict:
    """Return a copy of `data` with each "a.b.c=value" applied; the value is read as YAML.  The mappings on
    the way to a key are copied apart, so a key set under a YAML alias (one circuit's `accumulator: *acc`)
    changes that place only (the rest stays shared: an alias bomb is not expanded)."""
    out = copy.deepcopy(data)
    problems = []
    for item in overrides:
        if "=" not in item:
            problems.append((None, f"{item!r} is not of the form path.to.key=value"))
            continue
        path, raw = item.split("=", 1)
        keys = [k for k in path.strip().split(".") if k]
        if not keys:
            problems.append((None, f"{item!r} has an empty key path"))
            continue
        try:
            value = yaml.safe_load(raw) if raw.strip() else ""
        except yaml.YAMLError:
            value = raw
        node: Any = out
        for k in keys[:-1]:
            key = _key(node, k)
            if not isinstance(node, dict):
                break
            child = node.get(key, {})
            if isinstance(child, dict):
                node[key] = child = dict(child)  # this place's own copy, apart from its aliases
            node = child
        if not isinstance(node, dict):
            problems.append((path, f"{k!r} is not a mapping"))
            continue
        node[_key(node, keys[-1])] = value
    if problems:
        raise problems_error(source, problems)
    return out


def _key(node: Any, k: str):
    """Integer-keyed mappings (mass_configs) accept '4' for 4."""
    if isinstance(node, dict) and k not in node and k.isdigit() and int(k) in node:
        return int(k)
    return k


TAGS = ("valve", "pipe", "hose")  # the component union's tags, which pydantic puts into an error's path

# pydantic error type -> what a user reads (no Python class names)
MESSAGES = {
    "missing": "missing required key",
    "model_type": "must be a mapping of keys (key: value)",
    "model_attributes_type": "must be a mapping of keys (key: value)",
    "dict_type": "must be a mapping of keys (key: value)",
    "list_type": "must be a list",
    "float_type": "must be a number or a quantity with units",
    "float_parsing": "must be a number or a quantity with units",
    "int_type": "must be a whole number",
    "int_parsing": "must be a whole number",
    "int_from_float": "must be a whole number",
    "string_type": "must be text",
    "bool_type": "must be true or false",
    "bool_parsing": "must be true or false",
    "union_tag_not_found": "needs a type (valve, pipe or hose)",
}


def validation_problems(err: ValidationError, data: Any, model: type[BaseModel] = RigConfig) -> list:
    """Every pydantic error as `(YAML path, what)`, unknown keys first (with the nearest known key)."""
    out = []
    for e in err.errors():
        loc = list(e["loc"])
        if "components" in loc:  # discriminated unions put the tag ('hose', ...) into the path
            i = loc.index("components")
            if i < len(loc) - 2 and loc[i + 2] in TAGS:
                del loc[i + 2]
        out.append((".".join(map(str, loc)) or "(top level)", _message(e, loc, data, model)))
    # a typo makes an unknown key and, often, a missing one: the unknown key is the clue, so it goes first
    return sorted(out, key=lambda pm: not pm[1].startswith("unknown key"))


def _message(e: dict, loc: list, data: Any, model: type[BaseModel]) -> str:
    kind = e["type"]
    if kind == "extra_forbidden":
        known = _known_keys(model, loc[:-1], data)
        near = difflib.get_close_matches(str(loc[-1]).strip(), known, n=1, cutoff=0.6)
        return "unknown key" + (f" (did you mean `{near[0]}`?)" if near else "")
    if kind == "union_tag_invalid":
        return f"unknown component type {e.get('ctx', {}).get('tag')!r} (expected valve, pipe or hose)"
    if kind == "literal_error":
        return f"must be {e.get('ctx', {}).get('expected', 'one of the listed values')}"
    if kind in MESSAGES:
        return MESSAGES[kind]
    msg = e["msg"]
    for prefix in ("Value error, ", "Assertion failed, "):
        if msg.startswith(prefix):
            msg = msg[len(prefix):]
    return msg


def _known_keys(model: type[BaseModel], loc: list, data: Any) -> list[str]:
    """The keys a mapping at `loc` may hold (the schema walked along the path and the data)."""
    t: Any = model
    node = data
    for part in loc:
        t = _unwrap(t, node)
        if isinstance(t, type) and issubclass(t, BaseModel):
            field = t.model_fields.get(str(part))
            if field is None:
                return []
            t = field.annotation
        elif typing.get_origin(t) is dict:
            t = typing.get_args(t)[1]
        else:
            return []
        node = node.get(part) if isinstance(node, dict) else None
    t = _unwrap(t, node)
    return list(t.model_fields) if isinstance(t, type) and issubclass(t, BaseModel) else []


def _unwrap(t: Any, node: Any) -> Any:
    """Annotated[X, ...] -> X; X | None -> X; a tagged union -> the member the data's `type` names;
    the `effects:` block -> its model."""
    while True:
        origin = typing.get_origin(t)
        if t is EffectsBlock:
            return t.model()
        if origin is typing.Annotated:
            t = typing.get_args(t)[0]
        elif origin in (typing.Union, types.UnionType):
            members = [a for a in typing.get_args(t) if a is not type(None)]
            tag = node.get("type") if isinstance(node, dict) else None
            tagged = [m for m in members if isinstance(m, type) and issubclass(m, BaseModel)
                      and "type" in m.model_fields
                      and tag in typing.get_args(m.model_fields["type"].annotation)]
            t = tagged[0] if tagged else members[0]
        else:
            return t


def format_validation_error(err: ValidationError, source: str, data: Any = None,
                            overridden: Iterable[str] = ()) -> InputError:
    """Every pydantic error, one per line (see `problems_error`), naming the YAML path; a problem at a
    path set by `--set` says so."""
    sets = [p.strip() for p in overridden]
    problems = []
    for path, what in validation_problems(err, data):
        if any(path == s or path.startswith(s + ".") or s.startswith(path + ".") for s in sets):
            what += " (from --set)"
        problems.append((path, what))
    return problems_error(source, problems)


def validate(data: dict, source: str, overridden: Iterable[str] = ()) -> RigConfig:
    try:
        return RigConfig.model_validate(data)
    except ValidationError as err:
        raise format_validation_error(err, source, data, overridden) from None


def load_config(path: str | Path, overrides: Iterable[str] = ()) -> RigConfig:
    """Read, override and validate a rig config, and check it is plausible for a half-car rig.

    Raises InputError naming the YAML path of every problem; plausibility warnings go to the log."""
    overrides = list(overrides)
    data = read_yaml(Path(path))
    data = apply_overrides(data, overrides)
    sets = [o.split("=", 1)[0] for o in overrides if "=" in o]
    cfg = validate(data, str(path), sets)
    from hiscli.config.uncertain import problems

    refused, warned = plausibility(cfg)
    refused += problems(cfg)
    if refused:
        raise problems_error(str(path), refused)
    for key, what in warned:
        log.warning("%s: %s: %s", path, key, what)
    return cfg


def config_to_si_dict(cfg: RigConfig) -> dict:
    """The resolved config as plain SI numbers (what `his check-config` prints)."""
    return cfg.model_dump(mode="json", exclude_none=True)
