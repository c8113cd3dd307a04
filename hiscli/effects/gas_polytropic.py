r"""`gas_polytropic`: the accumulator gas process differs from the assumed one (heat transfer).

Config: `effects: {gas_polytropic: {n: 1.35, thermal_time_constant: 0.5 s}}`; `n` replaces the config's
polytropic index; the optional thermal time constant τ moves the gas between isothermal and polytropic
with frequency.  Null: n = the assumed index, no τ.

Frequency domain: the gas stiffness n p_m/V_m with the effective index (Pourmovahed & Otis form)

    n(s) = (1 + sτ)/(1 + sτ/n)      → 1 (isothermal) as ωτ → 0,  → n as ωτ → ∞,

complex in between (the gas spring dissipates: heat flows to the wall and back).

Virtual rig: the gas temperature ϑ = T/T_w − 1 (wall at the mean temperature T_w) obeys the gas energy
equation with heat exchange,

    ϑ̇ = −(n − 1)(1 + ϑ) V̇/V − (n/τ) ϑ,      p_gas = p_m (V_m/V)(1 + ϑ),

whose linearisation is the n(s) above (τ is the constant-pressure thermal time constant m c_p/(hA); the
constant-volume one is τ/n).  Without τ the gas is p = p_m (V_m/V)^n.

Candidate: `n` and the thermal rate 1/τ (1/s, null 0: no heat exchange within a cycle).  n is fitted
in 1..1.67 and plausible up to `N_PLAUSIBLE_MAX` (or the config's own index, if higher): at n = 1.65 the
gas spring is 18 % stiffer, as one with 15 % less gas, which is the accumulator's volume, not its process.
"""

from __future__ import annotations

from dataclasses import replace
from functools import partial
from typing import Annotated

import numpy as np

from hiscli.effects.base import Candidate, CandidateParam, Effect, FDElement, RigLaw
from hiscli.quantities import Pos, Strict, _q, _within

NAME = "gas_polytropic"
N_RANGE = (1.0, 1.67)  # isothermal to monatomic
# the plausible n of an accumulator's nitrogen: between isothermal (1) and its isentropic exponent, which
# real-gas effects raise above the ideal 1.40 (Peng-Robinson at 20 °C: 1.42 at 12 bar, 1.44 at 27 bar,
# 1.48 at 50 bar absolute); a fit above it is a stiffer gas spring asked of the index, not a gas process
N_PLAUSIBLE_MAX = 1.5
TAU_RANGE = (1e-4, 1e4)  # s, what the schema accepts
RATE_MAX = 100.0  # 1/s: the candidate's upper bound of 1/τ (isothermal below ~16 Hz·n)


class Params(Strict):
    n: Annotated[float, _q("dimensionless"), Pos, _within(*N_RANGE, "")]
    thermal_time_constant: Annotated[float, _q("time"), Pos, _within(*TAU_RANGE, "s")] | None = None


# --- frequency domain -------------------------------------------------------------------------------


def thermal_index(s: np.ndarray, n: float, tau: float) -> np.ndarray:
    """n(s) = (1 + sτ)/(1 + sτ/n): isothermal (1) at low frequency, n at high."""
    return (1.0 + s * tau) / (1.0 + s * tau / n)


def _with_gas(system, n: float, tau: float | None):
    """`system` (a hiscli.model HydraulicSystem) with the accumulator's index n and, with τ, n(s)."""
    law = None if tau is None else partial(thermal_index, n=n, tau=tau)
    return replace(system, accumulator=replace(system.accumulator, polytropic_index=n, index_law=law))


def _with_gas_vehicle(v, n: float, tau: float | None):
    """`v` (a hiscli.model Vehicle) with every circuit's accumulator at index n and, with τ, n(s)."""
    law = None if tau is None else partial(thermal_index, n=n, tau=tau)
    return replace(v, circuits=tuple(replace(c, accumulator=replace(c.accumulator, polytropic_index=n,
                                                                     index_law=law)) for c in v.circuits))


def fd_element(p: Params, cfg) -> FDElement:
    return FDElement(hydraulics=partial(_with_gas, n=p.n, tau=p.thermal_time_constant),
                     vehicle=partial(_with_gas_vehicle, n=p.n, tau=p.thermal_time_constant))


# --- virtual rig ------------------------------------------------------------------------------------


def gas_thermal_law(pm: float, vm: float, n: float):
    """a = [w (m), ϑ (m), ṅ (m)] -> [Δp_gas (m), −(n−1)(1+ϑ) V̇/V (m)] for m accumulators (two on the
    half-car rig, one per circuit on the post rig), w = V/V_m, ṅ the net inflow."""

    def fn(a):
        m = a.shape[-1] // 3
        w, th, nd = a[..., :m], 1.0 + a[..., m:2 * m], a[..., 2 * m:]
        return np.concatenate([pm * (th / w - 1.0), ((n - 1.0) / vm) * th * nd / w], axis=-1)

    return fn


def rig_law(p: Params, cfg, options) -> RigLaw:
    tau = p.thermal_time_constant
    return RigLaw(gas_index=p.n, gas_thermal_time_constant=tau,
                  gas_thermal_law=gas_thermal_law if tau is not None else None)


# --- candidate --------------------------------------------------------------------------------------


def candidate(cfg) -> Candidate:
    n0 = cfg.hydraulics.accumulator.polytropic_index

    def to_effect(v: dict) -> dict | None:
        n = float(np.clip(v["n"], *N_RANGE))
        rate = float(v.get("thermal_rate", 0.0))
        if rate < 1.0 / TAU_RANGE[1]:  # τ beyond what the schema holds: no exchange within any cycle
            return None if abs(n - n0) < 1e-12 else {"n": n}
        return {"n": n, "thermal_time_constant": float(np.clip(1.0 / rate, *TAU_RANGE))}

    return Candidate(
        NAME,
        (CandidateParam("n", n0, N_RANGE[0], N_RANGE[1], 0.1, n0 - 0.05, "",
                        plausible=(N_RANGE[0], max(N_PLAUSIBLE_MAX, n0))),
         CandidateParam("thermal_rate", 0.0, 0.0, RATE_MAX, 1.0, 1.0, "1/s",
                        limits=((0.0, "the adiabatic gas (no heat exchange)"),))),
        to_effect,
        "accumulator gas process (heat transfer)",
        "amplitude-independent shift of the gas-spring modes (AO roll, AS bounce); with heat exchange the "
        "gas spring softens toward isothermal at low frequency and dissipates",
    )


EFFECT = Effect(NAME, Params, fd_element, rig_law, candidate,
                summary="accumulator gas process differs from the assumed polytropic index")
