r"""How the virtual rig steps a run: batched RK4, or exponential integration when the run is stiff.

RK4 (`hiscli.rig.integrate.rk4`) takes dt = 1/(fs·k), k the least integer with |λ|max·dt ≤ 1.5 (the
linearisation's spectral radius, inside RK4's stability region ≈ 2.8) and ω·dt ≤ 0.3 for the drive or the
shortest pulse (`RigOptions.step_rate_limit`, `drive_phase_limit`).  A stiff top mount (the rod node between
the mount spring and the cylinder, with only the line inertance as mass) or a stiff line compliance (node
capacitances V/β) puts |λ|max at 1e4–1e5 /s, so RK4 needs tens to hundreds of steps per sample although
nothing that fast is driven.

Above `STIFF_RATE_PER_S` a run may be integrated by ETDRK4 (`hiscli.rig.integrate.etdrk4`) on the split

    Ẋ = L x + N(t, x),   L = ∂Ẋ/∂x at the equilibrium (`RigSystem.jacobian`, per run with its mount damping),
                          N = Ẋ − L x  (the drive, the pushes and what the nonlinear blocks add beyond L).

The linear part, stiff modes included, is integrated exactly (e^{hL} and the φ-functions of hL); the step
only has to follow N.  k is the least integer with

- ω·dt ≤ 0.3 (as for RK4);
- no numerical resonance: each step's small quadrature error of N in a stiff mode λ (|λ|h > 1) accumulates
  to that error/|1 − e^{λh}|, which is large for a lightly damped mode (the line compliance's Helmholtz
  modes, ζ ≈ 2e-4) when ωₛh is near a multiple of 2π; so |1 − e^{λh}| ≥ `RESONANCE_MIN` for every such mode;
- stability on the linearisations the nonlinear blocks can reach, from their slopes at the equilibrium
  (x' = L x, exact) to none at all (x' = A x: friction saturated, valves at their incremental slope, no gas
  stiffness) and half way: the spectral radius of the step's amplification matrix ≤ 1 + `STABILITY_TOL`;
- accuracy where a nonlinear block is steep: h·ρ(J0 − A) ≤ `NONLINEAR_RATE_LIMIT` (0.5), J0 − A the nonlinear
  blocks' slopes at rest, the rates N must follow (∂N/∂x = J − J0 ranges over −(J0 − A) … 0).  Stiffness that
  is linear (top mounts, line compliance: in A) leaves ρ(J0 − A) small and the plans as they were.

The accuracy rule's measurement: fullcar-roll-his with dry friction F tanh(δ̇/v_ε) (v_ε = 0.5 mm/s) in every
strut, ρ(J0 − A) ≈ F/v_ε over the wheel mass (557 /s at 10 N, 1114 /s at 20 N), a noise-free bounce sine at
5, 9, 13 Hz, |T| of every accelerometer against RK4 at 40 substeps: ETDRK4's error is ≈ 4e-3 at
h·ρ = 1.1, 3–7e-4 at 0.74 and 2–4e-4 at 0.56, at both forces (one 2 ms step at 20 N, the stability-only
plan: 3.8e-2; at 200 Hz, 40 N, its one 5 ms step: 25–53 %).  With the rule such runs go to RK4 by the cost
rule (20 N: 2 substeps at 500 Hz, 5 at 200 Hz), within 4.2e-4 of the reference from 10 to 40 N at 200 and
500 Hz; tests/test_postrig_accuracy.py.  The half-car rig's campaigns have ρ(J0 − A) ≤ 66 /s (1.5 N
friction, the valve knee) and keep their plans.

The choice is by cost.  An ETDRK4 step evaluates f four times, as RK4 does, plus ten (batch, n) × (n, n)
products; measured per step on the rig's batches (79 sweep steps, 8 decay events; n = 6–16 states; CPU time on
the 2-core machine), ETDRK4 costs 0.7–1.1× an RK4 step with one L, 1.4–1.55× with one L per run (a mount loss
factor) or on the 8-event decays.  So ETDRK4 is used when k_ETD · `ETDRK4_STEP_COST` < k_RK4, with the
conservative `ETDRK4_STEP_COST` = 1.6; otherwise RK4.  Its plan costs ~15 ms (a few 4n × 4n exponentials).
At fs = 200 Hz the drive alone asks k ≥ 3 in a sweep to 20 Hz and k ≥ 1–2 in free decay, and RK4 needs
k = ⌈|λ|max/300 /s⌉, so ETDRK4 wins from |λ|max ≈ 1000–1500 /s: a moderate top mount (2.7e7 N/m, |λ|max
3835 /s: RK4 13 substeps, ETDRK4 3 in a sweep, 2 in a decay), the committed mount (6e6 N/m, 1814 /s: 7
against 3 and 2) and fluid compliance (β = 6e8 Pa, 3962 /s: 14 against 4 and 2).

Below `STIFF_RATE_PER_S` (1000 /s) ETDRK4 is not considered (RK4 takes at most 4 substeps there at
200 Hz); the nominal run and the committed campaigns other than the mount's and the fluid compliance's
(|λ|max ≤ 92 /s) stay RK4 bit-for-bit.  `RigOptions.substeps` (a fixed k) also keeps RK4.

Accuracy (measured): at the campaigns' fs = 200 Hz, ±2.6 mm, 12–20 Hz, the accelerations of a 3e7 N/m mount
or β = 1e10 Pa differ from ETDRK4 at ten steps per sample by < 6e-4 m/s² at the chosen k = 3, against an
accelerometer noise of 0.02 m/s²; at the resonant k = 1, 2, 4 of β = 1e10 Pa it would be 3–4e-3 m/s².  In
free decay the pushes' ends (kinks of the force within a step) leave errors up to ≈ 3e-3 m/s² for a moment.
tests/test_rig_stiff.py checks halving the step, RK4 and the linear limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from hiscli.rig.integrate import amplification, etdrk4, etdrk4_coefficients, rk4

if TYPE_CHECKING:
    from hiscli.rig.equations import RigSystem

STIFF_RATE_PER_S = 1000.0  # |λ|max above which ETDRK4 is considered (RK4 steps below 1.5 ms)
ETDRK4_STEP_COST = 1.6  # an ETDRK4 step against an RK4 step (measured 0.7–1.55; see the docstring)
STABILITY_TOL = 1e-6  # amplification ≤ 1 + this on the test linearisations
NONLINEAR_RATE_LIMIT = 0.5  # ETDRK4: h·ρ(J0 − A) ≤ this (N follows the nonlinear blocks' slopes)
RESONANCE_MIN = 0.5  # least |1 − e^{λh}| of every mode with |λ|h > 1 (error accumulation ≤ 2 steps' worth)


@dataclass(frozen=True)
class StepPlan:
    """The integrator of one run: method, substeps per sample, the linearisation's spectral radius, and for
    ETDRK4 the linear part L (n, n) or (batch, n, n) and its step matrices."""

    method: str  # "rk4" or "etdrk4"
    substeps: int
    rate: float
    rk4_substeps: int
    linear: np.ndarray | None = None
    coefficients: tuple | None = None

    def run(self, f, x0: np.ndarray, dt: float, n_steps: int, **kw):
        """Integrate as `rk4` does (same arguments and records) with this plan's method."""
        if self.method == "rk4":
            return rk4(f, x0, dt, n_steps, **kw)
        return etdrk4(f, self.linear, x0, dt, n_steps, coefficients=self.coefficients, **kw)

    def record(self, dt: float) -> dict:
        """The truth sidecar's `integrator` entry."""
        out = {"method": self.method, "dt_s": dt, "substeps": self.substeps,
               "max_linear_rate_per_s": self.rate}
        if self.method != "rk4":
            out |= {"linear_part": "jacobian at equilibrium", "rk4_substeps": self.rk4_substeps}
        return out


