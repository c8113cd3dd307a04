"""The vehicle topology config: any number of wheel stations and HIS circuits (pydantic, strict).

A vehicle config is recognised by its top-level key `stations:` (`is_vehicle_config`); the half-car rig
config (`RigConfig`) stays as it is.  Quantities take unit strings or plain SI numbers, as in the rig
config, and pressures are gauge.  Layout:

    name, fluid, line_model, lumped_segments
    body:       mass, cg {x, y}, roll_inertia, pitch_inertia (absent: no pitch DOF, as on a roll rig)
    cylinders:  {name: {bore, rod, dead_volume, stroke}}
    stations:   {name: {x, y, unsprung_mass, tyre {stiffness, damping}, spring {stiffness, damping},
                        strut {cylinder}}}
    components: {name: valve | pipe | hose}              (as in the rig config)
    circuits:   {name: {mean_pressure, accumulator {...}, branches: [{chamber: "fl.bore",
                                                                     elements: [component names]}]}}
    effects:    the rig config's block (`schema.EffectsBlock`), in its vehicle forms: every strut or
                circuit alike; honoured by `his simulate` and `his diagnose`, refused by the linear
                commands (`refuse_effects`)

Positions x (forward) and y (left) are in any frame; the model uses them relative to the c.g.  Each strut
has two chambers, `<station>.bore` and `<station>.annulus`; a chamber in no circuit is vented (no
pressure).  Each circuit's branches run from their chamber through their elements to one junction,
which carries the circuit's accumulator.  Errors name the YAML key, one line each, as the rig config's.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Annotated

from pydantic import BeforeValidator, ConfigDict, Field, ValidationError

from hiscli.config.load import apply_overrides, problems_error, read_yaml, validation_problems
from hiscli.config.schema import (
    Accumulator,
    Component,
    Cylinder,
    EffectsBlock,
    Fluid,
    LineModel,
    Pressure,
    _flat,
)
from hiscli.errors import InputError
from hiscli.quantities import Damping, Inertia, Mass, Stiffness, Strict, _q

CHAMBER_ROLES = ("bore", "annulus")

Position = Annotated[float, _q("length"), Field(ge=-50.0, le=50.0)]


class Point(Strict):
    x: Position = 0.0
    y: Position = 0.0


class Body(Strict):
    """The sprung mass, rigid: bounce at the c.g., roll about x and (if `pitch_inertia`) pitch about y."""

    mass: Mass
    cg: Point = Point()
    roll_inertia: Inertia
    pitch_inertia: Inertia | None = None


class SpringDamper(Strict):
    stiffness: Stiffness
    damping: Damping = 0.0


class Strut(Strict):
    """A double-acting cylinder: barrel on the wheel, rod up to the body (compression empties the bore)."""

    cylinder: str


class Station(Strict):
    """A wheel station: position, unsprung mass, tyre, spring (parallel to the strut) and strut."""

    x: Position
    y: Position
    unsprung_mass: Mass
    tyre: SpringDamper
    spring: SpringDamper
    strut: Strut | None = None


class BranchSpec(Strict):
    chamber: str = Field(description="<station>.bore or <station>.annulus")
    elements: list[str] = Field(default_factory=list, description="component names, chamber to junction")


class Circuit(Strict):
    """Branches meeting at one junction, which carries the circuit's accumulator (its gas spring)."""

    mean_pressure: Pressure = Field(description="mean pressure of this circuit, gauge")
    accumulator: Accumulator | None = None
    branches: list[BranchSpec]


class VehicleConfig(Strict):
    model_config = ConfigDict(**Strict.model_config, defer_build=True)  # built when first used: EffectsBlock

    name: str
    synthetic: bool = False
    line_model: LineModel = "lumped"
    lumped_segments: Annotated[int, Field(ge=1, le=64)] = 1
    fluid: Fluid
    body: Body
    cylinders: dict[str, Cylinder] = Field(default_factory=dict)
    stations: dict[str, Station]
    components: dict[str, Component] = Field(default_factory=dict)
    circuits: dict[str, Circuit] = Field(default_factory=dict)
    # the values a lab may have got wrong (dotted key -> range, `hiscli.config.uncertain`), as a rig config's
    uncertain: Annotated[dict[str, str], BeforeValidator(_flat)] = {}
    # optional physics beyond the nominal model, the rig config's `effects:` block (null: absent)
    effects: EffectsBlock = Field(default_factory=lambda: EffectsBlock.model()())


def config_effects(cfg: VehicleConfig) -> dict[str, dict]:
    """The config's effects that are set: {name: {param: SI value}} (null parameters left out)."""
    return {n: {k: x for k, x in p.items() if x is not None}
            for n, p in cfg.effects.model_dump().items() if p is not None}


def refuse_effects(cfg: VehicleConfig, source: str, command: str) -> None:
    """A command that cannot honour a vehicle config's `effects:` says so, in one line (never ignores it)."""
    names = list(config_effects(cfg))
    if names:
        raise InputError(f"{source}: effects.{names[0]}", f"{command} on a vehicle config does not take its "
                         f"effects: block yet ({', '.join(names)}; his simulate and his diagnose do): "
                         "remove the block or use the config without it")


