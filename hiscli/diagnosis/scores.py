"""The selector's vocabulary (`selection`): its thresholds, a model state on the path, a candidate's score,
the frozen result, and the information criteria and tests it judges by."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from hiscli.diagnosis.effects import with_effects
from hiscli.diagnosis.outcomes import closes
from hiscli.distributions import chi2_sf
from hiscli.fitting.params import FitReport

if TYPE_CHECKING:
    from hiscli.config.schema import RigConfig

ALPHA = 0.01
MIN_DAICC = -10.0  # on the quasi-likelihood scale: ΔQAICc
MIN_HELDOUT_GAIN = 0.3  # held-out χ² must fall by ≥ 30 % of its excess over the noise
AMBIGUITY = 0.15  # a pair, or both look-alikes together, must lower the held-out χ² by 15 % to be needed
MAX_EFFECTS = 3
SHORTLIST = 3
PAIRS = 4  # pairs refit jointly when one effect does not close the gap
FIT_TOL = 1e-6  # a candidate's fit stops when χ² falls by < 1e-6 of itself (≈ 0.0004 on χ² ~ 400: 1 is 1 σ)


def is_instrument(c) -> bool:
    return bool(getattr(c, "instrument", False))


def effect_name(c) -> str:
    """The name of specs/effects.md (an instrument candidate's key also carries its channel)."""
    return getattr(c, "effect", c.name)


@dataclass
class ModelState:
    """A model on the path: k_v and the values of the candidates it holds (rig effects and instruments)."""

    k_v: float
    effects: dict[str, dict[str, float]] = field(default_factory=dict)  # candidate key -> param values
    held: frozenset[str] = frozenset()  # "key.param" held at a limit bound (the simpler law), not fitted

    def config(self, cfg: RigConfig, library: dict) -> RigConfig:
        fx = {n: library[n].to_effect(v) for n, v in self.effects.items() if not is_instrument(library[n])}
        return with_effects(cfg, fx, self.k_v)

    def faults(self, library: dict) -> dict:
        return {library[n]: v for n, v in self.effects.items() if is_instrument(library[n])}

    def rig_key(self, library: dict) -> tuple:
        """What the model curves depend on (not the measurement chain): the cache key."""
        return (self.k_v, tuple(sorted((n, tuple(sorted(v.items()))) for n, v in self.effects.items()
                                       if not is_instrument(library[n]))))


@dataclass
class CandidateScore:
    name: str
    params: dict[str, float]
    k_v: float
    chi2_train: float
    chi2_test: float
    epsilon_test: float
    lm: float
    lrt: float
    p_value: float
    delta_aicc: float
    at_bound: list[str]
    stderr: dict[str, float]
    accepted: bool = False
    reasons: list[str] = field(default_factory=list)
    step: int = 1
    delta_qaicc: float = float("nan")
    c_hat: float = 1.0
    effect: str = ""  # the specs/effects.md name ("" : the same as `name`)
    failed: bool = False
    reduced: list[str] = field(default_factory=list)  # parameters held at a limit: the simpler law
    shape: dict = field(default_factory=dict)  # the law-shape refit, if one was tried (diagnosis.shapes)

    def as_dict(self) -> dict:
        return {
            "name": self.effect or self.name,
            "key": self.name,
            "params": self.params,
            "k_v": self.k_v,
            "epsilon": self.epsilon_test,
            "delta_aicc": self.delta_aicc,
            "delta_qaicc": self.delta_qaicc,
            "c_hat": self.c_hat,
            "chi2_train": self.chi2_train,
            "chi2_test": self.chi2_test,
            "lm_score": self.lm,
            "lrt": self.lrt,
            "p_value": self.p_value,
            "at_bound": self.at_bound,
            "stderr": self.stderr,
            "accepted": self.accepted,
            "failed": self.failed,
            "reasons": self.reasons,
            "step": self.step,
            "reduced": self.reduced,
            "shape": self.shape,
        }


@dataclass(frozen=True)
class SelectionResult:
    """What the selector found: the outcome, the named candidates (keys, in the order added), the final and
    baseline states, every candidate scored, the steps taken, and χ²/ε before and after (on the held-out
    data, or the fitted data when nothing is held out).  Derive a changed one with `dataclasses.replace`."""

    outcome: str  # named, partial, ambiguous, unexplained or none
    named: tuple[str, ...]
    state: ModelState
    baseline_state: ModelState
    baseline_fit: FitReport
    candidates: tuple[CandidateScore, ...]
    steps: tuple[dict, ...]
    gap: bool  # the baseline's reduced χ² was above `outcomes.gap_threshold`
    chi2_train_before: float
    chi2_test_before: float
    epsilon_before: float
    reduced_chi2_test_before: float
    epsilon_noise: float | None
    chi2_train_after: float
    chi2_test_after: float
    epsilon_after: float
    n_train: int
    n_test: int
    ambiguous: tuple[str, ...] = ()  # effect names of the two look-alikes
    ambiguous_keys: tuple[str, ...] = ()
    drop_test: tuple[tuple[str, float], ...] = ()  # named key -> held-out reduced χ² refitted without it
    stderr: tuple[tuple[str, float], ...] = ()  # the final fit's parameters -> their noise standard error
    stderr_model: tuple[tuple[str, float], ...] = ()  # -> their standard error from the model (`model_error`)

    def uncertainty(self) -> dict[str, dict[str, float]]:
        """Each fitted parameter of the final model ("k_v_cyl", "<key>.<param>"): its standard errors from
        the noise, from the model's own error, and both, sqrt(noise² + model²)."""
        model = dict(self.stderr_model)
        out = {}
        for k, se in self.stderr:
            m = model.get(k, 0.0)
            out[k] = {"noise": float(se), "model": float(m), "total": float(np.hypot(se, m))}
        return out

    @property
    def reduced_chi2_test_after(self) -> float:
        return self.chi2_test_after / max(self.n_test, 1)


def outcome_of(named: Sequence[str], gap: bool, ambiguous: Sequence[str], chi2_after: float,
               n_test: int) -> str:
    """`named` (the gap closed), `partial` (named, gap stays), `none` (no gap), `ambiguous` (look-alikes that
    each close the gap, beside what is named), `unexplained`."""
    if named:
        if closes(chi2_after, n_test):
            return "named"
        return "ambiguous" if ambiguous else "partial"
    if not gap:
        return "none"
    return "ambiguous" if ambiguous else "unexplained"


def stderr_of(rep: FitReport) -> dict[str, float]:
    """A fit's standard errors by parameter name ("k_v_cyl", "<candidate>.<param>")."""
    return {k: float(v) for k, v in zip(rep.names, rep.stderr, strict=True)}


def aicc(chi2: float, k: int, n: int) -> float:
    return chi2 + 2 * k + (2 * k * (k + 1) / (n - k - 1) if n - k - 1 > 0 else np.inf)


def c_hat(chi2: float, n: int, k: int) -> float:
    """Overdispersion of a model: χ²_min/(n − k), floored at 1 (at the noise level it is 1)."""
    return max(1.0, chi2 / max(n - k, 1))


def boundary_p(lrt: float, k: int) -> float:
    """p of Λ under ½χ²_{k−1} + ½χ²_k (one parameter on its boundary)."""
    return float(0.5 * chi2_sf(lrt, k) + 0.5 * (chi2_sf(lrt, k - 1) if k > 1 else float(lrt <= 0)))


def failed_score(name: str, effect: str, state: ModelState, chi_tr: float, chi_te: float, step: int,
            lm: float, why: str) -> CandidateScore:
    return CandidateScore(name=name, params={}, k_v=state.k_v, chi2_train=chi_tr, chi2_test=chi_te,
                          epsilon_test=float("nan"), lm=lm, lrt=0.0, p_value=1.0, delta_aicc=0.0,
                          at_bound=[], stderr={}, reasons=[why], step=step, effect=effect,
                          failed=why.startswith("failed"))