def rk4_substeps(system: RigSystem, fs: float, omega_max: float, cb_max: float = 0.0) -> tuple[int, float]:
    """RK4's k and |λ|max (see the module docstring)."""
    o = system.options
    rate = system.max_stable_rate(cb_max)
    if o.substeps is not None:
        return int(o.substeps), rate
    dt = 1.0 / fs
    k = max(1, math.ceil(dt * rate / o.step_rate_limit), math.ceil(dt * omega_max / o.drive_phase_limit))
    return k, rate


def plan_steps(system: RigSystem, fs: float, omega_max: float, cb: np.ndarray | None = None,
               force: str | None = None) -> StepPlan:
    """The plan of a run sampled at `fs`, driven up to `omega_max`, with per-run mount damping `cb`
    (batch,) or None.  `force` = "rk4" or "etdrk4" overrides the choice (tests, benchmarks)."""
    cb_max = float(np.max(cb)) if cb is not None else 0.0
    k4, rate = rk4_substeps(system, fs, omega_max, cb_max)
    rk = StepPlan("rk4", k4, rate, k4)
    stiff = system.options.substeps is None and rate > STIFF_RATE_PER_S
    if force == "rk4" or (force is None and not stiff):
        return rk
    J0 = system.jacobian()
    L_worst = J0 + cb_max * system.A1
    lam = np.linalg.eigvals(L_worst)
    tests = (system.A + cb_max * system.A1, 0.5 * (system.A + J0) + cb_max * system.A1)
    dt = 1.0 / fs
    k_drive = max(1, math.ceil(dt * omega_max / system.options.drive_phase_limit))
    k_min = max(k_drive, nonlinear_substeps(system, J0, dt))
    k_max = max(k4, k_min) if force else math.ceil(k4 / ETDRK4_STEP_COST) - 1  # cheaper than RK4
    for k in range(k_min, k_max + 1):
        if not _resonance_free(lam, dt / k):
            continue
        coef = etdrk4_coefficients(L_worst, dt / k)
        if all(amplification(J, coef) <= 1.0 + STABILITY_TOL for J in tests):
            break
    else:  # no ETDRK4 step cheaper than RK4's
        if force is None:
            return rk
    if cb is not None:
        L = J0[None] + np.asarray(cb, dtype=float)[:, None, None] * system.A1[None]
        coef = etdrk4_coefficients(L, dt / k)
    else:
        L = L_worst
    return StepPlan("etdrk4", k, rate, k4, L, coef)


def nonlinear_substeps(system: RigSystem, J0: np.ndarray, dt: float) -> int:
    """ETDRK4's least k for accuracy: ρ(J0 − A)·dt/k ≤ `NONLINEAR_RATE_LIMIT` (see the module docstring)."""
    rate = float(np.max(np.abs(np.linalg.eigvals(J0 - system.A))))
    return max(1, math.ceil(dt * rate / NONLINEAR_RATE_LIMIT))


def _resonance_free(lam: np.ndarray, h: float) -> bool:
    """No lightly damped stiff mode near a multiple of 2π per step (see the module docstring)."""
    stiff = np.abs(lam) * h > 1.0
    return not np.any(stiff) or float(np.min(np.abs(1.0 - np.exp(lam[stiff] * h)))) >= RESONANCE_MIN
