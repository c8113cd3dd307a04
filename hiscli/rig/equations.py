r"""Nonlinear time-domain equations of the virtual half-car rig, vectorised over a batch of runs.

Everything is about the static equilibrium (constant preloads cancel) and SI.  The virtual rig shares only the
configuration with the frequency-domain model (`hiscli.model`); nothing here imports it.

Coordinates and kinematics
--------------------------
Generalised coordinates c = [y_wl, y_wr, y_v, θ] (m, m, m, rad), plus one rod-end node per strut
[z_l, z_r] when top mounts are fitted.  θ > 0 lifts the left side; the body points above the struts are at
y_v ± bθ (+ left).  Strut (cylinder) compressions δ = W c:

    no mounts:  δ_l = y_wl − y_v − bθ,  δ_r = y_wr − y_v + bθ
    mounts:     δ_l = y_wl − z_l,       δ_r = y_wr − z_r,      mount deflection d = z − (y_v ± bθ)

The coil springs and mechanical dampers act on the suspension deflection E y (as in the frequency-domain
mechanics): f_mech = −K y − C ẏ, K = Σ k e eᵀ over the spring elongation vectors e.

Chambers 1 left annulus, 2 left bore, 3 right annulus, 4 right bore.  Chamber outflows into the circuits
(piston flows) are q = G ċ with G = diag(A) S W, S = [[−1, 0], [1, 0], [0, −1], [0, 1]] (compression
empties the bore, fills the annulus).  The chamber pressures p (perturbations) act on the mechanics as the
generalised force −Gᵀ p (= D1 A p, power −pᵀq).  Circuits per arrangement: anti-oppositional
A = {1, 4}, B = {2, 3}; anti-synchronous A = {1, 3}, B = {2, 4}; each circuit's `left` branch serves its
left chamber, `right` its right chamber.

Hydraulics (nominal: lumped incompressible lines)
-------------------------------------------------
Branch i (chamber → cylinder valve → lines → junction) has laminar resistance R_i = Σ 128 μ l/(π d⁴),
inertance L_i = Σ ρ l/A_line, and valve loss k_v,i.  With incompressible lines the branch flow is the
piston flow q_i, so

    p_i = Δp_J,c + Δp_v(q_i) + R_i q_i + L_i q̇_i,     Δp_J,c = p_gas,c − p_m + k_v,acc Σ_{j∈c} q_j,

and the line inertance is an added mass through the kinematics: (M + Gᵀ L G) c̈ = … (solved exactly, the
mass matrix is constant).  The accumulator gas volume is V_c = V_m − Σ_{i∈c} (G c)_i, charged isothermally
from the precharge, V_m = V_0 p_0/p_m (absolute), then p_gas = p_m (V_m/V)^n; each circuit has its own V_0
where the config gives one (`circuits.B.accumulator.gas_volume`).

Effects (hiscli.effects; absent = nominal exactly)
--------------------------------------------------
Each effect's `rig_law` (hiscli.effects.base.RigLaw) acts on these hook points of the rig:
- series strut mount: k, c (+ loss factor η as c_eq = η k/ω_ref) between z and the body point.  The
  rod node is massless: it still has mass through the line inertance (Gᵀ L G), which keeps M regular;
  only if it would be singular is `RigOptions.mount_node_mass_fallback` added.
- cylinder valve law: Δp_v(q) = r k_v q + (the effect's excess law), r its incremental slope ratio above
  the knee; the linear part r k_v enters C, the excess is a nonlinear block on the piston flows.
- dry friction: F tanh(δ̇/v_ε) opposing each strut's (cylinder's) relative velocity (or the effect's own
  law of δ̇), and optionally F_g tanh(ẏ_w/v_ε) on each unsprung mass's guide bearings; v_ε =
  `friction_velocity`.  Viscous damping across the struts (c W ᵀW) and in the springs (added to the
  config's suspension and tyre damping); the mount hardware's mass at the rod nodes.
- gas process: an index n replaces the config's; with a thermal time constant τ the gas temperature
  ϑ = T/T_w − 1 (wall at the mean temperature T_w) is a state, ϑ̇ = (the effect's law) − (n/τ) ϑ, and
  p_gas = p_m (V_m/V)(1 + ϑ).
- line compliance (an effective bulk modulus β_e): one pressure node per branch at the middle of its lines
  (a T-section): compliance C_i = V_i/β_e on the branch's fluid volume (lines + chamber dead volume),
  inertance and resistance split L_i/2, R_i/2 on either side.  States: node pressures P_i and junction-side
  flows Q_i:

      p_i = P_i + Δp_v(q_i) + (R_i/2) q_i + (L_i/2) q̇_i,     C_i Ṗ_i = q_i − Q_i,
      (L_i/2) Q̇_i = P_i − (R_i/2) Q_i − Δp_J,c,           V_c = V_m − Σ_{i∈c} [(G c)_i − C_i P_i].

  This adds fast modes (Helmholtz ω ≈ √(2/(L_i C_i)), valve time constant k_v C_i); the step is chosen from
  the linearisation (`max_stable_rate`), which makes low bulk moduli cheap and the oil's 1.5 GPa costly.
- chamber bypasses: laminar flows Q_k = G_k (p_i − p_j) from chamber i to chamber j (a leak across a
  piston seal, a bypass valve), see `_bypass` below.

Form of the equations
---------------------
The descriptor system M_X Ẋ = A_X X + Γ φ(J X + j0) + b(t) over X = [c, ċ, extras] is reduced by the
prescribed coordinates (the driven left wheel: u = [y, ẏ, ÿ] given) and solved for Ẋ once, at build time:

    Ẋ = A x + B_u u + F φ(J x + J_u u + j0) + g p(t),

a Lur'e form: three small matrix products and a few elementwise nonlinearities per evaluation, for all
runs of the batch at once.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from hiscli.config.schema import Effects, RigConfig
from hiscli.config.setup import ARRANGEMENTS, CIRCUITS, HydraulicsSI, MechanicsSI, ValveSpec, resolve_setup_si
from hiscli.effects.base import RigLaw
from hiscli.effects.registry import effects as registered_effects
from hiscli.effects.registry import nearest
from hiscli.errors import InputError

if TYPE_CHECKING:
    from collections.abc import Callable

# strut compressions (left, right) -> chamber outflows per unit area: annulus fills (−), bore empties (+)
S_CHAMBERS = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])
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


def resolve_setup(cfg: RigConfig, mass_config: int, arrangement: str | None = None,
                  mean_pressure: float | None = None, effects: dict | None = None,
                  dampers_installed: bool = True, options: RigOptions | None = None,
                  pressure_source: str = "--pressure", laws: dict[str, RigLaw] | None = None) -> Setup:
    """All SI parameters of one setup from the config (+ overrides), in the rig's lumped terms.

    The config is translated by `resolve_setup_si` (shared with the model); the branches' lumped
    resistance, inertance and volume are the rig's own.  `laws` adds rig laws outside the library."""
    opts = options or RigOptions()
    si = resolve_setup_si(cfg, mass_config, arrangement, mean_pressure, pressure_source)
    fx = merge_effects(cfg.effects, effects)
    law = effect_laws(cfg, fx, opts, laws)
    hyd = _lumped_hydraulics(si.hydraulics, law, dampers_installed, opts) if si.hydraulic else {}
    return Setup(**si.mechanics(), effects=fx, dampers_installed=dampers_installed, law=law,
                 outside_laws=tuple(laws or ()), **hyd)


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


