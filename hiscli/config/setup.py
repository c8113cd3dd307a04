r"""One rig setup in SI: the config plus a setup (mass config, arrangement, mean pressure) resolved once.

Both the frequency-domain model (`hiscli.model.build`) and the virtual rig (`hiscli.rig.equations`) start
from `resolve_setup_si`; each then writes its own physics on these quantities (the rig never imports the
model, so it can check it).  What is here is translation only:

- masses and inertias, with or without the hydraulics fitted (arrangement "none");
- springs and dampers per side, tyres, the half track b;
- the chambers (rig of record: 1 left annulus, 2 left bore, 3 right annulus, 4 right bore, indices 0–3):
  areas A_a = π(d² − d_r²)/4, A_p = π d²/4, mean volumes V_i = V_dead + A_i l_stroke/2;
- each circuit's chambers in the arrangement (`ARRANGEMENTS`) and its branches' lines and valves;
- the accumulator: absolute pressures p_0, p_m and the isothermal charge V_m = V_0 p_0/p_m; a circuit may
  have its own gas volume V_0 (`circuits.B.accumulator.gas_volume`), else the shared one's.

The arrangement table and the precharge check live here only.  Nothing here imports the schema at run time,
so the schema can use them too.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING

import numpy as np

from hiscli.errors import InputError
from hiscli.frf import CHANNELS
from hiscli.units import P_ATM

if TYPE_CHECKING:
    from hiscli.config.schema import RigConfig

# chambers (indices 0–3) of each circuit in each arrangement: (left chamber, right chamber)
ARRANGEMENTS: dict[str, dict[str, tuple[int, int]]] = {
    "anti-oppositional": {"A": (0, 3), "B": (1, 2)},
    "anti-synchronous": {"A": (0, 2), "B": (1, 3)},
}
ARRANGEMENT_NAMES: tuple[str, ...] = (*ARRANGEMENTS, "none")
ABBREVIATIONS = {"anti-oppositional": "ao", "anti-synchronous": "as"}  # in folder and file names
CIRCUITS = ("A", "B")
# strut compressions (left, right) -> chamber outflows per unit area, chambers 1..4: annulus fills (−), bore
# empties (+); the model's and the rig's S
S_CHAMBERS = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])
OUTPUTS = CHANNELS  # the transmissibilities' outputs, against the driven left wheel (`hiscli.frf`)
RESPONSES = ("wheel_left", *OUTPUTS)  # the half-car's coordinates, model and measured
SPRUNG_SENSOR_OFFSET_M = 0.6  # m, the rig of record's sprung sensors from the centre line: the virtual rig's
# default, and the typical offset a declared `uncertain: sprung_sensor_offset` range is checked on


def precharge_problem(mean_pressure: float, precharge: float) -> str | None:
    """Why a mean pressure (gauge Pa) cannot charge the accumulator, or None when it can."""
    if mean_pressure > precharge:
        return None
    return (f"mean pressure {mean_pressure / 1e5:g} bar gauge is at or below the accumulator precharge "
            f"{precharge / 1e5:g} bar gauge (diaphragm bottomed)")


def check_precharge(cfg: RigConfig, mean_pressure: float, source: str = "--pressure") -> None:
    """InputError(`source`) when `mean_pressure` (gauge Pa) is at or below the config's precharge."""
    problem = precharge_problem(mean_pressure, cfg.hydraulics.accumulator.precharge)
    if problem:
        raise InputError(source, problem)


def check_mass_config(cfg: RigConfig, mass_config: int, source: str = "--mass-config") -> None:
    if mass_config not in cfg.mass_configs:
        raise InputError(source, f"mass config {mass_config} is not in the config "
                                 f"(has {sorted(cfg.mass_configs)})")


