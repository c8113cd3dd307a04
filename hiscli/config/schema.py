"""The rig configuration schema (pydantic, strict).

Every quantity accepts a plain SI number or a unit string ("13.3 mm", "20 bar", "320 cm^3").
Unknown keys are errors (`extra="forbid"`), as are missing keys and impossible values; the loader
turns pydantic's errors into one line naming the YAML path.

Pressures are gauge pressures, as a rig engineer reads them off the gauge; the model converts to
absolute pressure where the gas law needs it.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BeforeValidator, ConfigDict, Field, GetCoreSchemaHandler, model_validator

from hiscli.config.setup import ARRANGEMENT_NAMES, ARRANGEMENTS, precharge_problem
from hiscli.quantities import (  # noqa: F401  (re-exported: the schema's quantity types)
    Bore,
    BulkModulus,
    Damping,
    Density,
    Dimensionless,
    Inertia,
    Length,
    LossCoefficient,
    Mass,
    NonNeg,
    Pos,
    Pressure,
    Stiffness,
    Strict,
    Viscosity,
    Volume,
    VolumeNonNeg,
    _q,
    _within,
)
from hiscli.units import P_ATM

Arrangement = Literal[ARRANGEMENT_NAMES]  # type: ignore[valid-type]  (the one table: config/setup.py)
HydraulicArrangement = Literal[tuple(ARRANGEMENTS)]  # type: ignore[valid-type]  (with circuits: not "none")
LineModel = Literal["distributed", "linear_friction", "lumped", "rl"]


class StiffnessLR(Strict):
    left: Stiffness
    right: Stiffness


class DampingLR(Strict):
    left: Damping = 0.0
    right: Damping = 0.0


class MassLR(Strict):
    left: Mass
    right: Mass


class Mechanics(Strict):
    """Constant mechanical parameters (the paper's Table 1)."""

    half_track: Length = Field(description="b: distance from the c.g. to each strut")
    unsprung_mass: MassLR
    unsprung_mass_without_hydraulics: MassLR | None = None
    suspension_stiffness: StiffnessLR
    suspension_damping: DampingLR = DampingLR()
    tyre_stiffness: StiffnessLR
    tyre_damping: DampingLR = DampingLR()


class MassConfig(Strict):
    """One sprung-mass configuration (the paper's Table 2)."""

    sprung_mass: Mass
    roll_inertia: Inertia
    sprung_mass_without_hydraulics: Mass | None = None
    roll_inertia_without_hydraulics: Inertia | None = None


class Fluid(Strict):
    density: Density
    viscosity: Viscosity
    bulk_modulus: BulkModulus


class Cylinder(Strict):
    """Double-acting cylinder: barrel on the wheel, rod up to the sprung mass."""

    bore: Bore
    rod: Bore
    dead_volume: VolumeNonNeg = Field(0.0, description="chamber volume at mid stroke beyond A*half_stroke")
    stroke: Annotated[float, _q("length"), NonNeg] = 0.0

    @model_validator(mode="after")
    def _rod_fits(self):
        if self.rod >= self.bore:
            raise ValueError(f"rod ({self.rod:g} m) must be thinner than the bore ({self.bore:g} m)")
        return self


class Valve(Strict):
    type: Literal["valve"]
    loss_coefficient: LossCoefficient = Field(description="k_v = Δp/q")


class Pipe(Strict):
    """Rigid steel pipe: the fluid's own bulk modulus, unless given."""

    type: Literal["pipe"]
    bore: Bore
    length: Length
    bulk_modulus: BulkModulus | None = None


class Hose(Strict):
    """Flexible hose: an effective bulk modulus (fluid plus wall compliance)."""

    type: Literal["hose"]
    bore: Bore
    length: Length
    bulk_modulus: BulkModulus


Component = Annotated[Valve | Pipe | Hose, Field(discriminator="type")]


class Accumulator(Strict):
    """Diaphragm accumulator on the junction's third port.

    The gas is charged isothermally from the precharge to the mean pressure,
    V_m = V_0 p_0 / p_m (absolute), and then behaves polytropically with index n.
    """

    shell_volume: Volume
    gas_volume: Volume = Field(description="effective gas volume at precharge, V_0")
    precharge: Pressure = Field(description="gauge precharge pressure p_0")
    polytropic_index: Annotated[float, _q("dimensionless"), Pos]
    valve: str | None = Field(None, description="name of the accumulator damper valve component, if any")

    @model_validator(mode="after")
    def _check(self):
        if self.gas_volume > self.shell_volume:
            raise ValueError(
                f"gas_volume ({self.gas_volume:g} m^3) exceeds shell_volume ({self.shell_volume:g} m^3)"
            )
        if self.precharge + P_ATM <= 0:
            raise ValueError("precharge must be above vacuum")
        if not 1.0 <= self.polytropic_index <= 1.67:
            raise ValueError(f"polytropic_index {self.polytropic_index:g} outside [1, 1.67]")
        return self


class CircuitAccumulator(Strict):
    """A circuit's own accumulator: what it has apart from the shared `hydraulics.accumulator`."""

    shell_volume: Volume | None = None
    gas_volume: Volume | None = Field(None, description="this circuit's effective gas volume at precharge")


class Branch(Strict):
    """A circuit's two branches, each an ordered list of component names from chamber to junction, and
    optionally the circuit's own accumulator (overriding the shared one's values it gives)."""

    left: list[str]
    right: list[str]
    accumulator: CircuitAccumulator | None = None

    def gas_volumes(self, shared: Accumulator) -> tuple[float, float]:
        """(shell, gas) volumes of this circuit's accumulator: its own where given, else the shared."""
        own = self.accumulator or CircuitAccumulator()
        return (own.shell_volume if own.shell_volume is not None else shared.shell_volume,
                own.gas_volume if own.gas_volume is not None else shared.gas_volume)


class Hydraulics(Strict):
    arrangement: Arrangement
    mean_pressure: Pressure = Field(description="mean system pressure, gauge")
    line_model: LineModel = "lumped"
    lumped_segments: Annotated[int, Field(ge=1, le=64)] = 1
    fluid: Fluid
    cylinder: Cylinder
    components: dict[str, Component]
    accumulator: Accumulator
    circuits: dict[Literal["A", "B"], Branch]

    @model_validator(mode="after")
    def _check(self):
        if set(self.circuits) != {"A", "B"}:
            raise ValueError("circuits must define both A and B")
        for cname, br in self.circuits.items():
            for side in ("left", "right"):
                for name in getattr(br, side):
                    if name not in self.components:
                        raise ValueError(f"circuits.{cname}.{side}: unknown component {name!r}")
            if br.accumulator is not None:
                shell, gas = br.gas_volumes(self.accumulator)
                if gas > shell:
                    raise ValueError(f"circuits.{cname}.accumulator: gas_volume ({gas:g} m^3) exceeds "
                                     f"shell_volume ({shell:g} m^3)")
        if self.accumulator.valve is not None:
            comp = self.components.get(self.accumulator.valve)
            if comp is None or comp.type != "valve":
                raise ValueError(f"accumulator.valve: {self.accumulator.valve!r} is not a valve component")
        problem = precharge_problem(self.mean_pressure, self.accumulator.precharge)
        if self.arrangement != "none" and problem:
            raise ValueError(problem)
        return self


class EffectsBlock:
    """The type of the `effects:` block: one optional field per registered effect (built-ins and plug-ins,
    `hiscli.effects.registry.effects_model`).  The registry is consulted when a config is first validated
    (`RigConfig` defers its schema to then), not when the schema is imported: importing the config loads
    no effect module nor plug-in."""

    @staticmethod
    def model():
        from hiscli.effects.registry import effects_model

        return effects_model()

    @classmethod
    def __get_pydantic_core_schema__(cls, source: Any, handler: GetCoreSchemaHandler):
        return handler(cls.model())


def __getattr__(name: str):
    """`Effects`: the model of the `effects:` block, made on first use (pickle finds it here)."""
    if name == "Effects":
        return EffectsBlock.model()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _flat(v, prefix: str = ""):
    """`uncertain:` with nested mappings (as `--set uncertain.a.b=...` makes them) as dotted keys."""
    if not isinstance(v, dict):
        return v
    out = {}
    for k, x in v.items():
        key = f"{prefix}{k}"
        out.update(_flat(x, key + ".") if isinstance(x, dict) else {key: x})
    return out


class RigConfig(Strict):
    """A whole rig: mechanics, mass configurations, hydraulics, optional effects, and the values a lab
    may have got wrong (`uncertain`: dotted key -> range, checked by `hiscli.config.uncertain`)."""

    model_config = ConfigDict(**Strict.model_config, defer_build=True)  # built when first used: EffectsBlock

    name: str
    synthetic: bool = False
    mechanics: Mechanics
    mass_configs: dict[int, MassConfig]
    hydraulics: Hydraulics
    effects: EffectsBlock = Field(default_factory=lambda: EffectsBlock.model()())
    uncertain: Annotated[dict[str, str], BeforeValidator(_flat)] = {}

    @model_validator(mode="after")
    def _check(self):
        if not self.mass_configs:
            raise ValueError("mass_configs must hold at least one configuration")
        return self


# --- plausibility: numbers a half-car rig can have, checked where a user's config is loaded -------------
# The ranges above only keep the model computable.  These catch a slip, a 10× one above all (a decimal
# comma read as a thousands separator, mm for cm): each range holds the rig of record (docs/specs/
# rig-of-record.md) and the vehicles the method is for, but not the rig of record's values ×10 or ÷10.
# They are not in the schema itself, so a fit may try values outside them on its way to a result.
# (path, value, low, high, unit shown, scale to that unit, refuse (else warn), reason)

def _plausible_rows(cfg: RigConfig):
    me, h = cfg.mechanics, cfg.hydraulics
    cyl = h.cylinder
    # a strut cylinder: the record's 30.1 mm, vehicle struts 20-80 mm; 3 mm or 301 mm is no strut
    yield ("hydraulics.cylinder.bore", cyl.bore, 5e-3, 0.2, "mm", 1e3, True,
           "strut cylinder bores are 5-200 mm")
    # the record's rod is 10.4 mm (÷10: 1 mm; ×10 is wider than the bore, refused above)
    yield "hydraulics.cylinder.rod", cyl.rod, 2e-3, 0.15, "mm", 1e3, True, "piston rods are 2-150 mm"
    for name, c in h.components.items():
        if c.type in ("pipe", "hose"):
            # suspension lines are 1/8-2 inch (3-50 mm); the record's 12.7/13.3 mm ×10 or ÷10 fall outside
            yield (f"hydraulics.components.{name}.bore", c.bore, 2e-3, 0.05, "mm", 1e3, True,
                   "hydraulic lines are 2-50 mm in bore")
            # a line runs from a strut to the junction, about half a track plus routing (record: 0.3-0.5 m,
            # so 10× is 3-5 m and ÷10 is 3-5 cm)
            yield (f"hydraulics.components.{name}.length", c.length, 0.1, 2.5, "m", 1.0, False,
                   "a half-car's lines are 0.1-2.5 m long")
    # half of a vehicle's track (1.2-2.2 m); the record's 0.75 m ×10 or ÷10 is no vehicle
    yield "mechanics.half_track", me.half_track, 0.4, 1.2, "m", 1.0, False, "half tracks are 0.4-1.2 m"
    unsprung_ok = True
    for side in ("left", "right"):
        m = getattr(me.unsprung_mass, side)
        # a wheel, hub and strut: 10-300 kg per corner (record 51.1 kg)
        unsprung_ok &= 10.0 <= m <= 300.0
        yield f"mechanics.unsprung_mass.{side}", m, 10.0, 300.0, "kg", 1.0, False, \
            "unsprung masses are 10-300 kg per wheel"
    for n, mc in cfg.mass_configs.items():
        # half a vehicle body: 150-5000 kg (record 599.6-648.8 kg)
        yield f"mass_configs.{n}.sprung_mass", mc.sprung_mass, 150.0, 5000.0, "kg", 1.0, False, \
            "half-car sprung masses are 150-5000 kg"
        if not 150.0 <= mc.sprung_mass <= 5000.0:
            continue  # the ratios below would only repeat that
        if unsprung_ok:
            # unsprung over the sprung mass per wheel: 0.04-0.6 for road vehicles (record 0.16-0.17);
            # catches a 10× slip the ranges above let through on another rig
            ratio = max(me.unsprung_mass.left, me.unsprung_mass.right) / (mc.sprung_mass / 2)
            yield (f"mass_configs.{n}.sprung_mass", ratio, 0.04, 0.6, "", 1.0, False,
                   f"an unsprung mass over half the sprung mass is {ratio:.3g}; road vehicles have 0.04-0.6")
        if not 0.4 <= me.half_track <= 1.2:
            continue
        # roll radius of gyration over the half track: 0.4-2 (record 0.66-0.98); inertia ×10 gives 2-3
        r = (mc.roll_inertia / mc.sprung_mass) ** 0.5 / me.half_track
        yield (f"mass_configs.{n}.roll_inertia", r, 0.4, 2.0, "", 1.0, False,
               f"the roll radius of gyration is {r:.3g} half tracks; bodies have 0.4-2")


def plausibility(cfg: RigConfig) -> tuple[list[tuple[str, str]], list[tuple[str, str]]]:
    """(refused, warned): `(YAML path, what)` for each value outside its plausible range (a 10× slip?)."""
    refused, warned = [], []
    for path, v, lo, hi, unit, scale, refuse, why in _plausible_rows(cfg):
        if lo <= v <= hi:
            continue
        if unit:
            what = f"{v * scale:.4g} {unit} is implausible ({why}; a slip of 10×?)"
        else:
            what = f"implausible: {why} (a slip of 10×?)"
        (refused if refuse else warned).append((path, what))
    return refused, warned
