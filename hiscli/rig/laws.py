"""The effects' rig laws: a config's effects with `--effect` overrides merged on top, each effect's `RigLaw`,
and the laws combined on the rig's hook points (`hiscli.rig.equations`, "Effects")."""

from __future__ import annotations

from typing import TYPE_CHECKING

from hiscli.config.schema import Effects, RigConfig
from hiscli.effects.base import RigLaw
from hiscli.effects.registry import effects as registered_effects
from hiscli.effects.registry import nearest
from hiscli.errors import InputError

if TYPE_CHECKING:
    from hiscli.rig.physical import RigOptions


def merge_effects(base: Effects, overrides: dict | None) -> Effects:
    """`base` with `overrides` {name: {param: value} | None} merged on top, validated by the schema.

    None removes an effect.  Unknown names/parameters or impossible values raise InputError('--effect').
    """
    if not overrides:
        return base
    from pydantic import ValidationError

    known = registered_effects()
    merged = base.model_dump(exclude_none=True)
    for name, params in overrides.items():
        if name not in known:
            raise InputError("--effect", f"unknown effect {name!r}{nearest(name)}")
        if params is None:
            merged.pop(name, None)
            continue
        if not isinstance(params, dict):
            raise InputError("--effect", f"{name}: parameters must be a mapping, got {params!r}")
        cls = known[name].schema
        for p in params:
            if p not in cls.model_fields:
                raise InputError("--effect", f"{name}: unknown parameter {p!r} "
                                 f"(parameters: {', '.join(cls.model_fields)})")
        merged[name] = {**merged.get(name, {}), **params}
    try:
        out = Effects.model_validate(merged)
    except ValidationError as err:
        e = err.errors()[0]
        where = ".".join(str(x) for x in e["loc"])
        raise InputError("--effect", f"{where}: {e['msg']}") from None
    return out


def combine_laws(laws: dict[str, RigLaw]) -> RigLaw:
    """The effects' rig laws on one set of hook points.  Friction forces add and bypasses accumulate; a
    hook that holds one law (mount, valve law, gas process, bulk modulus) refuses a second."""
    added = ("strut_friction", "strut_damping", "suspension_damping", "tyre_damping")
    out: dict = {**dict.fromkeys(added, 0.0), "chamber_bypass": ()}
    owner: dict[str, str] = {}
    single = {"mount": None, "valve_excess": None, "gas_index": None, "bulk_modulus": None,
              "strut_friction_law": None}
    tied = {"valve_excess": ("valve_slope",), "gas_index": ("gas_thermal_time_constant", "gas_thermal_law"),
            "mount": ("mount_mass",)}
    for name, law in laws.items():
        for hook in added:
            out[hook] += getattr(law, hook)
        out["chamber_bypass"] += tuple(law.chamber_bypass)
        for hook, empty in single.items():
            if getattr(law, hook) is empty:
                continue
            if hook in owner:
                raise InputError("--effect", f"{name} and {owner[hook]} both set the rig's "
                                 f"{hook.split('_')[0]} law; combine them in one effect")
            owner[hook] = name
            out[hook] = getattr(law, hook)
            for t in tied.get(hook, ()):
                out[t] = getattr(law, t)
    return RigLaw(**out)


def effect_laws(cfg: RigConfig, fx: Effects, options: RigOptions, extra: dict[str, RigLaw] | None = None
                ) -> RigLaw:
    """The rig laws of the effects in `fx` and the `extra` laws (name -> RigLaw: laws that no effect of
    the library holds, e.g. a reviewer's in benchmarks/outside_laws.py), combined."""
    laws = dict(extra or {})
    for name, eff in registered_effects().items():
        params = getattr(fx, name, None)
        if params is not None:
            law = eff.rig_law(params, cfg, options)
            if law is not None:
                laws[name] = law
    return combine_laws(laws)