def mass_config_source(pressure_source: str) -> str:
    """Where the mass config came from, beside the pressure: the option (`--mass-config`), the sibling key
    (`setup.pressure` -> `setup.mass_config`), or the file's `mass_config` (a recording or a modal table)."""
    if pressure_source.startswith("--"):
        return "--mass-config"
    if pressure_source.endswith(".pressure"):
        return pressure_source[: -len("pressure")] + "mass_config"
    return f"{pressure_source}: mass_config"


def check_arrangement(arrangement: str, source: str = "--arrangement") -> None:
    if arrangement not in ARRANGEMENT_NAMES:
        raise InputError(source, f"unknown arrangement {arrangement!r} "
                                 f"(one of {', '.join(ARRANGEMENT_NAMES)})")


def chamber_areas(bore: float, rod: float) -> np.ndarray:
    """A = diag(A1..A4) as a vector: annulus, bore, annulus, bore (chambers 1–4)."""
    a_p = np.pi * bore**2 / 4.0
    a_a = np.pi * (bore**2 - rod**2) / 4.0
    return np.array([a_a, a_p, a_a, a_p])


# --- plain data -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LineSpec:
    name: str
    bore: float
    length: float
    bulk_modulus: float | None  # None: the fluid's own (rigid pipe)


@dataclass(frozen=True)
class ValveSpec:
    name: str
    loss_coefficient: float


Branch = tuple[LineSpec | ValveSpec, ...]  # from a chamber to the junction, in order


@dataclass(frozen=True, eq=False)
class HydraulicsSI:
    """The two circuits of one setup, SI (pressures absolute where marked)."""

    arrangement: str
    density: float
    viscosity: float
    bulk_modulus: float
    areas: np.ndarray  # (4,) piston areas of chambers 1–4
    chamber_volumes: np.ndarray  # (4,) mean chamber volumes
    circuits: dict[str, tuple[int, int]]  # circuit -> (left chamber, right chamber)
    branches: dict[str, tuple[Branch, Branch]]  # circuit -> (left branch, right branch)
    gas_volume: float  # V_0 at the precharge
    precharge_abs: float
    mean_pressure_abs: float
    polytropic_index: float
    accumulator_valve_loss: float  # k_v of the accumulator's damper valve (0: none)
    line_model: str
    segments: int
    circuit_gas_volume: dict[str, float] = field(default_factory=dict)  # circuits with their own V_0

    @property
    def mean_gas_volume(self) -> float:
        """Isothermal charging V_m = V_0 p_0/p_m (absolute), of the shared accumulator."""
        return self.gas_volume * self.precharge_abs / self.mean_pressure_abs

    def gas_volumes(self) -> tuple[float, float]:
        """V_0 of circuits A and B: a circuit's own accumulator where the config gives one."""
        return tuple(self.circuit_gas_volume.get(c, self.gas_volume) for c in CIRCUITS)

    def chamber_branches(self) -> list[Branch]:
        """The branch of each chamber 0..3."""
        out: list[Branch] = [(), (), (), ()]
        for name, (a, b) in self.circuits.items():
            out[a], out[b] = self.branches[name]
        return out


@dataclass(frozen=True, eq=False)
class MechanicsSI:
    """The setup's name and its mechanics, SI (the fields both `SetupSI` and the rig's `Setup` carry)."""

    arrangement: str
    mass_config: int
    mean_pressure: float  # gauge Pa (0 when arrangement is none)
    half_track: float
    unsprung_mass: tuple[float, float]
    sprung_mass: float
    roll_inertia: float
    suspension_stiffness: tuple[float, float]
    suspension_damping: tuple[float, float]
    tyre_stiffness: tuple[float, float]
    tyre_damping: tuple[float, float]

    def mechanics(self) -> dict:
        """These fields by name (to build a setup that extends them)."""
        return {f.name: getattr(self, f.name) for f in fields(MechanicsSI)}


@dataclass(frozen=True, eq=False)
class SetupSI(MechanicsSI):
    """One setup of the rig, resolved to SI: the quantities both the model and the rig need."""

    hydraulics: HydraulicsSI | None = None  # None when arrangement is none

    @property
    def hydraulic(self) -> bool:
        return self.hydraulics is not None


