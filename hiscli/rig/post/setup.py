"""The post rig's physical setup: a vehicle topology config (`hiscli.config.topology.VehicleConfig`), the
circuits' mean pressures and the effects, resolved into SI arrays in the rig's lumped terms (`PostSetup`).

Only the config is shared with the frequency-domain model; the lumped terms are written here from physics
(equations in `hiscli.rig.post.equations`): per branch the laminar resistance R = Σ 128 μ l/(π d⁴) of its
lines plus Σ k_v of its valves, the inertance L = Σ ρ l/A_line, and its chamber's compliance C = V/β with
V = dead volume + A · stroke/2 (the chamber at mid stroke).  Accumulators are charged isothermally from the
precharge, V_m = V_0 p_0/p_m (absolute).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from hiscli.config.schema import Hose, Pipe, Valve
from hiscli.config.topology import CHAMBER_ROLES, VehicleConfig
from hiscli.effects.base import RigLaw
from hiscli.errors import InputError
from hiscli.rig.laws import effect_laws, merge_effects
from hiscli.rig.physical import RigOptions
from hiscli.units import P_ATM

# effects with a vehicle form on the post rig, and the RigLaw hooks they may use
VEHICLE_HOOKS = (
    "strut_friction",
    "strut_friction_law",
    "strut_damping",
    "suspension_damping",
    "tyre_damping",
    "valve_slope",
    "valve_excess",
    "gas_index",
    "gas_thermal_time_constant",
    "gas_thermal_law",
    "mount",
    "mount_mass",
    "bulk_modulus",
)


@dataclass(frozen=True)
class Branch:
    """One branch: its chamber (index into `PostSetup.chambers`), valve loss, line resistance, inertance and
    its compliance node: the chamber's V/β at the chamber, or (`split`, fluid_compliance) the branch's fluid
    volume (chamber + lines) over β_e at the middle of its lines, a T-section as on the half-car rig."""

    chamber: int
    valve_loss: float  # Σ k_v, Pa s/m³
    line_resistance: float  # Σ 128 μ l/(π d⁴), Pa s/m³
    inertance: float  # Σ ρ l/A, kg/m⁴
    compliance: float  # m³/Pa (0: incompressible)
    split: bool = False

    def sides(self) -> tuple[tuple[float, float, bool], tuple[float, float, bool]]:
        """(L, R, valve here) of the chamber's side of the compliance node (in series with the piston flow)
        and of its junction side (the flow Q): all on the chamber's side without a node."""
        L, R = self.inertance, self.line_resistance
        if self.compliance <= 0:
            return (L, R, True), (0.0, 0.0, False)
        if self.split:
            return (L / 2, R / 2, True), (L / 2, R / 2, False)
        return (0.0, 0.0, False), (L, R, True)


@dataclass(frozen=True)
class CircuitSI:
    name: str
    branches: tuple[Branch, ...]
    mean_pressure: float  # gauge, Pa
    gas_volume: float  # V_0 at the precharge, m³
    precharge: float  # gauge, Pa
    polytropic_index: float
    accumulator_valve_loss: float  # k_v,acc, Pa s/m³

    @property
    def mean_pressure_abs(self) -> float:
        return self.mean_pressure + P_ATM

    @property
    def mean_gas_volume(self) -> float:
        """V_m = V_0 p_0/p_m (absolute): isothermal charging."""
        return self.gas_volume * (self.precharge + P_ATM) / self.mean_pressure_abs