# --- smooth nonlinear laws --------------------------------------------------------------------------


# --- the reduced Lur'e system -----------------------------------------------------------------------


@dataclass
class RigSystem:
    """Ẋ = A x + B_u u + F φ(J x + J_u u + j0) (+ per-batch mount damping, + pulse forcing).

    x: (batch, n) states named `state_names`; u: (batch, 3 n_p) = [positions, velocities, accelerations] of
    the prescribed coordinates.  `blocks` evaluate φ from a: each is (fn, arg slice, phi slice).
    """

    setup: Setup
    options: RigOptions
    state_names: list[str]
    prescribed: list[str]
    A: np.ndarray
    Bu: np.ndarray
    F: np.ndarray
    J: np.ndarray
    Ju: np.ndarray
    j0: np.ndarray
    blocks: list
    A1: np.ndarray  # per-run mount damping: Ẋ += c_b (A1 x + B1 u)
    B1: np.ndarray
    force_map: np.ndarray  # (n, 4): generalised forces on y -> Ẋ
    out_x: np.ndarray  # (n, 4) maps Ẋ to ÿ = [ÿ_wl, ÿ_wr, ÿ_v, θ̈]
    out_u: np.ndarray  # (3 n_p, 4) maps u to the prescribed accelerations
    gas_args: slice | None  # where w = V/V_m sits in a (for the observed gas pressure)
    inflow: tuple[np.ndarray, np.ndarray] | None = None  # (2, n), (2, 3 n_p): each accumulator's net inflow
    mount_damping: float = 0.0  # N s/m per strut in A (k η/ω_ref included when ω_ref is fixed)
    info: dict = field(default_factory=dict)

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def phi(self, a: np.ndarray) -> np.ndarray:
        out = np.empty(a.shape[:-1] + (self.F.shape[1],))
        for fn, sa, sp in self.blocks:
            out[..., sp] = fn(a[..., sa])
        return out

    def make_rhs(self, drive: Callable[[float], np.ndarray | None] | None = None,
                 pulses: Callable[[float], np.ndarray] | None = None,
                 mount_damping_extra: np.ndarray | None = None) -> Callable[[float, np.ndarray], np.ndarray]:
        """f(t, x) -> Ẋ for a batch, with optional `drive(t) -> u`, `pulses(t) -> (batch, 4)` forces.

        `mount_damping_extra` (batch,) adds c_b per run (a loss factor at each run's own frequency).
        """
        AT, BuT, FT, JT, JuT = (m.T.copy() for m in (self.A, self.Bu, self.F, self.J, self.Ju))
        j0, GT, phi = self.j0, self.force_map.T.copy(), self.phi
        has_nl = self.F.shape[1] > 0
        if mount_damping_extra is not None:  # per-run matrices (batch, n, n)
            cb = np.asarray(mount_damping_extra, dtype=float)[:, None, None]
            AT, BuT = AT[None] + cb * self.A1.T[None], BuT[None] + cb * self.B1.T[None]

        def mat(x, M):
            return np.matmul(x[:, None, :], M)[:, 0, :] if M.ndim == 3 else x @ M

        def f(t: float, x: np.ndarray) -> np.ndarray:
            dx = mat(x, AT)
            u = drive(t) if drive is not None else None
            if u is not None:
                dx += mat(u, BuT)
            if has_nl:
                a = x @ JT + j0
                if u is not None:
                    a += u @ JuT
                dx += phi(a) @ FT
            if pulses is not None:
                dx += pulses(t) @ GT
            return dx

        return f

    def accelerations(self, dx: np.ndarray, u: np.ndarray | None) -> np.ndarray:
        """ÿ = [ÿ_wl, ÿ_wr, ÿ_v, θ̈] (batch, 4) from Ẋ and the prescribed accelerations."""
        acc = dx @ self.out_x
        if u is not None:
            acc += u @ self.out_u
        return acc

    def gas_pressure(self, x: np.ndarray, u: np.ndarray | None) -> np.ndarray | None:
        """Gas pressure perturbation p_gas − p_m per circuit (batch, 2), or None without hydraulics."""
        if self.gas_args is None:
            return None
        a = x @ self.J[self.gas_args].T + self.j0[self.gas_args]
        if u is not None:
            a += u @ self.Ju[self.gas_args].T
        w = a[:, :2]
        setup = self.setup
        if setup.thermal_time_constant is None:
            return setup.mean_pressure_abs * (w ** (-setup.polytropic_index) - 1.0)
        return setup.mean_pressure_abs * ((1.0 + a[:, 2:4]) / w - 1.0)

    def circuit_pressure(self, x: np.ndarray, u: np.ndarray | None) -> np.ndarray | None:
        """Each circuit's junction (accumulator port) pressure perturbation (batch, 2), or None without
        hydraulics: Δp_J,c = p_gas,c − p_m + k_v,acc ṅ_c, ṅ_c the net inflow into circuit c's accumulator."""
        gas = self.gas_pressure(x, u)
        if gas is None or not self.setup.accumulator_valve_loss:
            return gas
        n_dot = x @ self.inflow[0].T
        if u is not None:
            n_dot += u @ self.inflow[1].T
        return gas + self.setup.accumulator_valve_loss * n_dot

    def jacobian(self, mount_damping_extra: float = 0.0) -> np.ndarray:
        """∂Ẋ/∂x at equilibrium (u = 0), by central differences over a batch of perturbed states."""
        n = self.n_states
        scale = np.array([_STATE_SCALE[name.split(":")[0]] for name in self.state_names])
        eps = 1e-6 * scale
        f = self.make_rhs(mount_damping_extra=np.full(2 * n, mount_damping_extra)
                          if mount_damping_extra else None)
        X = np.vstack([np.diag(eps), -np.diag(eps)])
        d = f(0.0, X)
        return ((d[:n] - d[n:]) / (2.0 * eps[:, None])).T

    def max_stable_rate(self, mount_damping_extra: float = 0.0) -> float:
        """Spectral radius of the linearisation, max |λ| (1/s): sets the explicit step."""
        return float(np.max(np.abs(np.linalg.eigvals(self.jacobian(mount_damping_extra)))))


