r"""Many draws of one half-car model evaluated as one model (`his predict --uncertainty`).

Draws of a fit's parameters that change only the mechanical matrices M, C, K, the loss coefficients of
the circuits' valves and the accumulator's scalars (gas volume, pressures, polytropic index, valve loss)
give models alike in everything else.  Such models are stacked into one `HalfCar` whose varying
quantities are arrays along the Laplace axis, point j carrying the values of its draw o_j:

    B_j = s_j² M_{o_j} + s_j C_{o_j} + K_{o_j} + (hydraulics of draw o_j at s_j),

with the valves through each branch's `valve_scale` (a multiplier over the axis) on the branch's valves
set to k = 1, so that 1 · k_{o_j} is the draw's k exactly, and the accumulator's impedance
Z_a = k_acc + n p_m/(s V_m) on arrays of its scalars.  Every operation of the model is pointwise along
the axis, so point j is what draw o_j's own model gives at s_j; one evaluation serves every draw.
Models that differ otherwise (e.g. a drawn bore or line) do not stack: `ModelStack.of` returns None.
"""

from __future__ import annotations

import dataclasses
import functools
import types
from dataclasses import dataclass, replace

import numpy as np

from hiscli.config.setup import ValveSpec
from hiscli.model.halfcar import HalfCar

MECH_FIELDS = ("M", "C", "K")
ACC_FIELDS = ("gas_volume", "precharge_abs", "mean_pressure_abs", "polytropic_index", "valve_loss")
MAX_POINTS = 2048  # axis points per evaluation of the transmissibilities (larger: slower, out of cache)


def _same(a, b) -> bool:
    """Structural equality of model parts: arrays by value, dataclasses by their compared fields,
    partials by function and arguments, bound methods by function and instance."""
    if a is b:
        return True
    if type(a) is not type(b):
        return False
    if isinstance(a, np.ndarray):
        return a.shape == b.shape and bool(np.array_equal(a, b))
    if isinstance(a, tuple | list):
        return len(a) == len(b) and all(map(_same, a, b))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, functools.partial):
        return _same(a.func, b.func) and _same(a.args, b.args) and _same(a.keywords, b.keywords)
    if isinstance(a, types.MethodType):
        return a.__func__ is b.__func__ and _same(a.__self__, b.__self__)
    if dataclasses.is_dataclass(a):
        return all(_same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a) if f.compare)
    try:
        return bool(a == b)
    except (TypeError, ValueError):
        return False


def _unit_valves(branch: tuple) -> tuple:
    return tuple(replace(c, loss_coefficient=1.0) if isinstance(c, ValveSpec) else c for c in branch)


def _skeleton(model: HalfCar) -> HalfCar:
    """The model without what may vary between stacked draws."""
    hyd = model.hyd
    if hyd is not None:
        hyd = replace(hyd, circuits={c: tuple(map(_unit_valves, br)) for c, br in hyd.circuits.items()},
                      accumulator=replace(hyd.accumulator, **dict.fromkeys(ACC_FIELDS)))
    return replace(model, mech=replace(model.mech, **dict.fromkeys(MECH_FIELDS)), hyd=hyd)


def _branch_k(model: HalfCar) -> dict[str, float] | None:
    """The loss coefficient of each branch's valves ('A.left': k), None if a branch's valves differ."""
    out = {}
    for c, (left, right) in model.hyd.circuits.items():
        for side, branch in (("left", left), ("right", right)):
            ks = {v.loss_coefficient for v in branch if isinstance(v, ValveSpec)}
            if len(ks) > 1:
                return None
            out[f"{c}.{side}"] = ks.pop() if ks else 1.0
    return out


@dataclass
class ModelStack:
    """Draws of one model, stacked (see the module docstring)."""

    base: HalfCar  # the first draw's model, its circuits' valves at k = 1
    size: int
    M: np.ndarray  # (4, 4) when alike in every draw, else (size, 4, 4); likewise C and K
    C: np.ndarray
    K: np.ndarray
    valves: dict[str, int]  # branch -> its row in `scales`
    scales: np.ndarray  # (branches alike, size): the valves' loss coefficients per draw
    accumulator: dict[str, np.ndarray]  # the accumulator's scalars that vary, (size,) each

    @property
    def label(self) -> dict:
        return self.base.label

    @classmethod
    def of(cls, models: list[HalfCar]) -> ModelStack | None:
        """The stack of `models`, or None if they differ in more than the quantities it varies."""
        if not models:
            return None
        first = models[0]
        if first.hyd is not None and (first.hyd.valve_scale or first.hyd.gas_scale):
            return None  # describing functions already set: not ours to replace
        skeleton = _skeleton(first)
        if not all(_same(_skeleton(m), skeleton) for m in models[1:]):
            return None
        mech = {f: _stacked([getattr(m.mech, f) for m in models]) for f in MECH_FIELDS}
        valves, scales, acc, base = {}, np.zeros((0, len(models))), {}, first
        if first.hyd is not None:
            ks = [_branch_k(m) for m in models]
            if any(k is None for k in ks):
                return None
            rows: list[tuple] = []
            for branch in ks[0]:
                row = tuple(k[branch] for k in ks)
                if row not in rows:
                    rows.append(row)
                valves[branch] = rows.index(row)
            scales = np.array(rows, dtype=float)
            for f in ACC_FIELDS:
                v = np.array([getattr(m.hyd.accumulator, f) for m in models])
                if np.any(v != v[0]):
                    acc[f] = v
            hyd = first.hyd
            base = replace(first, hyd=replace(hyd, circuits={c: tuple(map(_unit_valves, br))
                                                            for c, br in hyd.circuits.items()}))
        return cls(base, len(models), mech["M"], mech["C"], mech["K"], valves, scales, acc)

    def at(self, owner: np.ndarray) -> HalfCar:
        """The stacked model on an axis whose point j belongs to draw owner[j]."""
        model = self.base
        mech = {f: getattr(self, f)[owner] for f in MECH_FIELDS if getattr(self, f).ndim == 3}
        if mech:
            model = replace(model, mech=replace(model.mech, **mech))
        if model.hyd is None:
            return model
        rows = list(self.scales[:, owner])  # one array per row: branches alike share it (and Z's work)
        hyd = model.hyd
        acc = replace(hyd.accumulator, **{f: v[owner] for f, v in self.accumulator.items()})
        return replace(model, hyd=replace(hyd, accumulator=acc,
                                          valve_scale={b: rows[i] for b, i in self.valves.items()}))

    def dynamic_stiffness(self, s: np.ndarray, owner: np.ndarray) -> np.ndarray:
        """B (n, 4, 4) at s[j] of draw owner[j]."""
        return self.at(owner).dynamic_stiffness(s)

    def magnitudes(self, omega: np.ndarray, draws: np.ndarray) -> np.ndarray:
        """|T| (len(draws), n, 3) of the given draws on ω (right wheel, bounce, roll), a few draws per
        evaluation (at most MAX_POINTS axis points)."""
        n = omega.size
        per = max(1, MAX_POINTS // n)
        out = []
        for i in range(0, len(draws), per):
            chunk = np.asarray(draws[i:i + per])
            tr = self.at(np.repeat(chunk, n)).transmissibility(np.tile(omega, chunk.size))
            out.append(tr.magnitudes().reshape(chunk.size, n, 3))
        return np.concatenate(out) if out else np.zeros((0, n, 3))


def _stacked(mats: list[np.ndarray]) -> np.ndarray:
    """One matrix if all are equal, else their stack."""
    return mats[0] if all(np.array_equal(m, mats[0]) for m in mats[1:]) else np.stack(mats)
