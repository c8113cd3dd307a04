r"""Recalibration candidates (specs/effects.md, "Recalibration"): a config value that is off.

Each value the config declares under `uncertain:` (`hiscli.config.uncertain`) is one candidate,
`recalibrate:<key>`, beside the effects and the measurement chain, and screened, fitted and judged as they
are: its one parameter is the value itself (SI), bounded by the declared range (narrowed to what the
config's own rules accept, e.g. a gas volume no larger than its shell), its null the config's value, so the
null reproduces the nominal model exactly.  A mass config's value is a candidate only when the data hold
that mass config (elsewhere it moves nothing).  `sprung_sensor_offset` is not a config value: it bounds the
measurement chain's `sensor_offset_error` (`instruments.instrument_library`), never a second candidate.

What is named is said plainly: 'the config's roll inertia of mass config 4 looks 8 % low (fitted 282.2
kg*m^2, config 261.3 kg*m^2)', i.e. the fitted value v against the config's v₀ as 100 (v/v₀ − 1) %.  The
declared range is the lab's uncertainty, so a fit on its edge is the best value it allows: named, and said
to be on the edge (it may be further off), never rejected as pinned at a bound.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from hiscli.config.uncertain import OFFSET_KEY, UncertainValue, accepted_bounds, values
from hiscli.effects.base import CandidateParam, Fitted

if TYPE_CHECKING:
    from hiscli.config.schema import RigConfig

PREFIX = "recalibrate:"
START = 0.2  # a fit (and the screening secant) starts 20 % of the way from the null to the upper bound


def is_recalibration(name: str) -> bool:
    return name.startswith(PREFIX)


@dataclass(frozen=True)
class RecalibrationCandidate(Fitted):
    """One declared config value as a candidate: parameter `value` (SI) within its range."""

    uncertain: UncertainValue
    params: tuple[CandidateParam, ...]
    where: str
    signature: str
    screen_grid: tuple = ()

    @property
    def name(self) -> str:
        return PREFIX + self.uncertain.key

    def is_null(self, values: dict[str, float], rtol: float = 1e-6) -> bool:
        p = self.params[0]
        return abs(values[p.name] - p.null) <= rtol * p.scale

    def to_effect(self, values: dict[str, float]) -> dict | None:
        """The key, the value and its ratio to the config's (None: at the config's value)."""
        if self.is_null(values):
            return None
        u, v = self.uncertain, float(values["value"])
        return {"key": u.key, "value": v, "config_value": u.value,
                "ratio": v / u.value if u.value else None, "statement": self.describe(v)}

    def describe(self, v: float) -> str:
        """The words: "the config's roll inertia of mass config 4 looks 8 % low (fitted …, config …)"."""
        u = self.uncertain
        both = f"(fitted {u.shown(v)}, config {u.shown(u.value)})"
        if not u.value:
            return f"the config's {u.what} is {u.shown(0.0)}; the data ask for {u.shown(v)}"
        pct = 100.0 * (v / u.value - 1.0)
        size = f"{abs(pct):.2g}" if abs(pct) < 10 else f"{abs(pct):.0f}"
        edge = (f", at the edge of its declared range ({u.text}): it may be further off"
                if self._at_edge(v) else "")
        return f"the config's {u.what} looks {size} % {'low' if pct > 0 else 'high'} {both}{edge}"

    def _at_edge(self, v: float) -> bool:
        p = self.params[0]
        return min(abs(v - p.lower), abs(v - p.upper)) <= 1e-4 * p.scale


def candidate(cfg: RigConfig, u: UncertainValue) -> RecalibrationCandidate:
    lo, hi = accepted_bounds(cfg, u)
    width = hi - lo
    scale = 0.01 * (abs(u.value) or width)
    start = u.value + START * ((hi if hi > u.value else lo) - u.value)
    param = CandidateParam("value", u.value, lo, hi, scale, start, u.unit[0], declared=True)
    return RecalibrationCandidate(
        u, (param,), f"the config's {u.what} ({u.key}), declared uncertain by {u.text}",
        "a config value that is off: every setup it enters moves as the model with that value would")


def recalibration_library(cfg: RigConfig, mass_configs: Iterable[int] | None = None
                          ) -> list[RecalibrationCandidate]:
    """One candidate per declared value (none for `sprung_sensor_offset`); with `mass_configs` (those the
    data hold), a mass config's values only where the data hold it."""
    held = None if mass_configs is None else {int(m) for m in mass_configs}
    out = []
    for u in values(cfg):
        parts = u.key.split(".")
        elsewhere = held is not None and parts[0] == "mass_configs" and int(parts[1]) not in held
        if u.key == OFFSET_KEY or elsewhere:
            continue
        out.append(candidate(cfg, u))
    return out


def superseded(cands: Iterable, cfg: RigConfig) -> list:
    """`cands` less the effects whose every config value (`Effect.config_keys`) the config declares
    uncertain: `structural_damping` beside `recalibrate:mechanics.tyre_damping.right` is one physics under
    two names, an ambiguity by construction; the declared values, per side, say more."""
    from hiscli.effects.registry import effects

    declared, known = {u.key for u in values(cfg)}, effects()
    keys = {c.name: known[c.name].config_keys if c.name in known else () for c in cands}
    return [c for c in cands if not (keys[c.name] and set(keys[c.name]) <= declared)]


def effect_of(name: str) -> str:
    """The effect a recalibration stands for (`recalibrate:mechanics.tyre_damping.right` ->
    `structural_damping`, by `Effect.config_keys`), else `name` itself."""
    from hiscli.effects.registry import effects

    key = name[len(PREFIX):] if is_recalibration(name) else None
    return next((e.name for e in effects().values() if key in e.config_keys), name)


def non_effect_candidates(cfg: RigConfig, data) -> list:
    """The candidates besides the effects for `data` (a `DiagnosisData`): the declared values of the
    mass configs and setups the data hold, then the measurement chain (`instruments`), its offset bounded
    by the declared `sprung_sensor_offset` where the config declares one."""
    from hiscli.config.uncertain import offset_bounds
    from hiscli.diagnosis.instruments import instrument_library

    held = {d.mass_config for d in data.frf} | {t.mass_config for t in data.modal}
    stated = data.common_offset()
    bounds = offset_bounds(cfg, stated) if stated is not None else None
    return [*recalibration_library(cfg, held), *instrument_library(stated, offset_bounds=bounds)]
