"""The parsing and checking of the commands' options, shared by `hiscli.api` and the CLI (which re-exports
them), so names and meanings stay consistent."""

from __future__ import annotations

from pathlib import Path

from hiscli.config.setup import check_mass_config, check_precharge
from hiscli.errors import InputError
from hiscli.units import parse_quantity


def parse_pressure(text: str, option: str = "--pressure") -> float:
    try:
        return parse_quantity(text, "pressure")
    except ValueError as exc:
        raise InputError(option, str(exc)) from None


def setup_from_options(cfg, mass_config, arrangement, pressures) -> tuple[int, str, list[float]]:
    """(mass config, arrangement, [gauge Pa]) from `setup_options`, the config's where not given; checked
    as `hiscli.config.setup` checks them (the SI quantities themselves come from `resolve_setup_si`)."""
    mc = mass_config if mass_config is not None else min(cfg.mass_configs)
    check_mass_config(cfg, mc)
    arr = arrangement or cfg.hydraulics.arrangement
    ps = [parse_pressure(p) for p in pressures] or [cfg.hydraulics.mean_pressure]
    if arr != "none":
        for p in ps:
            check_precharge(cfg, p)
    return mc, arr, ps


def parse_kv(text: str) -> float:
    try:
        value = parse_quantity(text, "loss_coefficient")
    except ValueError as exc:
        raise InputError("--kv", str(exc)) from None
    if value <= 0:
        raise InputError("--kv", "must be positive")
    return value


def parse_free(cfg, text: str | None, kv_always_free: bool = False) -> list:
    """`--free a.b,c.d` -> Params starting at the config's values, bounded within a factor 10.

    With `kv_always_free` (fit-forced, where k_v is fitted anyway) a k_v in the list is dropped."""
    from hiscli.fitting.params import Param, get_param

    if not text:
        return []
    out = []
    for name in (n.strip() for n in text.split(",")):
        if not name:
            continue
        if name in ("k_v", "k_v_cyl") and kv_always_free:
            continue
        v = get_param(cfg, name)
        if v > 0:
            out.append(Param(name, v, v / 10.0, v * 10.0, scale=v))
        else:
            big = name == "k_v_acc"
            out.append(Param(name, v, 0.0, 1e13 if big else 1.0, scale=1e9 if big else 1.0))
    return out


def read_any_recording(path: Path, kind: str):
    """Read an HDF5 recording and check its kind."""
    from hiscli.io.recording import read_recording

    rec = read_recording(path)
    if rec.kind != kind:
        raise InputError(str(path), f"is a {rec.kind} recording; this command needs {kind}")
    return rec
