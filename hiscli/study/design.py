r"""Study designs: the points of a full-factorial grid or of a random (Monte Carlo, Latin hypercube) design.

A point is a plain dict: its index, its values by key (SI numbers, or strings such as an arrangement) and
its seed.  Keys are config paths (as `--set` takes them) or `setup.mass_config`, `setup.arrangement`,
`setup.pressure`.  Values with units are converted to SI here, once per axis value; whether a value is
acceptable is the config validator's business, point by point, so a refused value fails only its points.

Seeds: point i gets the i-th child of `SeedSequence(seed).spawn(n)`, so its numbers depend on nothing but
the study and its index, on any number of workers.  Monte Carlo draws point i's values from that child
too (u_i ~ U(0, 1)^d, then the inverse CDF); a Latin hypercube is drawn jointly by `scipy.stats.qmc`
from the study's seed.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from scipy import stats
from scipy.stats import qmc

from hiscli.errors import InputError
from hiscli.study.spec import Range, Study
from hiscli.units import ureg

SETUP_KEYS = ("setup.mass_config", "setup.arrangement", "setup.pressure")


@dataclass(frozen=True)
class Axis:
    """One design key: its SI values (a grid) or distribution, and the unit to show it in."""

    key: str
    values: tuple | None = None
    unit: str = ""  # display unit ("bar"), "" for SI or none
    factor: float = 1.0  # SI per display unit

    def label(self) -> str:
        return f"{self.key} ({self.unit})" if self.unit else self.key


@dataclass
class Design:
    kind: str  # grid | monte-carlo | latin-hypercube
    axes: list[Axis]
    points: list[dict] = field(default_factory=list)

    @property
    def keys(self) -> list[str]:
        return [a.key for a in self.axes]


def to_si(value, where: str) -> tuple[object, str, float]:
    """(SI value, display unit, SI per unit) of a number, a unit string, or a plain word (unchanged)."""
    if isinstance(value, bool):
        return value, "", 1.0
    if isinstance(value, int | float):
        return float(value), "", 1.0
    text = str(value).strip()
    try:
        return float(text), "", 1.0
    except ValueError:
        pass
    try:
        q = ureg().Quantity(text)
    except Exception:
        return text, "", 1.0  # a word: arrangement, line model, ...
    if not hasattr(q, "units"):
        return float(q), "", 1.0
    base = q.to_base_units()
    unit = f"{q.units:~P}" if str(q.units) != "dimensionless" else ""
    factor = float(ureg().Quantity(1.0, q.units).to_base_units().magnitude)
    mag = float(base.magnitude)
    if not np.isfinite(mag):
        raise InputError(where, f"{value!r} is not finite")
    return mag, unit, factor


def _grid_axis(key: str, spec, where: str) -> Axis:
    if isinstance(spec, Range):
        a, unit, factor = to_si(spec.start, f"{where}.from")
        b, _, _ = to_si(spec.stop, f"{where}.to")
        if not isinstance(a, float) or not isinstance(b, float):
            raise InputError(where, "from and to must be numbers or quantities")
        _same_unit(spec.start, spec.stop, where)
        values = tuple(float(v) for v in np.linspace(a, b, spec.num))
        return Axis(key, values, unit, factor)
    conv = [to_si(v, f"{where}[{i}]") for i, v in enumerate(spec)]
    unit, factor = conv[0][1], conv[0][2]
    for i, v in enumerate(spec[1:], 1):
        _same_unit(spec[0], v, f"{where}[{i}]")
    return Axis(key, tuple(c[0] for c in conv), unit, factor)


def _same_unit(a, b, where: str) -> None:
    qa, qb = (to_si(v, where) for v in (a, b))
    if qa[1] and qb[1]:
        da = ureg().Quantity(1.0, qa[1]).dimensionality
        db = ureg().Quantity(1.0, qb[1]).dimensionality
        if da != db:
            raise InputError(where, f"{b!r} is not in the same dimension as {a!r}")


def _dist(spec, where: str):
    """A frozen scipy.stats distribution in SI, and the display unit."""
    if spec.distribution == "normal":
        m, unit, factor = to_si(spec.mean, f"{where}.mean")
        s, _, _ = to_si(spec.std, f"{where}.std")
        _same_unit(spec.mean, spec.std, f"{where}.std")
        if not s > 0:
            raise InputError(f"{where}.std", "must be positive")
        return stats.norm(m, s), unit, factor
    if spec.distribution == "lognormal":
        m, unit, factor = to_si(spec.median, f"{where}.median")
        if not m > 0:
            raise InputError(f"{where}.median", "must be positive")
        return stats.lognorm(s=spec.sigma, scale=m), unit, factor
    lo, unit, factor = to_si(spec.low, f"{where}.low")
    hi, _, _ = to_si(spec.high, f"{where}.high")
    _same_unit(spec.low, spec.high, f"{where}.high")
    if not hi > lo:
        raise InputError(f"{where}.high", "must exceed low")
    return stats.uniform(lo, hi - lo), unit, factor


def point_seeds(seed: int, n: int) -> list[list[int]]:
    """Each point's seed: the state of the i-th child of SeedSequence(seed) (plain ints, picklable)."""
    return [c.generate_state(4).tolist() for c in np.random.SeedSequence(seed).spawn(n)]


def build_design(study: Study, source: str) -> Design:
    """The design's axes and points (index, values, seed) in a fixed order."""
    d = study.design
    if d.grid is not None:
        axes = [_grid_axis(k, v, f"{source}: design.grid.{k}") for k, v in d.grid.items()]
        combos = list(itertools.product(*(a.values for a in axes)))
        seeds = point_seeds(study.seed, len(combos))
        points = [{"index": i, "values": dict(zip([a.key for a in axes], c, strict=True)), "seed": seeds[i]}
                  for i, c in enumerate(combos)]
        return Design("grid", axes, points)
    r = d.random
    dists, axes = [], []
    for k, spec in r.parameters.items():
        dist, unit, factor = _dist(spec, f"{source}: design.random.parameters.{k}")
        dists.append(dist)
        axes.append(Axis(k, None, unit, factor))
    n, dim = r.samples, len(dists)
    seeds = point_seeds(study.seed, n)
    if r.method == "monte-carlo":
        u = np.array([np.random.default_rng(s).random(dim) for s in seeds])
    else:
        u = qmc.LatinHypercube(d=dim, rng=np.random.default_rng(np.random.SeedSequence(study.seed))).random(n)
    x = np.column_stack([dist.ppf(u[:, j]) for j, dist in enumerate(dists)])
    points = [{"index": i, "values": {a.key: float(x[i, j]) for j, a in enumerate(axes)}, "seed": seeds[i]}
              for i in range(n)]
    return Design(r.method, axes, points)
