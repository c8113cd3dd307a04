r"""First-harmonic describing function of the nominal model's amplitude-dependent element, the gas law.

The effects' describing functions (valve blow-off, dry friction) live in their modules (hiscli.effects);
the model iterates all of them to a fixed point (`vehicle_effects.response`, `HalfCar.response`).

- Gas law, p = p_m (V_m/V)^n with V = V_m − V̂ sin φ (ε = V̂/V_m):
      r(ε) = (1/(π n ε)) ∫₀^{2π} (1 − ε sin φ)^{−n} sin φ dφ = ₂F₁((n+1)/2, (n+2)/2; 2; ε²)
           = 1 + (n+1)(n+2) ε²/8 + O(ε⁴),
  the stiffening of the gas spring at volume swing ε (first harmonic).  The series: expand
  (1 − x)^{−n} = Σ (n)_k x^k/k!; only odd k = 2m+1 survive the period, with
  ∫ sin^{2m+2} φ dφ = 2π (½)_{m+1}/(m+1)!, and the terms are those of ₂F₁ in ε².
- Its mean over the cycle (the zeroth harmonic), from the even k = 2m with ∫ sin^{2m} φ dφ = 2π (½)_m/m!:
      m(ε) = (1/2π) ∫₀^{2π} (1 − ε sin φ)^{−n} dφ = ₂F₁(n/2, (n+1)/2; 1; ε²) = 1 + n(n+1) ε²/4 + O(ε⁴),
  the pressure's rise at a fixed mean volume, and through the static stiffness the mean volume it sets
  (`vehicle_effects.mean_gas_volumes`).
"""

from __future__ import annotations

import numpy as np
from scipy.special import hyp2f1

EPS_MAX = 0.9  # beyond this the gas volume nearly vanishes within a cycle: flagged by the caller


def gas_law_df(eps: np.ndarray, n: float) -> np.ndarray:
    """r(ε): first-harmonic gas stiffness at relative volume swing ε over the linear n p_m/V_m."""
    eps = np.clip(np.asarray(eps, dtype=float), 0.0, EPS_MAX)
    return hyp2f1(0.5 * (n + 1.0), 0.5 * (n + 2.0), 2.0, eps * eps)


def gas_law_mean(eps: np.ndarray, n: float) -> np.ndarray:
    """m(ε): the gas pressure's mean over a cycle of relative volume swing ε, over p_m (ε clipped)."""
    eps = np.clip(np.asarray(eps, dtype=float), 0.0, EPS_MAX)
    return hyp2f1(0.5 * n, 0.5 * (n + 1.0), 1.0, eps * eps)