def _lr(v) -> tuple[float, float]:
    return (v.left, v.right)


def _spec(component, name: str) -> LineSpec | ValveSpec:
    if component.type == "valve":
        return ValveSpec(name, component.loss_coefficient)
    return LineSpec(name, component.bore, component.length, component.bulk_modulus)


def hydraulics_si(cfg: RigConfig, arrangement: str, mean_pressure: float,
                  pressure_source: str = "--pressure") -> HydraulicsSI:
    """The circuits at `mean_pressure` (gauge Pa); InputError(`pressure_source`) at or below the precharge."""
    if arrangement not in ARRANGEMENTS:
        raise InputError("--arrangement", f"no circuits in arrangement {arrangement!r}")
    check_precharge(cfg, mean_pressure, pressure_source)
    h = cfg.hydraulics
    acc, cyl = h.accumulator, h.cylinder
    areas = chamber_areas(cyl.bore, cyl.rod)
    branches = {k: (tuple(_spec(h.components[n], n) for n in b.left),
                    tuple(_spec(h.components[n], n) for n in b.right)) for k, b in h.circuits.items()}
    return HydraulicsSI(
        arrangement=arrangement, density=h.fluid.density, viscosity=h.fluid.viscosity,
        bulk_modulus=h.fluid.bulk_modulus, areas=areas,
        chamber_volumes=np.asarray(cyl.dead_volume + areas * cyl.stroke / 2.0, dtype=float),
        circuits=dict(ARRANGEMENTS[arrangement]), branches=branches,
        gas_volume=acc.gas_volume, precharge_abs=acc.precharge + P_ATM,
        mean_pressure_abs=mean_pressure + P_ATM, polytropic_index=acc.polytropic_index,
        accumulator_valve_loss=h.components[acc.valve].loss_coefficient if acc.valve else 0.0,
        line_model=h.line_model, segments=h.lumped_segments,
        circuit_gas_volume={k: b.accumulator.gas_volume for k, b in h.circuits.items()
                            if b.accumulator is not None and b.accumulator.gas_volume is not None},
    )


def resolve_setup_si(cfg: RigConfig, mass_config: int, arrangement: str | None = None,
                     mean_pressure: float | None = None, pressure_source: str = "--pressure") -> SetupSI:
    """Config + setup -> SI.  `arrangement`/`mean_pressure` (gauge Pa) default to the config's;
    `pressure_source` (the option or the recording that gave the pressure) is named should it be unusable.
    Without hydraulics the masses and inertias are the `*_without_hydraulics` ones where given."""
    arrangement = arrangement or cfg.hydraulics.arrangement
    check_arrangement(arrangement)
    check_mass_config(cfg, mass_config, mass_config_source(pressure_source))
    me, mc = cfg.mechanics, cfg.mass_configs[mass_config]
    hyd = arrangement != "none"
    unsprung, sprung, inertia = me.unsprung_mass, mc.sprung_mass, mc.roll_inertia
    if not hyd:
        unsprung = me.unsprung_mass_without_hydraulics or unsprung
        sprung = mc.sprung_mass_without_hydraulics or sprung
        inertia = mc.roll_inertia_without_hydraulics or inertia
    p = cfg.hydraulics.mean_pressure if mean_pressure is None else float(mean_pressure)
    return SetupSI(
        mass_config=mass_config, arrangement=arrangement, mean_pressure=p if hyd else 0.0,
        half_track=me.half_track, unsprung_mass=_lr(unsprung), sprung_mass=sprung, roll_inertia=inertia,
        suspension_stiffness=_lr(me.suspension_stiffness), suspension_damping=_lr(me.suspension_damping),
        tyre_stiffness=_lr(me.tyre_stiffness), tyre_damping=_lr(me.tyre_damping),
        hydraulics=hydraulics_si(cfg, arrangement, p, pressure_source) if hyd else None,
    )
