"""One candidate's refit and its tests (`selection`, steps 4–6): the quasi-likelihood judgement of a fit,
a physical limit as the simpler law, and the refit without a named effect (the drop-one check)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hiscli.diagnosis.outcomes import limits, pinned_at_bound, value_reasons
from hiscli.diagnosis.scores import (
    ALPHA,
    MIN_DAICC,
    MIN_HELDOUT_GAIN,
    CandidateScore,
    ModelState,
    aicc,
    boundary_p,
    c_hat,
    effect_name,
    failed_score,
    stderr_of,
)
from hiscli.diagnosis.shapes import shape_refit
from hiscli.distributions import chi2_sf
from hiscli.fitting.params import FitReport


class Judge:
    """The refit and tests of `selection.Selector` (a mixin: it fits with the selector's `fit`)."""


    def refit(self, state: ModelState, name: str | tuple[str, ...], start: dict, lm: float, chi_tr: float,
              chi_te: float, step: int) -> tuple[CandidateScore, ModelState | None]:
        """Refit `state` + `name` (or a pair of names, `start` then per name) and judge it with the
        quasi-likelihood tests; a failure is a failed candidate."""
        names = (name,) if isinstance(name, str) else tuple(name)
        starts = {name: start} if isinstance(name, str) else start
        key, eff = "+".join(names), "+".join(effect_name(self.library[n]) for n in names)
        try:
            new, rep = self.fit(ModelState(state.k_v, {**state.effects, **starts}, state.held), names)
            new, rep, reduced = self._at_limits(new, rep, names)
            ct, ce = float(rep.chi2), self.chi2(new, self.test)
            eps = self.epsilon(new, self.test)
        except Exception as exc:  # noqa: BLE001
            why = f"failed in the refit: {type(exc).__name__}: {str(exc).splitlines()[0][:160]}"
            return failed_score(key, eff, state, chi_tr, chi_te, step, lm, why), None
        if not (np.isfinite(ct) and np.isfinite(ce)):
            why = "failed in the refit: non-finite χ²"
            return failed_score(key, eff, state, chi_tr, chi_te, step, lm, why), None
        sc = self._judge(name, names, new, rep, ce, eps, lm, chi_tr, chi_te, step, reduced)
        # while a second effect could be asked for, so may the law's shape (singles; a pair starts from its
        # better member's single fit, shape included: `_warm`)
        if isinstance(name, str) and sc.accepted and self.above_noise(ce):
            shaped = shape_refit(self, name, names, new, rep, ce, lm, chi_tr, chi_te, step)
            if shaped is not None and shaped[0].accepted:
                return shaped
        return sc, new

    def _judge(self, name, names: tuple[str, ...], new: ModelState, rep: FitReport, ce: float, eps: float,
               lm: float, chi_tr: float, chi_te: float, step: int, reduced: Sequence[str] = ()
               ) -> CandidateScore:
        """The quasi-likelihood tests of the fit `new` (its `rep`) of `names` added to the model."""
        key, eff = "+".join(names), "+".join(effect_name(self.library[n]) for n in names)
        ct = float(rep.chi2)
        k, k_all = sum(self.n_fitted(new, n) for n in names), len(rep.names)
        ch = c_hat(chi_tr, self.n_train, k_all - k)
        lrt = max(chi_tr - ct, 0.0)
        daicc = aicc(ct, k_all, self.n_train) - aicc(chi_tr, k_all - k, self.n_train)
        dq = aicc(ct / ch, k_all, self.n_train) - aicc(chi_tr / ch, k_all - k, self.n_train)
        vals = (new.effects[name] if isinstance(name, str)
                else {f"{n}.{q}": v for n in names for q, v in new.effects[n].items()})
        se = dict(zip(rep.names, rep.stderr, strict=True))
        pinned = [f"{n}.{q.name}" for n in names for q in self.library[n].params
                  if pinned_at_bound(q, new.effects[n][q.name], se.get(f"{n}.{q.name}"))]
        sc = CandidateScore(
            name=key, params=vals, k_v=new.k_v, chi2_train=ct, chi2_test=ce, epsilon_test=eps, lm=lm,
            lrt=lrt, p_value=boundary_p(lrt / ch, k), delta_aicc=float(daicc), at_bound=pinned,
            stderr=stderr_of(rep), step=step,
            delta_qaicc=float(dq), c_hat=ch, effect=eff, reduced=list(reduced),
        )
        sc.reasons = self._why_not(sc.p_value, dq, ce, chi_te, ch)
        if pinned:
            sc.reasons.append(f"pinned at a bound: {', '.join(pinned)}")
        sc.reasons += [f"{n} fitted to its null value" if len(names) > 1 else "fitted to its null value"
                       for n in names if self.library[n].is_null(new.effects[n])]
        sc.reasons += [f"{n}: {why}" if len(names) > 1 else why for n in names
                       for why in value_reasons(n, self.library[n], new.effects[n], sc.stderr,
                                                self._held(new, n))]
        sc.accepted = not sc.reasons
        return sc

    @staticmethod
    def _held(state: ModelState, name: str) -> list[str]:
        return [h.split(".", 1)[1] for h in state.held if h.split(".", 1)[0] == name]

    def _at_limits(self, new: ModelState, rep: FitReport, names: Sequence[str]
                   ) -> tuple[ModelState, FitReport, list[str]]:
        """A fit that stops on a bound that is a physical limit (off its null: else nothing changes) is
        the candidate's simpler law: that parameter is held exactly there and the rest refitted.
        Returns the state, its fit and what was held, in words."""
        hold = {f"{n}.{q}": b for n in names for q, b in limits(self.library[n], new.effects[n]).items()
                if f"{n}.{q}" in rep.at_bound()
                and not np.isclose(new.effects[n][q], self.library[n].params[
                    self.library[n].param_names.index(q)].null)}
        if not hold:
            return new, rep, []
        eff = {k: dict(v) for k, v in new.effects.items()}
        for key, b in hold.items():
            n, q = key.split(".", 1)
            eff[n][q] = b
        new, rep = self.fit(ModelState(new.k_v, eff, new.held | frozenset(hold)), names)
        return new, rep, [f"{key} held at {b:g} (a physical limit: the simpler law)"
                          for key, b in hold.items()]

    def _why_not(self, p: float, dq: float, ce: float, chi_te: float, ch: float) -> list[str]:
        """The three tests an effect must pass (forward and in the drop-one check)."""
        out = []
        if p >= ALPHA / len(self.library):
            out.append(f"not significant (p = {p:.2g}, Λ scaled by ĉ = {ch:.3g})")
        if dq > MIN_DAICC:
            out.append(f"ΔQAICc {dq:.1f} > {MIN_DAICC:g} (ĉ = {ch:.3g})")
        if not (ce < chi_te - MIN_HELDOUT_GAIN * max(chi_te - self.n_test, 0.0)):
            out.append("held-out error did not fall enough")
        return out

    def drop_one(self, state: ModelState, name: str) -> tuple[ModelState | None, float, float, str, dict]:
        """Refit without `name`: (reduced state, χ²_train, χ²_test, failure reason, standard errors)."""
        try:
            held = frozenset(h for h in state.held if h.split(".", 1)[0] != name)
            reduced, rep = self.fit(ModelState(state.k_v, {k: v for k, v in state.effects.items()
                                                            if k != name}, held), [])
            se = stderr_of(rep)
            return reduced, float(rep.chi2), self.chi2(reduced, self.test), "", se
        except Exception as exc:  # noqa: BLE001
            return None, np.inf, np.inf, f"{type(exc).__name__}: {exc}", {}


    def above_noise(self, chi_te: float) -> bool:
        """After a name: is the held-out χ² still significantly above the noise (χ² with n_test dof)?"""
        return bool(chi2_sf(chi_te, max(self.n_test, 1)) < ALPHA)