def topology_problems(cfg: VehicleConfig) -> list[tuple[str, str]]:
    """Every topology error as `(YAML path, what)`: strutless stations, unknown names, chambers in two
    circuits, circuits without a gas spring or with their mean pressure at or below the precharge."""
    out: list[tuple[str, str]] = []
    if not cfg.stations:
        out.append(("stations", "a vehicle needs at least one wheel station"))
    else:  # the body's roll (and pitch, if it has one) must rest on stations apart
        ys = {st.y for st in cfg.stations.values()}
        xs = {st.x for st in cfg.stations.values()}
        if len(ys) < 2:
            out.append(("stations", "all stations have the same y: nothing supports the body in roll"))
        if cfg.body.pitch_inertia is not None and len(xs) < 2:
            out.append(("body.pitch_inertia", "all stations have the same x: nothing supports the body in "
                        "pitch (leave pitch_inertia out for a roll-plane vehicle)"))
    for name, st in cfg.stations.items():
        if st.strut is None:
            out.append((f"stations.{name}.strut", "a wheel station needs a strut (strut: {cylinder: ...})"))
        elif st.strut.cylinder not in cfg.cylinders:
            out.append((f"stations.{name}.strut.cylinder", f"unknown cylinder {st.strut.cylinder!r}"
                        f" (cylinders: {', '.join(cfg.cylinders) or 'none'})"))
    owner: dict[str, str] = {}
    for cname, c in cfg.circuits.items():
        where = f"circuits.{cname}"
        if c.accumulator is None:
            out.append((f"{where}.accumulator", "a circuit needs a gas spring (an accumulator); "
                        "without one it locks the struts"))
        else:
            v = c.accumulator.valve
            if v is not None and getattr(cfg.components.get(v), "type", None) != "valve":
                out.append((f"{where}.accumulator.valve", f"{v!r} is not a valve component"))
            if c.mean_pressure <= c.accumulator.precharge:
                out.append((f"{where}.mean_pressure",
                            f"{c.mean_pressure / 1e5:g} bar gauge is at or below the accumulator precharge "
                            f"({c.accumulator.precharge / 1e5:g} bar): the diaphragm is bottomed"))
        if not c.branches:
            out.append((f"{where}.branches", "a circuit needs at least one branch"))
        for i, br in enumerate(c.branches):
            bw = f"{where}.branches.{i}"
            station, _, role = br.chamber.partition(".")
            st = cfg.stations.get(station)
            if st is None or role not in CHAMBER_ROLES:
                out.append((f"{bw}.chamber", f"unknown chamber {br.chamber!r} (expected <station>.bore or "
                            f"<station>.annulus; stations: {', '.join(cfg.stations)})"))
            elif st.strut is None:
                pass  # the station's missing strut is reported once, above
            elif br.chamber in owner:
                out.append((f"{bw}.chamber", f"{br.chamber} is already in circuit {owner[br.chamber]!r}; "
                            "a chamber belongs to one circuit"))
            else:
                owner[br.chamber] = cname
            for j, el in enumerate(br.elements):
                if el not in cfg.components:
                    out.append((f"{bw}.elements.{j}", f"unknown component {el!r}"
                                f" (components: {', '.join(cfg.components) or 'none'})"))
    return out


def is_vehicle_config(path: str | Path) -> bool:
    """True if the YAML file at `path` is a vehicle topology config (it has a top-level `stations:`)."""
    return "stations" in read_yaml(Path(path))


def validate_vehicle(data: dict, source: str, overridden: Iterable[str] = ()) -> VehicleConfig:
    """Validate a mapping as a VehicleConfig; raise InputError naming every bad key (one line each)."""
    sets = [p.strip() for p in overridden]

    def mark(path: str, what: str) -> tuple[str, str]:
        hit = any(path == s or path.startswith(s + ".") or s.startswith(path + ".") for s in sets)
        return path, what + (" (from --set)" if hit else "")

    try:
        cfg = VehicleConfig.model_validate(data)
    except ValidationError as err:
        raise problems_error(source, [mark(*pw) for pw in validation_problems(err, data, VehicleConfig)]) \
            from None
    problems = topology_problems(cfg)
    if not problems and cfg.uncertain:
        from hiscli.config.uncertain import problems as uncertain_problems

        problems = uncertain_problems(cfg)
    if problems:
        raise problems_error(source, [mark(*pw) for pw in problems])
    return cfg


def load_vehicle_config(path: str | Path, overrides: Iterable[str] = ()) -> VehicleConfig:
    """Read a vehicle config, apply `--set` overrides, validate it and check its topology."""
    overrides = list(overrides)
    data = read_yaml(Path(path))
    if "stations" not in data:
        raise InputError(str(path), "is not a vehicle config (no top-level `stations:`)")
    data = apply_overrides(data, overrides)
    return validate_vehicle(data, str(path), [o.split("=", 1)[0] for o in overrides if "=" in o])


def vehicle_config_to_si_dict(cfg: VehicleConfig) -> dict:
    return cfg.model_dump(mode="json", exclude_none=True)
