"""Build the frequency-domain model of one rig setup from a validated config."""

from __future__ import annotations

import numpy as np

from hiscli.config.schema import Hose, Pipe, RigConfig, Valve
from hiscli.effects.base import FDElement
from hiscli.effects.registry import effects as registered_effects
from hiscli.errors import InputError
from hiscli.model.halfcar import HalfCar
from hiscli.model.hydraulics import FluidProps
from hiscli.model.mechanics import Mechanics, chamber_areas
from hiscli.model.system import AccumulatorSpec, HydraulicSystem, LineSpec, ValveSpec
from hiscli.units import gauge_to_absolute


def mechanics_from_config(cfg: RigConfig, mass_config: int, with_hydraulics: bool = True) -> Mechanics:
    if mass_config not in cfg.mass_configs:
        raise InputError("--mass-config", f"mass config {mass_config} is not in the config "
                         f"(has {sorted(cfg.mass_configs)})")
    mc = cfg.mass_configs[mass_config]
    me = cfg.mechanics
    unsprung = me.unsprung_mass
    sprung, inertia = mc.sprung_mass, mc.roll_inertia
    if not with_hydraulics:
        unsprung = me.unsprung_mass_without_hydraulics or unsprung
        sprung = mc.sprung_mass_without_hydraulics or sprung
        inertia = mc.roll_inertia_without_hydraulics or inertia
    return Mechanics.build(
        unsprung=(unsprung.left, unsprung.right), sprung_mass=sprung, roll_inertia=inertia,
        half_track=me.half_track,
        k_s=(me.suspension_stiffness.left, me.suspension_stiffness.right),
        c_s=(me.suspension_damping.left, me.suspension_damping.right),
        k_t=(me.tyre_stiffness.left, me.tyre_stiffness.right),
        c_t=(me.tyre_damping.left, me.tyre_damping.right),
    )


def fd_elements(cfg: RigConfig) -> tuple[FDElement, ...]:
    """The frequency-domain elements of the effects the config holds, in registry order."""
    out = []
    for name, eff in registered_effects().items():
        params = getattr(cfg.effects, name, None)
        if params is not None:
            el = eff.fd_element(params, cfg)
            if el is not None:
                out.append(el)
    return tuple(out)


def hydraulics_from_config(cfg: RigConfig, arrangement: str, mean_pressure: float,
                           pressure_source: str = "--pressure",
                           elements: tuple[FDElement, ...] | None = None) -> HydraulicSystem:
    """The two circuits at `mean_pressure` (gauge Pa); `pressure_source` (the option or the recording that
    gave it) is named when the pressure is at or below the precharge.  The effects' `hydraulics` hooks
    (`elements`, default: the config's) are applied in turn."""
    h = cfg.hydraulics
    acc = h.accumulator
    if mean_pressure <= acc.precharge:
        raise InputError(pressure_source, f"mean pressure {mean_pressure / 1e5:g} bar is at or below the "
                         f"accumulator precharge {acc.precharge / 1e5:g} bar (diaphragm bottomed)")
    fluid = FluidProps(h.fluid.density, h.fluid.viscosity, h.fluid.bulk_modulus)

    def spec(name: str):
        c = h.components[name]
        if isinstance(c, Valve):
            return ValveSpec(name, c.loss_coefficient)
        if isinstance(c, Pipe):
            return LineSpec(name, c.bore, c.length, c.bulk_modulus)
        if isinstance(c, Hose):
            return LineSpec(name, c.bore, c.length, c.bulk_modulus)
        raise TypeError(name)

    circuits = {k: (tuple(map(spec, b.left)), tuple(map(spec, b.right))) for k, b in h.circuits.items()}
    areas = chamber_areas(h.cylinder.bore, h.cylinder.rod)
    volumes = h.cylinder.dead_volume + areas * h.cylinder.stroke / 2.0
    valve_loss = h.components[acc.valve].loss_coefficient if acc.valve else 0.0
    accumulator = AccumulatorSpec(
        gas_volume=acc.gas_volume, precharge_abs=gauge_to_absolute(acc.precharge),
        mean_pressure_abs=gauge_to_absolute(mean_pressure),
        polytropic_index=acc.polytropic_index, valve_loss=valve_loss,
    )
    system = HydraulicSystem(fluid=fluid, areas=areas, chamber_volumes=np.asarray(volumes, dtype=float),
                             arrangement=arrangement, circuits=circuits, accumulator=accumulator,
                             line_model=h.line_model, segments=h.lumped_segments)
    for el in fd_elements(cfg) if elements is None else elements:
        if el.hydraulics is not None:
            system = el.hydraulics(system)
    return system


def halfcar_from_config(cfg: RigConfig, mass_config: int, arrangement: str | None = None,
                        mean_pressure: float | None = None, pressure_source: str = "--pressure") -> HalfCar:
    """The linear model of one setup.  `arrangement`/`mean_pressure` (gauge Pa) override the config;
    `pressure_source` names where that pressure came from, should it be unusable."""
    arrangement = arrangement or cfg.hydraulics.arrangement
    p = cfg.hydraulics.mean_pressure if mean_pressure is None else mean_pressure
    with_h = arrangement != "none"
    mech = mechanics_from_config(cfg, mass_config, with_hydraulics=with_h)
    elements = fd_elements(cfg)
    hyd = hydraulics_from_config(cfg, arrangement, p, pressure_source, elements) if with_h else None
    label = {"mass_config": mass_config, "arrangement": arrangement, "mean_pressure_Pa": p if with_h else 0.0}
    return HalfCar(mech=mech, hyd=hyd, elements=elements, label=label)
