"""Build the frequency-domain model of one rig setup from a validated config.

The config is resolved to SI once, by `hiscli.config.setup.resolve_setup_si` (shared with the virtual rig);
here those quantities become the model's matrices and two-ports."""

from __future__ import annotations

from hiscli.config.schema import RigConfig
from hiscli.config.setup import HydraulicsSI, SetupSI, resolve_setup_si
from hiscli.effects.base import FDElement
from hiscli.effects.registry import effects as registered_effects
from hiscli.model.halfcar import HalfCar
from hiscli.model.hydraulics import FluidProps
from hiscli.model.mechanics import Mechanics
from hiscli.model.system import AccumulatorSpec, HydraulicSystem


def mechanics_from_setup(si: SetupSI) -> Mechanics:
    return Mechanics.build(
        unsprung=si.unsprung_mass, sprung_mass=si.sprung_mass, roll_inertia=si.roll_inertia,
        half_track=si.half_track, k_s=si.suspension_stiffness, c_s=si.suspension_damping,
        k_t=si.tyre_stiffness, c_t=si.tyre_damping,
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


def hydraulics_from_setup(h: HydraulicsSI, elements: tuple[FDElement, ...] = ()) -> HydraulicSystem:
    """The two circuits as two-port specs; the effects' `hydraulics` hooks (`elements`) applied in turn."""
    accumulator = AccumulatorSpec(
        gas_volume=h.gas_volume, precharge_abs=h.precharge_abs, mean_pressure_abs=h.mean_pressure_abs,
        polytropic_index=h.polytropic_index, valve_loss=h.accumulator_valve_loss,
    )
    system = HydraulicSystem(fluid=FluidProps(h.density, h.viscosity, h.bulk_modulus), areas=h.areas,
                             chamber_volumes=h.chamber_volumes, arrangement=h.arrangement,
                             circuits=h.branches, accumulator=accumulator, line_model=h.line_model,
                             segments=h.segments, circuit_gas_volume=dict(h.circuit_gas_volume))
    for el in elements:
        if el.hydraulics is not None:
            system = el.hydraulics(system)
    return system


def halfcar_from_config(cfg: RigConfig, mass_config: int, arrangement: str | None = None,
                        mean_pressure: float | None = None, pressure_source: str = "--pressure") -> HalfCar:
    """The linear model of one setup.  `arrangement`/`mean_pressure` (gauge Pa) override the config;
    `pressure_source` names where that pressure came from, should it be unusable."""
    si = resolve_setup_si(cfg, mass_config, arrangement, mean_pressure, pressure_source)
    elements = fd_elements(cfg)
    hyd = hydraulics_from_setup(si.hydraulics, elements) if si.hydraulic else None
    label = {"mass_config": mass_config, "arrangement": si.arrangement, "mean_pressure_Pa": si.mean_pressure}
    mech = mechanics_from_setup(si)
    for el in elements:
        if el.mechanics is not None:
            mech = el.mechanics(mech)
    return HalfCar(mech=mech, hyd=hyd, elements=elements, label=label)