@dataclass(frozen=True, eq=False)
class PostSetup:
    """Everything the post rig integrates, SI (station arrays follow `stations`)."""

    name: str
    stations: tuple[str, ...]
    x: np.ndarray  # forward of the c.g., m
    y: np.ndarray  # left of the c.g., m
    body_mass: float
    roll_inertia: float
    pitch_inertia: float | None
    unsprung_mass: np.ndarray
    tyre_stiffness: np.ndarray
    tyre_damping: np.ndarray
    spring_stiffness: np.ndarray
    spring_damping: np.ndarray
    chambers: tuple[str, ...]  # "<station>.bore" / "<station>.annulus"
    chamber_station: np.ndarray  # station index of each chamber
    chamber_sign: np.ndarray  # +1 bore (compression empties it), −1 annulus
    chamber_area: np.ndarray  # m²
    circuits: tuple[CircuitSI, ...]
    strut_station: np.ndarray  # stations with a strut (friction acts across them)
    dampers_installed: bool = True  # False: the branches' valves taken out
    effects: object = None  # the merged effects (the schema's model)
    law: RigLaw = field(default_factory=RigLaw)

    @property
    def has_pitch(self) -> bool:
        return self.pitch_inertia is not None

    @property
    def dof(self) -> tuple[str, ...]:
        body = ("bounce", "roll", "pitch") if self.has_pitch else ("bounce", "roll")
        return body + tuple(f"wheel_{s}" for s in self.stations)

    @property
    def n_body(self) -> int:
        return 3 if self.has_pitch else 2

    @property
    def mounted(self) -> bool:
        """A top mount (top_mount_compliance) between every strut's rod and the body."""
        return self.law.mount is not None

    @property
    def coords(self) -> tuple[str, ...]:
        """The coordinates: `dof` and, with mounts, one rod-end node per station."""
        return self.dof + (tuple(f"node_{s}" for s in self.stations) if self.mounted else ())

    def as_dict(self) -> dict:
        """The truth sidecar's `setup`."""
        out = {
            k: (v.tolist() if isinstance(v, np.ndarray) else v)
            for k, v in self.__dict__.items()
            if k not in ("law", "effects", "circuits")
        }
        out["circuits"] = {
            c.name: {
                "mean_pressure_Pa": c.mean_pressure,
                "mean_gas_volume_m3": c.mean_gas_volume,
                "polytropic_index": c.polytropic_index,
                "accumulator_valve_loss": c.accumulator_valve_loss,
                "branches": [
                    {
                        "chamber": self.chambers[b.chamber],
                        **{
                            k: getattr(b, k)
                            for k in ("valve_loss", "line_resistance", "inertance", "compliance")
                        },
                    }
                    for b in c.branches
                ],
            }
            for c in self.circuits
        }
        out["effects"] = self.effects.model_dump(mode="json", exclude_none=True) if self.effects else {}
        return out


def circuit_pressures(
    cfg: VehicleConfig, pressure: float | None, kept: tuple[str, ...] = ()
) -> dict[str, float]:
    """Each circuit's mean pressure (gauge, Pa): `pressure` for every circuit except those in `kept` (set
    per circuit, e.g. by `--set circuits.NAME.mean_pressure=...`), which keep theirs; None: the config's."""
    return {
        n: (c.mean_pressure if pressure is None or n in kept else float(pressure))
        for n, c in cfg.circuits.items()
    }


def _vehicle_laws(cfg: VehicleConfig, effects: dict | None, options: RigOptions, laws: dict | None = None):
    """The merged effects and their combined rig law (with `laws` outside the library), refusing a hook the
    post rig has no vehicle form of."""
    from hiscli.config.schema import Effects

    fx = merge_effects(Effects(), effects)
    law = effect_laws(cfg, fx, options, laws)
    empty = RigLaw()
    for hook in RigLaw.__dataclass_fields__:
        if hook not in VEHICLE_HOOKS and getattr(law, hook) != getattr(empty, hook):
            named = [*fx.model_dump(exclude_none=True), *(laws or {})]
            raise InputError(
                "--effect",
                f"{', '.join(named)}: the post rig has no vehicle form of the "
                f"{hook.replace('_', ' ')} law (vehicle forms: coulomb_friction, structural_damping, "
                "valve_nonlinearity, gas_polytropic, top_mount_compliance, fluid_compliance)",
            )
    return fx, law


def _branch(
    cfg: VehicleConfig,
    chamber: int,
    elements: list[str],
    volume: float,
    options: RigOptions,
    dampers_installed: bool = True,
    bulk_modulus: float | None = None,
) -> Branch:
    """A branch's lumped terms; with an effective `bulk_modulus` (fluid_compliance) its whole fluid volume
    (chamber and lines) is one compliance at the middle of its lines."""
    kv = R = L = V_lines = 0.0
    mu, rho = cfg.fluid.viscosity, cfg.fluid.density
    for name in elements:
        comp = cfg.components[name]
        if isinstance(comp, Valve):
            kv += comp.loss_coefficient if dampers_installed else 0.0
        elif isinstance(comp, Pipe | Hose):  # "rl": incompressible lines (no wall compliance)
            R += 128.0 * mu * comp.length / (np.pi * comp.bore**4)
            L += rho * comp.length / (np.pi * comp.bore**2 / 4.0)
            V_lines += np.pi * comp.bore**2 / 4.0 * comp.length
    if not options.line_resistance:
        R = 0.0
    if bulk_modulus is None:
        return Branch(chamber, kv, R, L, volume / cfg.fluid.bulk_modulus)
    if L <= 0:
        raise InputError(
            "--effect",
            "a line compliance (effective bulk modulus) needs at least one line in "
            f"every branch; {'.'.join(map(str, elements)) or 'a branch'} has none",
        )
    return Branch(chamber, kv, R, L, (volume + V_lines) / bulk_modulus, split=True)