_STATE_SCALE = {"pos": 1e-3, "vel": 1e-2, "P": 1e4, "Q": 1e-4, "gas_temp": 1e-2, "Qb": 1e-6, "Ub": 1e-8}


@dataclass
class _Layout:
    """Where each group of states sits in X = [c, ċ, extras]: node pressures P and junction-side flows Q
    (line compliance), gas temperatures (thermal gas), bypass flows Q_b and moved volumes U_b."""

    coord_names: list[str]
    extra_names: list[str]
    compl: bool
    thermal: bool
    nb: int = 0
    nu: int = 0

    @property
    def nc(self) -> int:
        return len(self.coord_names)

    @property
    def n(self) -> int:
        return 2 * self.nc + len(self.extra_names)

    @property
    def vel(self) -> slice:
        return slice(self.nc, 2 * self.nc)

    @property
    def iP(self) -> int:
        return 2 * self.nc

    @property
    def iQ(self) -> int:
        return 2 * self.nc + 4

    @property
    def iT(self) -> int:
        return 2 * self.nc + (8 if self.compl else 0)

    @property
    def qb(self) -> slice:
        i = self.iT + (2 if self.thermal else 0)
        return slice(i, i + self.nb)

    @property
    def ub(self) -> slice:
        i = self.qb.stop
        return slice(i, i + self.nu)

    def names(self) -> list[str]:
        coords = self.coord_names
        return [f"pos:{c}" for c in coords] + [f"vel:{c}" for c in coords] + self.extra_names


