"""The registry of effects: the built-ins of specs/effects.md plus plug-ins from other packages.

A plug-in is an `Effect` (hiscli.effects.base) exposed as a Python entry point of group `hiscli.effects`,
whose entry-point name is the effect's name, e.g. in the plug-in's pyproject.toml:

    [project.entry-points."hiscli.effects"]
    seal_leak = "my_package.seal_leak:EFFECT"

The config (`effects:`), the frequency-domain model, the virtual rig, `his simulate --effect` and the
diagnosis' candidate library all loop over `effects()`.
"""

from __future__ import annotations

import difflib
import importlib
import sys
from functools import cache
from importlib.metadata import entry_points

from hiscli.effects.base import Effect

GROUP = "hiscli.effects"
BUILTINS = ("top_mount_compliance", "valve_nonlinearity", "coulomb_friction", "gas_polytropic",
            "fluid_compliance", "structural_damping")


def _builtin(name: str) -> Effect:
    return importlib.import_module(f"hiscli.effects.{name}").EFFECT


def _plugins(known: set[str]) -> list[Effect]:
    out = []
    for ep in sorted(entry_points(group=GROUP), key=lambda e: e.name):
        try:
            eff = ep.load()
        except Exception as exc:  # a broken plug-in must not take the built-ins down with it
            print(f"his: warning: effect plug-in {ep.name!r} ({ep.value}) failed to load: "
                  f"{exc.__class__.__name__}: {exc}", file=sys.stderr)
            continue
        problem = None
        if not isinstance(eff, Effect):
            problem = f"{ep.value} is not a hiscli.effects.base.Effect"
        elif eff.name != ep.name:
            problem = f"entry point {ep.name!r} holds effect {eff.name!r} (the names must match)"
        elif eff.name in known or not eff.name.isidentifier():
            problem = f"name {eff.name!r} is taken or not an identifier"
        if problem:
            print(f"his: warning: effect plug-in skipped: {problem}", file=sys.stderr)
            continue
        known.add(eff.name)
        out.append(eff)
    return out


@cache
def effects() -> dict[str, Effect]:
    """All effects by name: the built-ins in their spec order, then plug-ins by name."""
    out = {name: _builtin(name) for name in BUILTINS}
    for eff in _plugins(set(out)):
        out[eff.name] = eff
    return out


def nearest(name: str) -> str:
    """' (did you mean X?)' for the closest known effect name, or the list of known names."""
    known = list(effects())
    close = difflib.get_close_matches(name, known, n=1, cutoff=0.5)
    return f" (did you mean {close[0]!r}?)" if close else f" (known: {', '.join(known)})"


def get(name: str) -> Effect:
    """The effect called `name`; KeyError naming the nearest known one."""
    try:
        return effects()[name]
    except KeyError:
        raise KeyError(f"unknown effect {name!r}{nearest(name)}") from None


@cache
def effects_model():
    """The pydantic model of the config's `effects:` block: one optional field per registered effect;
    an unknown name is refused with the nearest known name."""
    from pydantic import create_model, model_validator

    from hiscli.quantities import Strict

    class _Base(Strict):
        """Optional physics beyond the nominal model (specs/effects.md).  Absent means null."""

        @model_validator(mode="before")
        @classmethod
        def _known(cls, data):
            if isinstance(data, dict):
                for key in data:
                    if key not in cls.model_fields:
                        raise ValueError(f"unknown effect {key!r}{nearest(str(key))}")
            return data

    fields = {name: (eff.schema | None, None) for name, eff in effects().items()}
    # it lives in hiscli.config.schema as `Effects`: pickle finds it there (process pools, caches)
    return create_model("Effects", __base__=_Base, __module__="hiscli.config.schema", **fields)
