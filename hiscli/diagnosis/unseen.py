r"""Free decays that the held-out data cannot check: a mode of a mass config that no held-out sweep holds,
off the final model.

The held-out sweeps test what the decays share with them (the hydraulics, the springs, k_v), never a value
of a mass config they do not hold (its sprung mass, its roll inertia).  A wrong value there leaves its own
decay off the model and every held-out sweep at the noise, so the outcome alone would say `none`.  Such a
miss is reported, never named: a decay's mode whose ω_n is off the final model by more than `UNSEEN_Z`
standard errors (σ of `data.ModalTarget`, with its 0.3 % floor), and by as much against the same mode of
the other mass configs' decays (the median of their z), which share every other value with it.  An effect
all the decays share (friction in the linear modes, 1.5 N: z of −0.3 to −3) moves them together.

For each declared value of that mass config (`recalibrate:mass_configs.<m>.*`), the value that puts the
model's ω_n on the measured one is solved for (`brentq` within its declared range): what the miss would
mean, for the experiment that would test it (sweeps in that mass config, or the value measured apart).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import brentq

from hiscli.diagnosis.recalibration import PREFIX
from hiscli.diagnosis.scores import ModelState

if TYPE_CHECKING:
    from hiscli.diagnosis.data import DiagnosisData, ModalTarget

UNSEEN_Z = 5.0  # standard errors of ω_n, from the final model and from the other mass configs' decays
XTOL = 1e-6  # relative, of a value solved for


@dataclass
class UnseenMiss:
    """One decay mode the held-out data cannot check, off the model."""

    setup: str
    mass_config: int
    mode: str
    measured: float  # ω_n, rad/s
    model: float
    z: float  # (measured − model)/σ
    would: dict[str, float | None] = field(default_factory=dict)  # key -> the value that closes it, or None
    words: str = ""  # `sentence`, for the warnings and the command's summary

    def sentence(self, library: dict) -> str:
        pct = 100.0 * (self.measured / self.model - 1.0)
        head = (f"{self.setup}: {self.mode} ω_n {self.measured:.4g} rad/s against the model's "
                f"{self.model:.4g} ({pct:+.2g} %, {abs(self.z):.2g} σ); no held-out sweep is in mass config "
                f"{self.mass_config}, so nothing is named for it")
        fits = [library[PREFIX + k].describe(v) for k, v in self.would.items() if v is not None]
        if fits:
            return head + f"; the decay alone would say {' or '.join(fits)}"
        return head + (f"; no declared value of mass config {self.mass_config} within its range closes it "
                       "(a value beyond its declared range, or an effect of that mass config alone)"
                       if self.would else "")

    def as_dict(self) -> dict:
        return {"setup": self.setup, "mass_config": self.mass_config, "mode": self.mode,
                "omega_n_measured_rad_s": self.measured, "omega_n_model_rad_s": self.model, "z": self.z,
                "would": self.would, "words": self.words}


def unseen_misses(sel, state: ModelState, data: DiagnosisData) -> list[UnseenMiss]:
    """The decay modes of mass configs without a held-out sweep that miss the model of `state`."""
    held = {d.mass_config for d, s in zip(data.frf, data.split, strict=True) if s == "test"}
    models = sel.ev.modes(state.config(sel.cfg, sel.library))
    z = {(i, m): (t.values[m]["omega_n"] - models[i][m]["omega_n"]) / t.sigma[m]["omega_n"]
         for i, t in enumerate(data.modal) for m in t.values if m in models[i]}
    out = []
    for (i, mode), zi in z.items():
        t = data.modal[i]
        others = [v for (j, m), v in z.items() if m == mode and data.modal[j].mass_config != t.mass_config]
        rel = zi - (float(np.median(others)) if others else 0.0)
        if t.mass_config in held or min(abs(zi), abs(rel)) <= UNSEEN_Z:
            continue
        miss = UnseenMiss(t.label(), t.mass_config, mode, t.values[mode]["omega_n"],
                          models[i][mode]["omega_n"], zi, _would(sel, state, t, mode))
        out.append(replace(miss, words=miss.sentence(sel.library)))
    return out


def _would(sel, state: ModelState, t: ModalTarget, mode: str) -> dict[str, float | None]:
    """Each declared value of `t`'s mass config -> the value that puts the model's ω_n of `mode` on the
    measured one, within the declared range (None where the range does not reach it)."""
    target = t.values[mode]["omega_n"]
    out = {}
    for name, cand in sel.library.items():
        if not name.startswith(f"{PREFIX}mass_configs.{t.mass_config}."):
            continue
        p = cand.params[0]

        def miss(v, name=name):
            st = ModelState(state.k_v, {**state.effects, name: {"value": v}}, state.held)
            found = {m.name: m for m in sel.models.modes(st.config(sel.cfg, sel.library), t, None).modes}
            return found[mode].omega_n - target if mode in found else np.nan

        lo, hi = miss(p.lower), miss(p.upper)
        ok = np.isfinite(lo) and np.isfinite(hi) and lo * hi < 0
        out[name[len(PREFIX):]] = float(brentq(miss, p.lower, p.upper, xtol=XTOL * p.scale)) if ok else None
    return out