@dataclass
class _Kinematics:
    """Spring elongations e_sl, e_sr (suspension) and e_w (tyres), strut compressions δ = W c and mount
    deflections H c = z − (y_v ± bθ) (zero without mounts), over the nc coordinates."""

    e_sl: np.ndarray
    e_sr: np.ndarray
    e_w: np.ndarray
    W: np.ndarray
    H: np.ndarray


@dataclass
class _Descriptor:
    """M_X Ẋ = A_X X + Γ φ(J X + j0), assembled block by block: each nonlinear block brings its argument
    rows, their offsets, its force columns and its law together (`add_block`)."""

    MX: np.ndarray
    AX: np.ndarray
    rows: list[np.ndarray] = field(default_factory=list)
    offsets: list[float] = field(default_factory=list)
    gammas: list[np.ndarray] = field(default_factory=list)
    laws: list[tuple] = field(default_factory=list)  # (fn, n_args, n_phi)

    def add_block(self, rows: np.ndarray, offsets, gamma: np.ndarray, fn) -> slice:
        """φ_k = fn(rows X + offsets) acting through the columns `gamma`; returns its argument slice."""
        start = sum(r.shape[0] for r in self.rows)
        self.rows.append(rows)
        self.offsets += list(offsets)
        self.gammas.append(gamma)
        self.laws.append((fn, rows.shape[0], gamma.shape[1]))
        return slice(start, start + rows.shape[0])

    def nonlinear(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list]:
        """J, j0, Γ and the blocks (fn, argument slice, φ slice)."""
        n = self.MX.shape[0]
        J = np.vstack(self.rows) if self.rows else np.zeros((0, n))
        GX = np.hstack(self.gammas) if self.gammas else np.zeros((n, 0))
        blocks, ia, ip = [], 0, 0
        for fn, na, nphi in self.laws:
            blocks.append((fn, slice(ia, ia + na), slice(ip, ip + nphi)))
            ia, ip = ia + na, ip + nphi
        return J, np.array(self.offsets, dtype=float), GX, blocks


def build_system(setup: Setup, options: RigOptions | None = None, prescribe_left_wheel: bool = False,
                 mount_loss_omega: float | None = None) -> RigSystem:
    """Assemble the descriptor equations of `setup` and reduce them to a `RigSystem`.

    `mount_loss_omega` (rad/s) turns a top-mount loss factor η into the viscous c = η k/ω_ref in A; with
    None the loss factor must be supplied per run through `make_rhs(mount_damping_extra=...)`.
    Steps: the state layout, the kinematics, the mechanics (M, C, K and the mounts), the hydraulics (line
    inertance and resistance, line compliance, bypasses, the gas and valve blocks), friction, and the
    reduction by the prescribed left wheel.
    """
    opts = options or RigOptions()
    law = setup.law
    mount = law.mount if setup.hydraulic else None  # (k, c, η)
    lay, bypass = _layout(setup, mount is not None)
    kin = _kinematics(setup.half_track, lay.nc, mount is not None)
    K, C, Mc, mount_c = _mechanics(setup, opts, kin, mount, mount_loss_omega)
    d = _Descriptor(MX=np.eye(lay.n), AX=np.zeros((lay.n, lay.n)))
    d.AX[:lay.nc, lay.vel] = np.eye(lay.nc)
    gas_args = inflow = None
    if setup.hydraulic:
        Mc, C, gas_args, inflow = _hydraulics(setup, lay, kin, d, Mc, C, bypass)
    _friction_block(law, opts, lay, kin, d)
    info: dict = {}
    if mount:
        zi = [lay.coord_names.index("z_l"), lay.coord_names.index("z_r")]
        if np.linalg.eigvalsh(Mc[np.ix_(zi, zi)]).min() < 1e-6:
            Mc[zi, zi] += opts.mount_node_mass_fallback
            info["mount_node_mass_added"] = opts.mount_node_mass_fallback
    vel = lay.vel
    d.MX[vel, vel] = Mc
    d.AX[vel, :lay.nc] = -K
    d.AX[vel, vel] += -C
    A1X = np.zeros((lay.n, lay.n))
    A1X[vel, vel] = -(kin.H.T @ kin.H)
    J, j0, GX, blocks = d.nonlinear()
    names = lay.names()
    red = _reduce(d.MX, d.AX, A1X, J, GX, lay.nc, ["y_wl"] if prescribe_left_wheel else [], lay.coord_names)
    p_idx = red.pop("prescribed_idx")
    if inflow is not None:
        inflow = _reduce_rows(inflow, red["free"], *p_idx)
    return RigSystem(setup=setup, options=opts, state_names=[names[i] for i in red.pop("free")], j0=j0,
                     blocks=blocks, gas_args=gas_args, inflow=inflow, mount_damping=mount_c, info=info, **red)