def resolve_post_setup(
    cfg: VehicleConfig,
    pressures: dict[str, float] | None = None,
    effects: dict | None = None,
    options: RigOptions | None = None,
    pressure_source: str = "--pressure",
    dampers_installed: bool = True,
    laws: dict[str, RigLaw] | None = None,
) -> PostSetup:
    """The `PostSetup` of a validated vehicle config, its circuits at `pressures` (gauge Pa, per circuit;
    None: the config's), with `effects` ({name: {param: value}}) merged in and rig `laws` outside the
    library; without `dampers_installed` the branches' valves are taken out (k_v = 0)."""
    opts = options or RigOptions()
    if cfg.line_model != "rl":
        raise InputError("line_model", "the post rig integrates line_model 'rl' (incompressible lines), not "
                         f"{cfg.line_model!r}")
    fx, law = _vehicle_laws(cfg, effects, opts, laws)
    names = tuple(cfg.stations)
    st = [cfg.stations[n] for n in names]
    ch = _chambers(cfg)
    pressures = circuit_pressures(cfg, None) if pressures is None else pressures
    circuits = []
    for cname, c in cfg.circuits.items():
        acc, pm = c.accumulator, pressures[cname]
        if pm <= acc.precharge:
            raise InputError(pressure_source, f"circuit {cname}: {pm / 1e5:g} bar gauge is at or below the "
                             f"accumulator precharge ({acc.precharge / 1e5:g} bar)")
        idx = [ch["names"].index(b.chamber) for b in c.branches]
        brs = tuple(_branch(cfg, i, b.elements, ch["volume"][i], opts, dampers_installed, law.bulk_modulus)
                    for i, b in zip(idx, c.branches, strict=True))
        k_acc = cfg.components[acc.valve].loss_coefficient if acc.valve else 0.0
        n = law.gas_index if law.gas_index is not None else acc.polytropic_index
        circuits.append(CircuitSI(cname, brs, pm, acc.gas_volume, acc.precharge, n, k_acc))
    cg = cfg.body.cg
    return PostSetup(
        name=cfg.name, stations=names, x=np.array([s.x - cg.x for s in st]),
        y=np.array([s.y - cg.y for s in st]),
        body_mass=cfg.body.mass, roll_inertia=cfg.body.roll_inertia, pitch_inertia=cfg.body.pitch_inertia,
        unsprung_mass=np.array([s.unsprung_mass for s in st]),
        tyre_stiffness=np.array([s.tyre.stiffness for s in st]),
        tyre_damping=np.array([s.tyre.damping for s in st]) + law.tyre_damping,
        spring_stiffness=np.array([s.spring.stiffness for s in st]),
        spring_damping=np.array([s.spring.damping for s in st]) + law.suspension_damping,
        chambers=tuple(ch["names"]), chamber_station=np.array(ch["station"], dtype=int),
        chamber_sign=np.array(ch["sign"]), chamber_area=np.array(ch["area"]), circuits=tuple(circuits),
        strut_station=np.arange(len(names)), dampers_installed=dampers_installed, effects=fx, law=law,
    )


def _chambers(cfg: VehicleConfig) -> dict[str, list]:
    """Every strut's bore and annulus: names, station index, sign (+1 bore), area and volume at mid stroke."""
    out: dict[str, list] = {"names": [], "station": [], "sign": [], "area": [], "volume": []}
    for i, (name, st) in enumerate(cfg.stations.items()):
        cyl = cfg.cylinders[st.strut.cylinder]
        areas = (np.pi * cyl.bore**2 / 4.0, np.pi * (cyl.bore**2 - cyl.rod**2) / 4.0)
        for role, a, sg in zip(CHAMBER_ROLES, areas, (1.0, -1.0), strict=True):
            for key, val in zip(out, (f"{name}.{role}", i, sg, a, cyl.dead_volume + a * cyl.stroke / 2.0),
                                strict=True):
                out[key].append(val)
    return out


def linear_setup(setup: PostSetup) -> PostSetup:
    """The setup with its nonlinear laws removed (no friction, valves at their incremental slope r k_v): the
    linearisation that sets the settle and decay times."""
    law = setup.law
    r = law.valve_slope if law.valve_excess is not None else 1.0
    circuits = tuple(
        replace(c, branches=tuple(replace(b, valve_loss=b.valve_loss * r) for b in c.branches))
        for c in setup.circuits
    )
    return replace(
        setup,
        circuits=circuits,
        law=replace(law, strut_friction=0.0, strut_friction_law=None, valve_excess=None, valve_slope=1.0),
    )
