r"""First-harmonic describing functions of the amplitude-dependent elements.

Each returns the ratio of the equivalent linear coefficient at amplitude to the small-amplitude one
(or the equivalent coefficient itself), vectorised over frequency.

- Gas law, p = p_m (V_m/V)^n with V = V_m − V̂ sin φ (ε = V̂/V_m):
      r(ε) = (1/(π n ε)) ∫₀^{2π} (1 − ε sin φ)^{−n} sin φ dφ = 1 + (n+1)(n+2) ε²/8 + O(ε⁴),
  the stiffening of the gas spring at volume swing ε (first harmonic; the mean shift is dropped).
- Valve bleed → blow-off (`valve_nonlinearity`): Δp = k_v q up to the knee flow q_k, slope r·k_v above.
  Under q = Q̂ sin φ:  k_eq/k_v = r + (1 − r)·N_sat(q_k/Q̂),
      N_sat(a) = (2/π)(asin a + a√(1 − a²)) for a < 1, and 1 for a ≥ 1.
- Dry friction F·tanh(v/v_ε) under v = V̂ cos ωt (V̂ = ω X̂): an equivalent viscous
      c_eq = (F/(π V̂)) ∫₀^{2π} tanh(V̂ sin φ / v_ε) sin φ dφ  →  4F/(π V̂)  (Coulomb) for V̂ ≫ v_ε,
  and F/v_ε (a stuck strut's pre-sliding damping) for V̂ → 0.  v_ε = 0.5 mm/s regularises stick;
  it is a numerical scale, not a fitted parameter.
"""

from __future__ import annotations

import numpy as np

_PHI = np.linspace(0.0, 2.0 * np.pi, 128, endpoint=False)  # periodic trapezoid: spectral accuracy
_SIN = np.sin(_PHI)
EPS_MAX = 0.9  # beyond this the gas volume nearly vanishes within a cycle: flagged by the caller


def gas_law_df(eps: np.ndarray, n: float) -> np.ndarray:
    """r(ε): first-harmonic gas stiffness at relative volume swing ε over the linear n p_m/V_m."""
    eps = np.clip(np.asarray(eps, dtype=float), 0.0, EPS_MAX)
    small = eps < 1e-6
    e = np.where(small, 1e-6, eps)[..., None]
    p1 = np.mean((1.0 - e * _SIN) ** (-n) * _SIN, axis=-1) * 2.0  # (1/π)∫ = 2·mean over the period
    r = p1 / (n * e[..., 0])
    return np.where(small, 1.0, r)


def saturation_df(a: np.ndarray) -> np.ndarray:
    """N_sat(a) for a unit-slope saturation at a (in units of the amplitude)."""
    a = np.asarray(a, dtype=float)
    ac = np.clip(a, 0.0, 1.0)
    n = (2.0 / np.pi) * (np.arcsin(ac) + ac * np.sqrt(1.0 - ac**2))
    return np.where(a >= 1.0, 1.0, n)


def valve_df(flow_amplitude: np.ndarray, knee_flow: float, slope_ratio: float) -> np.ndarray:
    """k_eq/k_v of a valve whose incremental loss coefficient drops to slope_ratio·k_v past the knee."""
    q = np.maximum(np.asarray(flow_amplitude, dtype=float), 1e-300)
    return slope_ratio + (1.0 - slope_ratio) * saturation_df(knee_flow / q)


FRICTION_VELOCITY = 5e-4  # m/s, v_ε
_PHI_F = np.linspace(0.0, 2.0 * np.pi, 1024, endpoint=False)  # finer: tanh is steep where V̂ ≫ v_ε
_SIN_F = np.sin(_PHI_F)


def coulomb_df(force: float, omega: np.ndarray, displacement_amplitude: np.ndarray,
               velocity_scale: float = FRICTION_VELOCITY) -> np.ndarray:
    """Equivalent viscous damping (N s/m) of dry friction F·tanh(v/v_ε) at amplitude X̂ and ω."""
    v = np.asarray(omega, dtype=float) * np.asarray(displacement_amplitude, dtype=float)
    u = (v / velocity_scale)[..., None] * _SIN_F
    tiny = v < 1e-9 * velocity_scale
    vv = np.where(tiny, 1.0, v)
    c = 2.0 * force * np.mean(np.tanh(u) * _SIN_F, axis=-1) / vv  # (F/(π V̂))·∫ = 2F·mean/V̂
    return np.where(tiny, force / velocity_scale, c)
