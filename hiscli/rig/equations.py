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
  piston seal, a bypass valve), see `hiscli.rig.assembly._bypass`.

Form of the equations
---------------------
The descriptor system M_X Ẋ = A_X X + Γ φ(J X + j0) + b(t) over X = [c, ċ, extras] is reduced by the
prescribed coordinates (the driven left wheel: u = [y, ẏ, ÿ] given) and solved for Ẋ once, at build time:

    Ẋ = A x + B_u u + F φ(J x + J_u u + j0) + g p(t),

a Lur'e form: three small matrix products and a few elementwise nonlinearities per evaluation, for all
runs of the batch at once.

Where it is written: `resolve_setup` (here) translates the config into a `Setup` (`hiscli.rig.physical`,
with the lumped line terms) and the effects' laws (`hiscli.rig.laws`); `build_system`
(`hiscli.rig.assembly`) assembles the descriptor system block by block and reduces it to a `RigSystem`
(`hiscli.rig.system`), which evaluates the right-hand side.
"""

from __future__ import annotations

from hiscli.config.schema import RigConfig
from hiscli.config.setup import S_CHAMBERS, resolve_setup_si
from hiscli.effects.base import RigLaw
from hiscli.rig.assembly import build_system
from hiscli.rig.laws import combine_laws, effect_laws, merge_effects
from hiscli.rig.physical import COORDS, RigOptions, Setup, _lumped_hydraulics
from hiscli.rig.system import RigSystem

__all__ = ["COORDS", "S_CHAMBERS", "RigOptions", "RigSystem", "Setup", "build_system", "combine_laws",
           "effect_laws", "merge_effects", "resolve_setup"]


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