def _layout(setup: Setup, mount: bool) -> tuple[_Layout, tuple | None]:
    """The states' layout, and the bypass matrices (D, conductances, Bu) or None."""
    law, hyd = setup.law, setup.hydraulic
    compl = hyd and law.bulk_modulus is not None
    thermal = hyd and setup.thermal_time_constant is not None
    lay = _Layout(coord_names=list(COORDS) + (["z_l", "z_r"] if mount else []), extra_names=[],
                  compl=compl, thermal=thermal)
    if compl:
        lay.extra_names += [f"P:{i + 1}" for i in range(4)] + [f"Q:{i + 1}" for i in range(4)]
    if thermal:
        lay.extra_names += ["gas_temp:A", "gas_temp:B"]
    bypass = law.chamber_bypass if hyd else ()
    if not bypass:
        return lay, None
    # bypass flows Q_b, and the independent volumes U_b they have moved between circuits
    if compl:
        raise InputError("--effect", "chamber bypasses with a line compliance (effective bulk modulus) "
                         "are not implemented in the virtual rig")
    D, g_b, Bu = _bypass_matrices(bypass, _circuit_membership(setup))
    lay.nb, lay.nu = D.shape[1], Bu.shape[1]
    lay.extra_names += [f"Qb:{k + 1}" for k in range(lay.nb)] + [f"Ub:{k + 1}" for k in range(lay.nu)]
    return lay, (D, g_b, Bu)


def _kinematics(b: float, nc: int, mount: bool) -> _Kinematics:
    e_sl = np.zeros(nc)
    e_sl[:4] = [1.0, 0.0, -1.0, -b]
    e_sr = np.zeros(nc)
    e_sr[:4] = [0.0, 1.0, -1.0, b]
    H = np.zeros((2, nc))
    if not mount:
        return _Kinematics(e_sl, e_sr, np.eye(nc)[:2], np.vstack([e_sl, e_sr]), H)
    W = np.zeros((2, nc))
    W[0, 0], W[0, 4], W[1, 1], W[1, 5] = 1.0, -1.0, 1.0, -1.0
    H[0, [2, 3, 4]] = [-1.0, -b, 1.0]
    H[1, [2, 3, 5]] = [-1.0, b, 1.0]
    return _Kinematics(e_sl, e_sr, np.eye(nc)[:2], W, H)


def _mechanics(setup: Setup, opts: RigOptions, kin: _Kinematics, mount, mount_loss_omega: float | None):
    """K, C = Σ k e eᵀ over the springs and dampers (+ the mounts' k, c Hᵀ H), M, and the mount damping."""
    nc = kin.e_sl.size
    e_sl, e_sr, e_w = kin.e_sl, kin.e_sr, kin.e_w

    def assemble(side, tyre):
        return (side[0] * np.outer(e_sl, e_sl) + side[1] * np.outer(e_sr, e_sr)
                + tyre[0] * np.outer(e_w[0], e_w[0]) + tyre[1] * np.outer(e_w[1], e_w[1]))

    law = setup.law
    K = assemble(setup.suspension_stiffness, setup.tyre_stiffness)
    C = assemble(np.add(setup.suspension_damping, law.suspension_damping),
                 np.add(setup.tyre_damping, law.tyre_damping))
    if law.strut_damping:
        C += law.strut_damping * kin.W.T @ kin.W
    Mc = np.diag([*setup.unsprung_mass, setup.sprung_mass, setup.roll_inertia]
                 + [opts.mount_node_mass + (law.mount_mass if mount else 0.0)] * (nc - 4))
    mount_c = 0.0
    if mount:
        k_m, c_m, eta = mount
        K += k_m * kin.H.T @ kin.H
        mount_c = c_m
        if eta > 0 and mount_loss_omega is not None:
            mount_c += eta * k_m / mount_loss_omega
        C += mount_c * kin.H.T @ kin.H
    return K, C, Mc, mount_c


