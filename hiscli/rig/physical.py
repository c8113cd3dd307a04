"""The virtual rig's physical setup: its numerical options (`RigOptions`), the resolved SI parameters of one
setup in the rig's lumped terms (`Setup`), and the branches' lumped line terms (R, L, V, k_v).  The equations
they enter are in `hiscli.rig.equations`."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from hiscli.config.schema import Effects
from hiscli.config.setup import ARRANGEMENTS, HydraulicsSI, MechanicsSI, ValveSpec
from hiscli.effects.base import RigLaw
from hiscli.errors import InputError

COORDS = ("y_wl", "y_wr", "y_v", "theta")


@dataclass(frozen=True)
class RigOptions:
    """Numerical and modelling knobs of the virtual rig (all recorded in the truth sidecar)."""

    friction_velocity: float = 5e-4  # m/s, v_ε of the smoothed Coulomb law F tanh(v/v_ε)
    guide_friction_force: float = 0.0  # N per unsprung mass (guide bearings), same law; 0 = off
    valve_knee_smoothing: float = 0.05  # ε of sat_ε, as a fraction of the knee flow
    mount_loss_reference_hz: float | None = None  # ω_ref/2π for η; None: drive frequency / 3 Hz
    mount_node_mass: float = 0.0  # kg at each rod node (massless by default)
    mount_node_mass_fallback: float = 0.2  # kg, added only if the node would have no mass at all
    line_resistance: bool = True  # False: R = 0 in every line (conservative test rig)
    step_rate_limit: float = 1.5  # RK4 step chosen so that |λ|max·dt ≤ this (stability region ≈ 2.8)
    drive_phase_limit: float = 0.3  # and ω_drive·dt ≤ this (accuracy of the forced response)
    substeps: int | None = None  # integrator steps per sample; None = from the two limits above

    def as_dict(self) -> dict:
        return asdict(self)


# --- the physical setup -----------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Setup(MechanicsSI):
    """Resolved SI parameters of one rig setup (what the truth sidecar reports): the shared translation
    (`MechanicsSI`) and the rig's lumped hydraulics."""

    effects: Effects | None = None  # the merged effects (the schema's model)
    dampers_installed: bool = True
    # hydraulics (empty/zero when arrangement is none), per chamber 0..3
    areas: np.ndarray = field(default_factory=lambda: np.zeros(4))
    branch_resistance: np.ndarray = field(default_factory=lambda: np.zeros(4))
    branch_inertance: np.ndarray = field(default_factory=lambda: np.zeros(4))
    branch_volume: np.ndarray = field(default_factory=lambda: np.zeros(4))
    branch_compliance: np.ndarray = field(default_factory=lambda: np.zeros(4))
    valve_loss: np.ndarray = field(default_factory=lambda: np.zeros(4))
    accumulator_valve_loss: float = 0.0
    gas_volume_precharge: float = 0.0
    circuit_gas_volume: tuple[float, float] = (0.0, 0.0)  # V_0 of circuits A, B (own or shared)
    precharge_abs: float = 0.0
    mean_pressure_abs: float = 0.0
    polytropic_index: float = 1.4
    thermal_time_constant: float | None = None
    law: RigLaw = field(default_factory=RigLaw)  # the effects' laws, combined (not in the sidecar)
    outside_laws: tuple[str, ...] = ()  # names of the laws outside the library in `law` (truth: top level)

    @property
    def hydraulic(self) -> bool:
        return self.arrangement != "none"

    @property
    def mean_gas_volume(self) -> float:
        """Isothermal charging V_m = V_0 p_0/p_m (absolute), of the shared accumulator."""
        return self.gas_volume_precharge * self.precharge_abs / self.mean_pressure_abs

    @property
    def circuit_mean_gas_volume(self) -> np.ndarray:
        """V_m of circuits A and B (each circuit's own V_0 where the config gives one)."""
        return np.asarray(self.circuit_gas_volume, dtype=float) * self.precharge_abs / self.mean_pressure_abs

    def circuit_chambers(self) -> dict[str, tuple[int, int]]:
        return ARRANGEMENTS[self.arrangement]

    def as_dict(self) -> dict:
        out = {}
        for k, v in asdict(self).items():
            if k in ("law", "outside_laws"):
                continue
            if k == "effects":
                v = self.effects.model_dump(mode="json", exclude_none=True)
            elif isinstance(v, np.ndarray):
                v = v.tolist()
            elif isinstance(v, tuple):
                v = list(v)
            out[k] = v
        if self.hydraulic:
            out["mean_gas_volume"] = self.mean_gas_volume
            out["circuits"] = {k: list(v) for k, v in self.circuit_chambers().items()}
        return out

def _lumped_hydraulics(h: HydraulicsSI, law: RigLaw, dampers_installed: bool, opts: RigOptions) -> dict:
    """Per branch i: R_i = Σ 128 μ l/(π d⁴), L_i = Σ ρ l/A_line, line volume, valve k_v; the gas process."""
    R, L, V, kv = (np.zeros(4) for _ in range(4))
    for idx, branch in enumerate(h.chamber_branches()):
        for spec in branch:
            if isinstance(spec, ValveSpec):
                kv[idx] += spec.loss_coefficient if dampers_installed else 0.0
            else:
                area = np.pi * spec.bore**2 / 4.0
                R[idx] += 128.0 * h.viscosity * spec.length / (np.pi * spec.bore**4)
                L[idx] += h.density * spec.length / area
                V[idx] += area * spec.length
    if not opts.line_resistance:
        R[:] = 0.0
    out = dict(areas=h.areas.copy(), branch_resistance=R, branch_inertance=L, valve_loss=kv,
               branch_volume=V + h.chamber_volumes, accumulator_valve_loss=h.accumulator_valve_loss,
               gas_volume_precharge=h.gas_volume, circuit_gas_volume=h.gas_volumes(),
               precharge_abs=h.precharge_abs,
               mean_pressure_abs=h.mean_pressure_abs, polytropic_index=h.polytropic_index)
    if law.bulk_modulus is not None:
        if np.any(L <= 0):
            raise InputError("--effect", "a line compliance (effective bulk modulus) needs at least one line "
                             "in every branch")
        out["branch_compliance"] = out["branch_volume"] / law.bulk_modulus
    if law.gas_index is not None:
        out["polytropic_index"] = law.gas_index
        out["thermal_time_constant"] = law.gas_thermal_time_constant
    return out
