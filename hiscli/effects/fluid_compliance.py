r"""`fluid_compliance`: entrained air or hose-wall compliance lowering the effective bulk modulus.

Config: `effects: {fluid_compliance: {bulk_modulus: 6e8 Pa}}`: every line and chamber at the effective bulk
modulus β_e.  Null: the nominal bulk moduli (absent).

Frequency domain: every line and chamber at β_e; incompressible `rl` lines become lumped π-sections
(shunt C/2, series R + sL, shunt C/2, C = A l/β_e, linear friction) so that the compliance acts.

Virtual rig: one pressure node per branch at the middle of its lines (a T-section) with compliance
C_i = V_i/β_e on the branch's fluid volume (lines + chamber dead volume); see `hiscli.rig.equations`.

Candidate: the added compliance x = 1/β_e − 1/β_0 (1/Pa, null 0), with 1/β_0 = 0 for incompressible
(`rl`) lines.  A fitted x whose β_e would exceed the schema's top (1e11 Pa) is the null.
"""

from __future__ import annotations

from dataclasses import fields, replace
from functools import partial

from hiscli.effects.base import Candidate, CandidateParam, Effect, FDElement, RigLaw
from hiscli.quantities import BulkModulus, Strict

NAME = "fluid_compliance"
BETA_MAX = 1e11  # Pa, the schema's top
BETA_MIN = 1e5


class Params(Strict):
    bulk_modulus: BulkModulus


def _at_beta(spec, beta: float):
    return replace(spec, bulk_modulus=beta) if "bulk_modulus" in {f.name for f in fields(spec)} else spec


def _compressible(system, beta: float, circuits) -> object:
    """`system` with the fluid at β, `circuits`, and rl lines made compressible (lumped, linear friction)."""
    extra = {"line_model": "lumped", "line_friction": "linear"} if system.line_model == "rl" else {}
    return replace(system, fluid=replace(system.fluid, bulk_modulus=beta), circuits=circuits, **extra)


def with_effective_bulk_modulus(system, beta: float):
    """`system` (a hiscli.model HydraulicSystem) with every line and chamber at β."""
    circuits = {k: (tuple(_at_beta(s, beta) for s in lt), tuple(_at_beta(s, beta) for s in rt))
                for k, (lt, rt) in system.circuits.items()}
    return _compressible(system, beta, circuits)


def vehicle_at_bulk_modulus(v, beta: float):
    """`v` (a hiscli.model Vehicle) with every line and chamber at β."""
    circuits = tuple(replace(c, branches=tuple(tuple(_at_beta(s, beta) for s in br) for br in c.branches))
                     for c in v.circuits)
    return _compressible(v, beta, circuits)


def fd_element(p: Params, cfg) -> FDElement:
    return FDElement(hydraulics=partial(with_effective_bulk_modulus, beta=p.bulk_modulus),
                     vehicle=partial(vehicle_at_bulk_modulus, beta=p.bulk_modulus))


def rig_law(p: Params, cfg, options) -> RigLaw:
    return RigLaw(bulk_modulus=p.bulk_modulus)


def candidate(cfg) -> Candidate:
    h = cfg.hydraulics
    inv_beta0 = 0.0 if h.line_model == "rl" else 1.0 / h.fluid.bulk_modulus

    def to_effect(v: dict) -> dict | None:
        x = float(v["compliance"])
        inv = inv_beta0 + x
        if x <= 0 or inv <= 1.0 / BETA_MAX:
            return None
        return {"bulk_modulus": max(1.0 / inv, BETA_MIN)}

    return Candidate(
        NAME,
        (CandidateParam("compliance", 0.0, 0.0, 1e-8, 1e-9, 1e-9, "1/Pa"),),
        to_effect,
        "every line and chamber (entrained air, hose walls)",
        "broadband softening of the hydraulic stiffness",
    )


EFFECT = Effect(NAME, Params, fd_element, rig_law, candidate,
                summary="entrained air or hose-wall compliance lowering the effective bulk modulus")