def _hydraulics(setup: Setup, lay: _Layout, kin: _Kinematics, d: _Descriptor, Mc, C, bypass):
    """Line inertance (added mass Gᵀ L G) and resistance, the accumulator valve, the line compliance's
    nodes, the bypasses, and the gas and valve blocks.  Returns M, C, where the gas arguments sit and the
    rows (2, n) of each accumulator's net inflow."""
    law, vel, iP, iQ = setup.law, lay.vel, lay.iP, lay.iQ
    compl, nb = lay.compl, lay.nb
    G = np.diag(setup.areas) @ S_CHAMBERS @ kin.W  # (4, nc): piston outflows q = G ċ
    L_p = setup.branch_inertance / 2.0 if compl else setup.branch_inertance
    R_p = setup.branch_resistance / 2.0 if compl else setup.branch_resistance
    r = law.valve_slope if law.valve_excess is not None else 1.0
    Mc = Mc + G.T @ np.diag(L_p) @ G
    C = C + G.T @ np.diag(R_p + r * setup.valve_loss) @ G
    Pc = _circuit_membership(setup)  # chamber -> circuit
    N = Pc.T @ G  # (2, nc): net volume displaced into each circuit
    k_acc = setup.accumulator_valve_loss
    MX, AX = d.MX, d.AX
    if compl:
        Ci = setup.branch_compliance
        MX[iP:iP + 4, iP:iP + 4] = np.diag(Ci)
        MX[iQ:iQ + 4, iQ:iQ + 4] = np.diag(setup.branch_inertance / 2.0)
        AX[vel, iP:iP + 4] = -G.T  # node pressure acts on the pistons
        AX[iP:iP + 4, vel] = G  # C Ṗ = q − Q
        AX[iP:iP + 4, iQ:iQ + 4] = -np.eye(4)
        AX[iQ:iQ + 4, iP:iP + 4] = np.eye(4)  # (L/2) Q̇ = P − (R/2) Q − Δp_J
        AX[iQ:iQ + 4, iQ:iQ + 4] = -np.diag(setup.branch_resistance / 2.0) - k_acc * Pc @ Pc.T
    else:
        C = C + k_acc * N.T @ N
    if nb:
        D, g_b, Bu = bypass
        _bypass(D, g_b, Bu, Pc, AX, MX, G, L_p, R_p + r * setup.valve_loss, k_acc * Pc @ Pc.T, vel, lay.qb,
                lay.ub)
    gas, inflow = _gas_block(setup, lay, d, N, Pc, bypass)
    if law.valve_excess is not None and r < 1.0:
        _valve_block(setup, lay, d, G, r, bypass)
    return Mc, C, gas, inflow


def _gas_block(setup: Setup, lay: _Layout, d: _Descriptor, N, Pc, bypass) -> tuple[slice, np.ndarray]:
    """The accumulators' gas law on w = V/V_m = 1 − (N c − Σ C P)/V_m, with the temperature ϑ and the net
    inflow ṅ when the gas is thermal.  Returns where w (and ϑ) sit among the nonlinear arguments, and the
    rows (2, n) of ṅ."""
    law, n, vel = setup.law, lay.n, lay.vel
    iP, iQ, iT, qb, ub = lay.iP, lay.iQ, lay.iT, lay.qb, lay.ub
    Vm, pm = setup.circuit_mean_gas_volume, setup.mean_pressure_abs  # (2,): per circuit
    w_rows = np.zeros((2, n))
    w_rows[:, :lay.nc] = -N / Vm[:, None]
    nd_rows = np.zeros((2, n))  # net inflow ṅ into each circuit's gas
    g_p = np.zeros((n, 2))  # where the gas pressure acts
    if lay.compl:
        w_rows[:, iP:iP + 4] = (Pc * setup.branch_compliance[:, None]).T / Vm[:, None]
        nd_rows[:, iQ:iQ + 4] = Pc.T
        g_p[iQ:iQ + 4, :] = -Pc
    else:
        nd_rows[:, vel] = N
        g_p[vel, :] = -N.T
    if lay.nb:
        D, _, Bu = bypass
        w_rows[:, ub] = Bu / Vm[:, None]
        nd_rows[:, qb] = -Pc.T @ D
        g_p[qb, :] = D.T @ Pc
    if not lay.thermal:
        return d.add_block(w_rows, [1.0, 1.0], g_p, _gas_law(pm, setup.polytropic_index)), nd_rows
    t_rows = np.zeros((2, n))
    t_rows[:, iT:iT + 2] = np.eye(2)
    g_t = np.zeros((n, 2))
    g_t[iT:iT + 2] = np.eye(2)
    d.AX[iT:iT + 2, iT:iT + 2] = -(setup.polytropic_index / setup.thermal_time_constant) * np.eye(2)
    args = d.add_block(np.vstack([w_rows, t_rows, nd_rows]), [1.0, 1.0] + [0.0] * 4, np.hstack([g_p, g_t]),
                       law.gas_thermal_law(pm, Vm, setup.polytropic_index))
    return slice(args.start, args.start + 4), nd_rows


