r"""How the virtual rig steps a run: batched RK4, or exponential integration when the run is stiff.

RK4 (`hiscli.rig.integrate.rk4`) takes dt = 1/(fs·k), k the least integer with |λ|max·dt ≤ 1.5 (the
linearisation's spectral radius, inside RK4's stability region ≈ 2.8) and ω·dt ≤ 0.3 for the drive or the
shortest pulse (`RigOptions.step_rate_limit`, `drive_phase_limit`).  A stiff top mount (the rod node between
the mount spring and the cylinder, with only the line inertance as mass) or a stiff line compliance (node
capacitances V/β) puts |λ|max at 1e4–1e5 /s, so RK4 needs tens to hundreds of steps per sample although
nothing that fast is driven.

Above `STIFF_RATE_PER_S` the run is integrated by ETDRK4 (`hiscli.rig.integrate.etdrk4`) on the split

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
  stiffness) and half way: the spectral radius of the step's amplification matrix ≤ 1 + `STABILITY_TOL`.

If that needs as many steps as RK4, RK4 is used.

Below `STIFF_RATE_PER_S` nothing changes: every committed campaign (rig_data/, |λ|max ≤ 3962 /s) is RK4
bit-for-bit.  `RigOptions.substeps` (a fixed k) also keeps RK4.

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

STIFF_RATE_PER_S = 4000.0  # |λ|max above which a run is stiff (RK4 steps below 0.375 ms)
STABILITY_TOL = 1e-6  # amplification ≤ 1 + this on the test linearisations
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
    for k in range(k_drive, max(k4, k_drive) + 1):
        if not _resonance_free(lam, dt / k):
            continue
        coef = etdrk4_coefficients(L_worst, dt / k)
        if all(amplification(J, coef) <= 1.0 + STABILITY_TOL for J in tests):
            break
    else:  # as many steps as RK4 would take: no gain
        if force is None:
            return rk
    if cb is not None:
        L = J0[None] + np.asarray(cb, dtype=float)[:, None, None] * system.A1[None]
        coef = etdrk4_coefficients(L, dt / k)
    else:
        L = L_worst
    return StepPlan("etdrk4", k, rate, k4, L, coef)


def _resonance_free(lam: np.ndarray, h: float) -> bool:
    """No lightly damped stiff mode near a multiple of 2π per step (see the module docstring)."""
    stiff = np.abs(lam) * h > 1.0
    return not np.any(stiff) or float(np.min(np.abs(1.0 - np.exp(lam[stiff] * h)))) >= RESONANCE_MIN