def _valve_block(setup: Setup, lay: _Layout, d: _Descriptor, G, r: float, bypass) -> None:
    """The cylinder valves' excess law beyond r k_v q, on the branch flows q = G ċ (− D Q_b)."""
    n, vel = lay.n, lay.vel
    q_rows = np.zeros((4, n))
    q_rows[:, vel] = G
    g_v = np.zeros((n, 4))
    g_v[vel] = -G.T
    if lay.nb:
        D = bypass[0]
        q_rows[:, lay.qb] = -D
        g_v[lay.qb] = D.T
    d.add_block(q_rows, [0.0] * 4, g_v, setup.law.valve_excess(setup.valve_loss * (1.0 - r)))


def _friction_block(law: RigLaw, opts: RigOptions, lay: _Layout, kin: _Kinematics, d: _Descriptor) -> None:
    """Smoothed Coulomb friction on the struts' relative velocities δ̇ and the wheels' guide bearings; an
    effect's own strut friction law (`RigLaw.strut_friction_law`) is a block of its own."""
    f_strut = law.strut_friction
    own = law.strut_friction_law is not None and f_strut > 0
    if not (f_strut > 0 or opts.guide_friction_force > 0):
        return
    n, vel = lay.n, lay.vel
    rows = np.zeros((4, n))
    rows[:2, vel] = kin.W  # strut relative velocities δ̇
    rows[2:, vel] = kin.e_w  # wheel velocities (guide bearings)
    g_f = np.zeros((n, 4))
    g_f[vel, :2] = -kin.W.T
    g_f[vel, 2:] = -kin.e_w.T
    if own:
        d.add_block(rows[:2], [0.0] * 2, g_f[:, :2], law.strut_friction_law(f_strut))
        if opts.guide_friction_force > 0:
            forces = np.full(2, opts.guide_friction_force)
            d.add_block(rows[2:], [0.0] * 2, g_f[:, 2:], _friction(forces, opts.friction_velocity))
        return
    forces = np.array([f_strut, f_strut, opts.guide_friction_force, opts.guide_friction_force])
    d.add_block(rows, [0.0] * 4, g_f, _friction(forces, opts.friction_velocity))


def _reduce(MX, AX, A1X, J, GX, nc: int, presc: list[str], coord_names: list[str]) -> dict:
    """Solve the descriptor system for Ẋ with the coordinates `presc` prescribed (u = [y, ẏ, ÿ] given):
    Ẋ = A x + B_u u + F φ + …, the per-run mount damping A1, B1, the force map and the output maps."""
    n = MX.shape[0]
    p_pos = [coord_names.index(c) for c in presc]
    p_vel = [nc + k for k in p_pos]
    free = [i for i in range(n) if i not in p_pos + p_vel]
    Minv = np.linalg.inv(MX[np.ix_(free, free)])

    def inputs(X, mass):  # columns of prescribed positions, velocities, accelerations (−M)
        return np.hstack([X[np.ix_(free, p_pos)], X[np.ix_(free, p_vel)], -mass[np.ix_(free, p_vel)]]) \
            if presc else np.zeros((len(free), 0))

    Ju = _reduce_rows(J, free, p_pos, p_vel)[1]
    Gy = np.zeros((n, 4))
    Gy[nc:2 * nc, :] = np.eye(nc)[:, :4]
    out_x = np.zeros((len(free), 4))
    out_u = np.zeros((3 * len(presc), 4))
    for k in range(4):
        if k in p_pos:
            out_u[2 * len(presc) + p_pos.index(k), k] = 1.0
        else:
            out_x[free.index(nc + k), k] = 1.0
    return dict(free=free, prescribed=list(presc), prescribed_idx=(p_pos, p_vel),
                A=Minv @ AX[np.ix_(free, free)],
                Bu=Minv @ inputs(AX, MX), A1=Minv @ A1X[np.ix_(free, free)],
                B1=Minv @ inputs(A1X, np.zeros_like(MX)), F=Minv @ GX[free], J=J[:, free], Ju=Ju,
                force_map=Minv @ Gy[free], out_x=out_x, out_u=out_u)


def _reduce_rows(rows: np.ndarray, free: list[int], p_pos: list[int], p_vel: list[int]):
    """Rows over X split into the free states' columns and the prescribed u = [y, ẏ, ÿ] columns (the
    accelerations enter no row)."""
    ru = (np.hstack([rows[:, p_pos], rows[:, p_vel], np.zeros((rows.shape[0], len(p_pos)))]) if p_pos
          else np.zeros((rows.shape[0], 0)))
    return rows[:, free], ru


def _circuit_membership(setup: Setup) -> np.ndarray:
    """Pc (4, 2): chamber i belongs to circuit j."""
    Pc = np.zeros((4, 2))
    for j, cn in enumerate(CIRCUITS):
        Pc[list(setup.circuit_chambers()[cn]), j] = 1.0
    return Pc


def _bypass_matrices(bypass, Pc: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """D (4, nb) of the bypasses, their conductances, and an orthonormal basis Bu (2, nu) of the volumes
    they move between the circuits (Pcᵀ D U = Bu u: only independent, non-conserved combinations are
    states, so the linearisation has no spurious zero eigenvalue)."""
    nb = len(bypass)
    D = np.zeros((4, nb))
    g = np.zeros(nb)
    for k, (i, j, cond) in enumerate(bypass):
        if not (0 <= i < 4 and 0 <= j < 4 and i != j) or not cond > 0:
            raise InputError("--effect", f"chamber bypass {k + 1}: needs two different chambers 0..3 and a "
                             f"positive conductance, got ({i}, {j}, {cond:g})")
        D[i, k], D[j, k], g[k] = 1.0, -1.0, cond
    U, sv, _ = np.linalg.svd(Pc.T @ D, full_matrices=False)
    return D, g, U[:, sv > 1e-9 * max(sv.max(), 1.0)]


def _bypass(D, g, Bu, Pc, AX, MX, G, L, Rv, Rj, vel, qb, ub) -> None:
    r"""Laminar bypasses between chambers (no line compliance), in the descriptor matrices.

    Bypass k carries Q_k = G_k (p_i − p_j) from chamber i to chamber j, so the circuits see the branch flows
    q = G ċ − D Q (D[i, k] = 1, D[j, k] = −1), and every chamber pressure is

        p = Pc Δp_gas + R_t q + L q̇ + Δp_excess(q),   R_t = diag(R + r k_v) + k_acc Pc Pcᵀ.

    The pistons feel −Gᵀ p; the bypass rows are Dᵀ p = diag(1/G_k) Q, i.e.

        Dᵀ L D Q̇ − Dᵀ L G c̈ = Dᵀ R_t G ċ − (Dᵀ R_t D + diag(1/G_k)) Q + Dᵀ Pc Δp_gas + Dᵀ Δp_excess,

    and the volumes moved between the circuits, u̇ = Buᵀ Pcᵀ D Q (Pcᵀ D U = Bu u), enter the gas volumes.
    The line inertance makes the mass matrix [G, −D]ᵀ L [G, −D] (+ mechanics) regular; the bypass time
    constants G_k (L_i + L_j) set the step.
    """
    Lm = np.diag(L)
    Rt = np.diag(Rv) + Rj
    if np.linalg.eigvalsh(D.T @ Lm @ D).min() <= 0:
        raise InputError("--effect", "a chamber bypass needs line inertance in the branches of both chambers")
    MX[vel, qb] = -G.T @ Lm @ D
    MX[qb, vel] = -D.T @ Lm @ G
    MX[qb, qb] = D.T @ Lm @ D
    AX[vel, qb] = G.T @ Rt @ D
    AX[qb, vel] = D.T @ Rt @ G
    AX[qb, qb] = -D.T @ Rt @ D - np.diag(1.0 / g)
    AX[ub, qb] = Bu.T @ Pc.T @ D


# --- nonlinear blocks (closures over their constants) -------------------------------------------------


def _gas_law(pm: float, n: float):
    def fn(w):  # w = V/V_m
        return pm * (w ** (-n) - 1.0)

    return fn


def _friction(forces: np.ndarray, v_eps: float):
    def fn(v):
        return forces * np.tanh(v * (1.0 / v_eps))

    return fn
