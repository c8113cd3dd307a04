r"""The selector: from a calibrated baseline, which candidate effects (if any) the data ask for.

1. Baseline: k_v,cyl fitted to the training sweeps with every known physics in the model (the gas law as
   a describing function at each sweep's drive amplitude).
2. Gap test: the held-out sweeps' reduced χ² (noise-weighted) against `gap_threshold`.  Below it the gap
   is at the noise level (and within what a first-harmonic model can represent): outcome `none`.
3. Screening: a score (Lagrange-multiplier) test per candidate at the current model.  With residuals r,
   the baseline Jacobian J₀ (k_v) and the candidate's J_e, P⊥ = I − J₀(J₀ᵀJ₀)⁻¹J₀ᵀ removes what
   recalibration absorbs; LM = rᵀJ̃(J̃ᵀJ̃)⁻¹J̃ᵀr with J̃ = P⊥J_e is the χ² drop a linear step would give.
   For a parameter whose null sits on its bound, only steps into the feasible side count.  The candidates
   are the rig effects of `effects.library` and the measurement chain of `instruments` (per channel).
4. Refit: k_v plus each shortlisted candidate's parameters by bounded least squares from the
   Gauss–Newton step of the screen (the shortlist in parallel processes).  A candidate whose config the
   validator refuses, or whose model fails, is a failed candidate with its reason, never an error.
5. Misspecification: while the current model leaves χ² far above its degrees of freedom, every extra
   parameter "buys" a large Λ.  The likelihood is scaled by the overdispersion of the current model,
   ĉ = max(1, χ²_min/(n − k)) (quasi-likelihood), so Λ/ĉ is tested against ½χ²_{k−1} + ½χ²_k and
   QAICc = χ²/ĉ + 2k + 2k(k+1)/(n − k − 1) is compared; a parameter must buy more than ĉ-sized gains.
6. Naming: an effect is accepted when Λ/ĉ is significant after Bonferroni over the candidates, ΔQAICc ≤ −10,
   the held-out χ² falls by at least `MIN_HELDOUT_GAIN` of its excess over the noise, and no parameter is
   pinned at, or within its standard error of, a bound other than its null (`outcomes.pinned_at_bound`; a
   bound that is a physical limit, `CandidateParam.limits`, is the candidate's simpler law: the parameter is
   held there and the candidate judged without it), no value lies outside its plausible range and not all lie
   within a standard error of their null
   (`outcomes`).  Effects are added forward (≤ 3), each step re-screening the
   rest while the held-out χ² is still significantly above the noise (P(χ²_{n_test} ≥ χ²_test) < α: a
   second effect can be asked for below the practical threshold, where the model is near the noise and
   the tests are no longer inflated); then each named effect must pass the same three tests on its own
   with the others in (drop-one, ĉ of the full model), and every named effect the drop test (removing it
   lifts the held-out reduced χ² above the practical threshold, `outcomes.drop_reasons`), else it is
   removed and the check repeats.  Two accepted candidates that the held-out data cannot tell apart
   (Vuong's test, `outcomes.told_apart`), that are not both needed and that each close the held-out gap,
   give `ambiguous`, unless all the data (the fitted sweeps and the decays with the held-out ones) prefer
   one by the same test with Schwarz's correction, each at the law shapes all the data ask for
   (`_by_all_data`): that one is named, with a step `chosen`.  If the best of such look-alikes leaves the
   gap open, neither is named (`partial`/`unexplained`); if the names before them had closed it already
   (the search goes on while the held-out χ² is above the noise), neither is needed and the step says
   `unneeded`.
   Pairs: two effects present together can each be outscored alone by a look-alike of their sum.  So at a
   step with two slots left, the joint (one-sided) LM of every pair comes from the same screening columns,
   the `PAIRS` largest are refit together and judged by the same tests as a block, and the best accepted
   pair is added at once when its held-out χ² is below the best single's by more than `AMBIGUITY`.  When
   the best single is a member of the best pair and that pair leaves the held-out gap open, the rest are
   screened again beside its own fit and the `SHORTLIST` best refit with it as pairs (`_partners`: a roll
   inertia 8 % off ranked its partners at a baseline far from its fit, and a friction's pair was never
   tried).  The best two pairs sharing a member that the held-out data cannot tell apart are look-alikes as
   two singles are: the shared member is named, the other two are `ambiguous` beside it, or, when both pairs
   leave the gap open, a `tie`: the shared member alone is named and the search goes on beside it (a spring
   off beside a smooth valve knee, the valve's pairs with a sensor gain and a gas index tied: the spring was
   found at the next step); names beside look-alikes face the drop-one check with the best
   look-alike in the model.
7. Outcome: `named` when the held-out reduced χ² of the final model is at most `gap_threshold`; `partial`
   when effects were named but it stays above; `ambiguous` when look-alikes each close the gap (beside
   any names); `unexplained` when no candidate closes a significant gap; `none` when there is no gap.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from functools import partial
from typing import TYPE_CHECKING

import numpy as np

from hiscli.diagnosis.data import DiagnosisData, Evaluator, describing_change
from hiscli.diagnosis.judge import Judge
from hiscli.diagnosis.model_error import model_error_stderr
from hiscli.diagnosis.outcomes import (
    closes,
    drop_reasons,
    gap_threshold,
    preferred,
    told_apart,
    value_reasons,
    vuong,
)
from hiscli.diagnosis.scores import (  # noqa: F401 - the selector's names, imported from here
    ALPHA,
    AMBIGUITY,
    FIT_TOL,
    MAX_EFFECTS,
    MIN_DAICC,
    MIN_HELDOUT_GAIN,
    PAIRS,
    SHORTLIST,
    CandidateScore,
    ModelState,
    SelectionResult,
    aicc,
    boundary_p,
    c_hat,
    effect_name,
    failed_score,
    is_instrument,
    outcome_of,
    stderr_of,
)
from hiscli.diagnosis.screening import Screening, one_sided_lm  # noqa: F401
from hiscli.diagnosis.shapes import free_shapes, held_shapes, shape_freed, shaped_for_all_data
from hiscli.fitting.params import FitReport, Param, least_squares_fit

if TYPE_CHECKING:
    from hiscli.config.schema import RigConfig


def _warm(state: ModelState, a: str, b: str, starts: dict, fitted: dict) -> tuple:
    """A pair's refit start: from the better of its members' single refits (its k_v and values), the
    other member at the pair's Gauss–Newton start; without one, the Gauss–Newton start of both."""
    done = sorted((fitted[n][0].chi2_train, n) for n in (a, b) if n in fitted)
    if not done:
        return state, (a, b), starts
    n = done[0][1]
    single = fitted[n][1]
    return ModelState(single.k_v, state.effects, state.held), (a, b), {**starts, n: single.effects[n]}


def _without(state: ModelState, name: str, stderr: dict) -> tuple[ModelState, dict]:
    """`state` with candidate `name` taken out, the others at their values (no refit), and `stderr` without
    its parameters: what is named beside a look-alike, at the values it has with either."""
    held = frozenset(h for h in state.held if not h.startswith(f"{name}."))
    return (ModelState(state.k_v, {k: v for k, v in state.effects.items() if k != name}, held),
            {k: v for k, v in stderr.items() if not k.startswith(f"{name}.")})


_ACTIVE: Selector | None = None  # the selector a forked worker process works for
_SNAP: tuple = ()  # its evaluator's warm starts and cache when the workers were forked


AGAIN = 1  # forward searches after the first, each beside the names the backward check kept


@dataclass
class _Forward:
    """The forward search's path (`Selector._forward`), carried across a second search."""

    state: ModelState
    named: list[str]
    steps: list
    candidates: list
    chi_tr: float
    chi_te: float
    se: dict
    ambiguous: list[str] = field(default_factory=list)
    ambiguous_keys: list[str] = field(default_factory=list)
    aside: str | None = None  # the best look-alike beside names: in the backward check, then taken out


def _unneeded(step: int, keys: list[str], beside: list[str] | None = None) -> dict:
    """The step of look-alikes (singles, or pairs' other members) beside names that had already closed the
    held-out gap: they close nothing, so neither is named and the outcome is not `ambiguous`."""
    return {"step": step, "unneeded": list(keys), **({"beside": beside} if beside else {}), "why": (
        "look-alikes beside names that already close the held-out gap: neither is needed")}


def _worker(task: tuple) -> object:
    from threadpoolctl import threadpool_limits

    method, args = task
    _ACTIVE.ev.restore(_SNAP)  # a worker may take several tasks: each starts where the serial loop does
    with threadpool_limits(limits=1, user_api="blas"):
        return getattr(_ACTIVE, method)(*args)


class Selector(Screening, Judge):
    """Runs the baseline, screening, refits and forward/backward selection on `DiagnosisData`."""

    def __init__(
        self,
        cfg: RigConfig,
        data: DiagnosisData,
        library: Sequence,
        progress: Callable[[str], None] | None = None,
        jobs: int | None = None,
        models=None,
    ):
        self.cfg, self.data = cfg, data
        self.library = {c.name: c for c in library}
        self.ev = Evaluator(data, models)
        self.models = self.ev.models  # the seam to the model: `data.HalfCarModels`, or a vehicle's
        self.progress = progress or (lambda msg: None)
        self.jobs = jobs if jobs is not None else int(os.environ.get("HIS_JOBS", min(2, os.cpu_count() or 1)))
        self.n_train = self.ev.n_points("train")
        # with nothing held out the gap is judged on the fitted data (and the workflow names nothing)
        self.test = "test" if self.ev.n_points("test") else "train"
        self.n_test = self.ev.n_points(self.test)
        self._base: tuple | None = None  # the baseline fit, as `drop_one` returns it (set by `run`)

    # --- evaluating a state ----------------------------------------------------------------------
    def _config(self, state: ModelState) -> Callable[[], RigConfig]:
        """The state's config, made only when the evaluator's cache misses (`data.resolver`)."""
        return partial(self.models.config, state, self.cfg, self.library)

    def residuals(self, state: ModelState, which: str) -> np.ndarray:
        return self.ev.residuals(self._config(state), which, state.faults(self.library),
                                 state.rig_key(self.library))

    def chi2(self, state: ModelState, which: str) -> float:
        return float(np.sum(self.residuals(state, which) ** 2))

    def gap_chi2(self, state: ModelState) -> float:
        """χ² of `state` on the held-out data with the describing floor of its own model: what the first
        harmonics of its named nonlinear effects change, as well as the config's (`describing_change`).
        Each model's gap is judged against what a first-harmonic model of it cannot represent, the
        baseline's with the config's floor; the fits and the candidates' scores keep the data's."""
        if not self.data.describing or not state.effects:
            return self.chi2(state, self.test)
        cfg = self._config(state)
        own = Evaluator(replace(self.data, describing=describing_change(cfg(), self.data.frf)))
        own.restore(self.ev.snapshot())  # the same warm starts and cached curves
        r = own.residuals(cfg, self.test, state.faults(self.library), state.rig_key(self.library))
        return float(np.sum(r**2))

    def epsilon(self, state: ModelState, which: str = "test") -> float:
        return self.ev.epsilon(self._config(state), which, state.faults(self.library),
                               state.rig_key(self.library))

    def curves(self, state: ModelState, which: str = "all") -> list:
        """Model curves as the analysis would see them through the state's measurement chain."""
        from hiscli.diagnosis.instruments import measured_view

        curves = self.ev.curves(self._config(state), which, state.rig_key(self.library))
        faults = state.faults(self.library)
        if not faults:
            return curves
        out = []
        for i, c in zip(self.data.indices(which), curves, strict=True):
            T = measured_view(np.column_stack([c.wheel_right, c.bounce, c.roll]), c.omega,
                              self.data.offset(i), faults)
            out.append(type(c)(c.omega, T[:, 0], T[:, 1], T[:, 2], label=c.label, info=c.info))
        return out

    def dense_curve(self, state: ModelState, i: int, f_hz: np.ndarray):
        """The model of sweep i's setup on a dense grid `f_hz`, through the state's measurement chain."""
        from hiscli.diagnosis.instruments import measured_view
        from hiscli.units import hz_to_rad

        c, _ = self.models.curve(self.models.config(state, self.cfg, self.library), self.data.frf[i],
                                 hz_to_rad(f_hz), 1e-6, None)
        faults = state.faults(self.library)
        if not faults:
            return c
        T = measured_view(np.column_stack([c.wheel_right, c.bounce, c.roll]), c.omega, self.data.offset(i),
                          faults)
        return type(c)(c.omega, T[:, 0], T[:, 1], T[:, 2], label=c.label, info=c.info)

    # --- fitting ---------------------------------------------------------------------------------
    def _params(self, state: ModelState, names: Sequence[str]) -> list[Param]:
        """k_v and the candidates' parameters; a shape parameter only when freed (off its default)."""
        out = [Param("k_v_cyl", state.k_v, 1e7, 1e12, scale=1e9)]
        for n in names:
            c = self.library[n]
            vals = state.effects.get(n, {p.name: p.null if getattr(p, "shape", False) else p.start
                                         for p in c.params})
            for p in c.params:
                if f"{n}.{p.name}" in state.held or (getattr(p, "shape", False)
                                                     and not shape_freed(p, vals[p.name])):
                    continue
                out.append(
                    Param(
                        f"{n}.{p.name}",
                        float(np.clip(vals[p.name], p.lower, p.upper)),
                        p.lower,
                        p.upper,
                        scale=p.scale,
                    )
                )
        return out

    def n_fitted(self, state: ModelState, name: str) -> int:
        """How many of candidate `name`'s parameters are fitted at `state` (held shapes are not)."""
        return len(self._params(state, [name])) - 1

    def _state(self, values: dict[str, float], names: Sequence[str], base: ModelState) -> ModelState:
        eff = {k: dict(v) for k, v in base.effects.items()}
        for n in names:
            cur = base.effects.get(n, {})
            eff[n] = {p.name: float(values.get(f"{n}.{p.name}", cur.get(p.name, p.null)))
                      for p in self.library[n].params}
        return ModelState(k_v=float(values["k_v_cyl"]), effects=eff, held=base.held)

    def fit(self, base: ModelState, names: Sequence[str], max_nfev: int = 40) -> tuple[ModelState, FitReport]:
        """Refit k_v and the parameters of `names` (the effects in `base` refit too)."""
        names = list(dict.fromkeys([*base.effects, *names]))
        params = self._params(base, names)

        def residual(values):
            return self.residuals(self._state(values, names, base), "train")

        rep = least_squares_fit(residual, params, sigma_known=True, max_nfev=max_nfev, diff_step=1e-3,
                                tol=FIT_TOL)
        return self._state(rep.params, names, base), rep

    # --- parallel map over candidates --------------------------------------------------------------
    def _map(self, method: str, arglist: list[tuple]) -> list:
        """`getattr(self, method)(*args)` for each args; with jobs > 1 in `jobs` processes: this one and
        jobs − 1 forked workers (one fork fewer than a pool of `jobs`: each fork costs its copy-on-write).

        Every call starts from the same warm starts and cache (restored here before each call, inherited
        and restored by the forked workers), so the results do not depend on `jobs`."""
        global _ACTIVE, _SNAP
        snap = self.ev.snapshot()
        n = min(self.jobs, len(arglist))
        if n > 1:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            _ACTIVE, _SNAP = self, snap
            try:
                ctx = mp.get_context("fork")
                with ProcessPoolExecutor(max_workers=n - 1, mp_context=ctx) as pool:
                    theirs = {k: pool.submit(_worker, (method, a)) for k, a in enumerate(arglist) if k % n}
                    mine = {k: r for k, r in zip(range(0, len(arglist), n),
                                                 self._serial(method, arglist[::n], snap), strict=True)}
                    return [mine[k] if k in mine else theirs[k].result() for k in range(len(arglist))]
            except (OSError, ValueError, RuntimeError):
                pass  # no fork here: serial
            finally:
                _ACTIVE, _SNAP = None, ()
        return self._serial(method, arglist, snap)

    def _serial(self, method: str, arglist: list[tuple], snap: tuple) -> list:
        from threadpoolctl import threadpool_limits

        out = []
        with threadpool_limits(limits=1, user_api="blas"):  # as in the workers: the same rounding
            for a in arglist:
                self.ev.restore(snap)
                out.append(getattr(self, method)(*a))
        self.ev.restore(snap)
        return out

    def _drops(self, state: ModelState, judged: list[str]) -> list:
        """`drop_one` of each judged name; a lone effect's drop is the baseline fit (already made)."""
        if len(judged) == 1 and set(state.effects) == set(judged) and self._base is not None:
            return [self._base]
        return self._map("drop_one", [(state, n) for n in judged])

    def backward(self, state: ModelState, named: list[str], steps: list, se: dict,
                 fixed: Sequence[str] = ()) -> tuple[ModelState, list[str], dict, dict]:
        """Drop-one check: each named effect (but those in `fixed`, found before the selection) must pass
        the forward tests with the others in (ĉ of the full model), and the rules of `outcomes` (the drop
        test on held-out data, a plausible value more than a standard error from its null); the weakest
        that fails is removed, and the check repeats.  Returns the state, the names, the standard errors
        and each judged name's held-out reduced χ² without it (the drop test)."""
        drops: dict[str, float] = {}
        while judged := [n for n in named if n not in fixed]:
            self.progress(f"backward check of {len(named)} effects")
            chi_tr, chi_te = self.chi2(state, "train"), self.chi2(state, self.test)
            k_all = 1 + sum(self.n_fitted(state, n) for n in named)
            ch = c_hat(chi_tr, self.n_train, k_all)
            res = self._drops(state, judged)
            worst, worst_gain, drops = None, np.inf, {}
            for n, (reduced, ct_w, ce_w, _err, se_w) in zip(judged, res, strict=True):
                if reduced is None:
                    continue
                k = self.n_fitted(state, n)
                lrt = max(ct_w - chi_tr, 0.0)
                dq = aicc(chi_tr / ch, k_all, self.n_train) - aicc(ct_w / ch, k_all - k, self.n_train)
                why = self._why_not(boundary_p(lrt / ch, k), dq, chi_te, ce_w, ch) if len(named) > 1 else []
                why += value_reasons(n, self.library[n], state.effects[n], se, self._held(state, n))
                why += drop_reasons(chi_te / max(self.n_test, 1), ce_w / max(self.n_test, 1), self.n_test)
                drops[n] = ce_w / max(self.n_test, 1)
                if why and lrt / ch < worst_gain:
                    worst, worst_gain = (n, reduced, why, se_w), lrt / ch
            if worst is None:
                break
            n, state, why, se = worst
            named.remove(n)
            steps.append({"removed": n, "why": "; ".join(why)})
        return state, named, se, {n: v for n, v in drops.items() if n in named}

    def pair_step(self, state: ModelState, names: Sequence[str], scores: dict, base: tuple, at: tuple,
                  best: CandidateScore | None, steps: list, singles: Sequence = ()
                  ) -> tuple[list[str], CandidateScore, ModelState] | None:
        """Two effects at once, for when each alone is mimicked by a third (the best single is then a
        look-alike of their sum): the `PAIRS` pairs of largest joint LM are refit together, and the best
        accepted one is taken when its held-out χ² is below the best single's by more than `AMBIGUITY`
        (or no single is accepted): (its two names, its score, its state).  Each member then faces the
        drop-one check like any named effect.  When the best single is a member of the best pair and that
        pair leaves the held-out gap open, its partners are also screened beside the single's own fit
        (`_partners`): the joint LM, linearised at the baseline far from that fit, can miss the true
        partner."""
        chi_tr, chi_te, step = at
        tries = self.pair_screen([n for n in names if scores[n][3]], scores, base)
        if not tries:
            return None
        self.progress(f"refit in pairs: {', '.join(a + '+' + b for a, b, _, _ in tries)}")
        fitted = {sc.name: (sc, new) for sc, new in singles if new is not None}
        res = self._map("refit", [(*_warm(state, a, b, st, fitted), lm, chi_tr, chi_te, step)
                                  for a, b, lm, st in tries])
        pairs = [(sc, new, [a, b]) for (sc, new), (a, b, _, _) in zip(res, tries, strict=True)]
        ok = sorted([r for r in pairs if r[0].accepted], key=lambda r: r[0].chi2_test)
        if ok and best is not None and best.name in ok[0][2] and not closes(ok[0][0].chi2_test, self.n_test):
            pairs += self._partners(state, fitted[best.name][1], best.name, names, pairs, at)
            ok = sorted([r for r in pairs if r[0].accepted], key=lambda r: r[0].chi2_test)
        steps.append({"step": step, "pairs": [
            {"pair": sc.name, "chi2_test": sc.chi2_test, "accepted": sc.accepted,
             "why": "; ".join(sc.reasons)} for sc, _, _ in pairs]})
        if ok and (best is None or ok[0][0].chi2_test < best.chi2_test * (1 - AMBIGUITY)):
            sc, new, names = ok[0]
            look = self._pair_look_alike(ok, state, step)
            if look is not None and "chosen" in look[3]:
                steps.append(look[3])
                return (*look[:3], {})
            return look or (names, sc, new, {})
        return None

    def _partners(self, state: ModelState, alone: ModelState, single: str, names: Sequence[str],
                  tried: list, at: tuple) -> list:
        """The pairs of `single` with the `SHORTLIST` candidates that screen best beside its own fit
        (`alone`), those not refit yet, refit from there: [(score, state, [single, partner])].  A roll
        inertia 8 % off with a regularised friction of 0.8 N: at the baseline the joint LM ranked the
        roll inertia with a valve whose knee sits below the flows (a friction in disguise) and never
        tried the friction; beside the roll inertia's fit the friction screens first."""
        chi_tr, chi_te, step = at
        others = [n for n in names if n != single]
        base = self.base_jacobian(alone)
        screened = self._map("safe_score", [(alone, n, base) for n in others])
        top = sorted([(sc[0], n, sc[1]) for n, sc in zip(others, screened, strict=True) if not sc[2]],
                     key=lambda t: -t[0])[:SHORTLIST]
        done = {frozenset(p) for _, _, p in tried}
        new = [(lm, n, st) for lm, n, st in top if frozenset((single, n)) not in done]
        if not new:
            return []
        self.progress(f"refit in pairs beside {single}: {', '.join(n for _, n, _ in new)}")
        start = ModelState(alone.k_v, state.effects, state.held)
        res = self._map("refit", [(start, (single, n), {single: alone.effects[single], n: st}, lm, chi_tr,
                                   chi_te, step) for lm, n, st in new])
        return [(sc, fit, [single, n]) for (sc, fit), (_, n, _) in zip(res, new, strict=True)]

    def _pair_look_alike(self, ok: list, state: ModelState, step: int) -> tuple | None:
        """The best two accepted pairs (`ok`, best first) when they share one member and the held-out data
        cannot tell them apart (`outcomes.told_apart`), as `_look_alikes` judges two singles: the shared
        member is named, and the step says `ambiguous` between the other two when both pairs close the
        held-out gap, a `tie` naming neither when they do not.  Returned: ([shared], the best pair's score
        and state, the step); the step's `aside` is the best pair's look-alike, in the state until the
        backward check has judged the shared member beside it (`run`), then taken out (`_without`).  With
        a `tie` the shared member is refit alone: nothing is claimed beside it, and at the pair's values
        it would carry what the look-alike took up (one circuit's gas volume −30 % beside a gas index
        that tied with a sensor gain: held-out χ²/n 241 at the pair's volume, 5.5 refit alone).
        When all the data prefer one pair (`_by_all_data`), that pair with the step saying so (`chosen`).
        None when the best pair may be named."""
        if len(ok) < 2:
            return None
        (sc, new, pa), (sc2, new2, pb) = ok[0], ok[1]
        shared = [n for n in pa if n in pb]
        if len(shared) != 1 or told_apart(self.residuals(new, self.test), self.residuals(new2, self.test)):
            return None
        keep, (x,), (y,) = shared[0], [n for n in pa if n != shared[0]], [n for n in pb if n != shared[0]]
        if not all(closes(c.chi2_test, self.n_test) for c in (sc, sc2)):
            alone, rep = self.fit(_without(new, x, {})[0], [])
            one = replace(sc, name=keep, params=dict(alone.effects[keep]), chi2_train=rep.chi2,
                          chi2_test=self.chi2(alone, self.test), stderr=stderr_of(rep))
            return [keep], one, alone, {"step": step, "tie": [x, y], "beside": keep, "why": (
                "look-alike pairs that leave the held-out gap above the practical threshold")}
        if choice := self._by_all_data(step, (x, new), (y, new2)):
            return (pa, sc, new, choice) if choice["chosen"] == x else (pb, sc2, new2, choice)
        return [keep], replace(sc, name=keep, params=dict(new.effects[keep])), new, {
            "step": step, "ambiguous": [x, y], "beside": keep, "aside": x}

    # --- the whole selection ---------------------------------------------------------------------
    def run(self, start: dict[str, dict[str, float]] | None = None) -> SelectionResult:
        """The selection; `start` holds faults found before it (a reversed polarity), in the model from the
        first step on and named (they face the drop-one check like the rest).  When the backward check
        removes a name and the held-out gap stays open (above the practical threshold) with a slot free,
        the forward search runs once more beside the names kept, without the names removed (a sensor gain
        that came in as a pair's member and did not matter took the last slot from a friction)."""
        self.progress("baseline fit")
        base, rep0 = self.fit(ModelState(k_v=self._config_kv()), [])
        chi_tr0, chi_te0 = rep0.chi2, self.chi2(base, self.test)
        self._base = (base, float(chi_tr0), chi_te0, "", {"k_v_cyl": float(rep0.stderr[0])})
        eps0 = self.epsilon(base, self.test)
        red_test0 = chi_te0 / max(self.n_test, 1)
        eps_noise = self.ev.noise_epsilon(self.test)
        gap0 = bool(red_test0 > gap_threshold(self.n_test))
        fw = _Forward(base, [], [], [], chi_tr0, chi_te0, {})
        if start:
            state, chi_tr, chi_te, se = self._from_start(base, start)
            polarity = [{"step": 0, "added": n, "from": "polarity check"} for n in start]
            fw = _Forward(state, list(start), polarity, [], chi_tr, chi_te, se)
        more = self.above_noise(fw.chi_te) if fw.named else gap0
        removed: list[str] = []
        for again in range(1 + AGAIN):
            self._forward(fw, more, removed)
            if fw.named and fw.aside is None and self.above_noise(fw.chi_te):
                fw.state, fw.se = self._final_shapes(fw.state, fw.named, fw.steps, fw.se)
            before = list(fw.named)
            kept = self._judged(fw.state, fw.named, fw.steps, fw.se, list(start or ()), fw.aside)
            removed += [n for n in before if n not in kept[1]]
            fw.state, fw.named, fw.se, drops = kept
            more = (len(removed) > 0 and not fw.ambiguous and fw.aside is None and again < AGAIN
                    and len(fw.named) < MAX_EFFECTS
                    and not closes(self.chi2(fw.state, self.test), self.n_test))
            if not more:
                break
            fw.chi_tr, fw.chi_te = self.chi2(fw.state, "train"), self.chi2(fw.state, self.test)
            fw.steps.append({"step": "again", "beside": list(fw.named), "without": list(removed)})
        state, named, se = fw.state, fw.named, fw.se
        se_model = model_error_stderr(self, state) if named else {}
        eps_after, chi_te = self.epsilon(state, self.test), self.gap_chi2(state)
        chi_tr = self.chi2(state, "train")
        return SelectionResult(
            outcome=outcome_of(named, gap0, fw.ambiguous, chi_te, self.n_test),
            named=tuple(named), state=state, baseline_state=base, baseline_fit=rep0,
            candidates=tuple(fw.candidates), steps=tuple(fw.steps), gap=gap0,
            chi2_train_before=float(chi_tr0), chi2_test_before=float(chi_te0), epsilon_before=float(eps0),
            reduced_chi2_test_before=float(red_test0), epsilon_noise=eps_noise,
            chi2_train_after=chi_tr, chi2_test_after=chi_te, epsilon_after=eps_after, n_train=self.n_train,
            n_test=self.n_test,
            ambiguous=tuple(fw.ambiguous), ambiguous_keys=tuple(fw.ambiguous_keys),
            drop_test=tuple(drops.items()), stderr=tuple(se.items()) if named else (),
            stderr_model=tuple(se_model.items()))

    def _forward(self, fw: _Forward, more: bool, skip: Sequence[str] = ()) -> None:
        """The forward search from `fw` (updated in place): a step at a time, each the best single or pair
        (`pair_step`), until the held-out gap is at the noise, `MAX_EFFECTS` are named or no candidate is
        accepted.  Look-alikes end it: `ambiguous`, a `tie` of singles naming neither, or `unneeded` beside
        names that already close the gap (a `tie` of pairs names their shared member and goes on).
        `skip`: names not tried."""
        while more and len(fw.named) < MAX_EFFECTS:
            remaining = [n for n in self.library if n not in fw.named and n not in skip]
            step = len(fw.named) + 1
            self.progress(f"screening {len(remaining)} candidates")
            r0J0 = self.base_jacobian(fw.state)
            screened = self._map("safe_score", [(fw.state, n, r0J0) for n in remaining])
            scores = dict(zip(remaining, screened, strict=True))
            ok_names = [n for n in remaining if not scores[n][2]]
            short = sorted(ok_names, key=lambda n: -scores[n][0])[:SHORTLIST]
            self.progress(f"refit with {', '.join(short)}")
            results = self._map("refit", [(fw.state, n, scores[n][1], scores[n][0], fw.chi_tr, fw.chi_te,
                                           step) for n in short])
            fw.candidates += [failed_score(n, effect_name(self.library[n]), fw.state, fw.chi_tr, fw.chi_te,
                                           step, scores[n][0], scores[n][2] or "not shortlisted")
                              for n in remaining if n not in short]
            fw.candidates += [sc for sc, _ in results]
            ok = sorted([(sc, new) for sc, new in results if sc.accepted], key=lambda x: x[0].chi2_test)
            pair = (self.pair_step(fw.state, ok_names, scores, r0J0, (fw.chi_tr, fw.chi_te, step),
                                   ok[0][0] if ok else None, fw.steps, results)
                    if len(fw.named) + 2 <= MAX_EFFECTS else None)
            closed = bool(fw.named) and closes(fw.chi_te, self.n_test)  # the search goes on above the noise
            if pair is not None and closed and "ambiguous" in pair[3]:
                fw.steps.append(_unneeded(step, pair[3]["ambiguous"], pair[0]))
                return
            if pair is not None:
                pair_names, sc, new, tie = pair
                fw.named += pair_names
                fw.steps += [{"step": step, "added": n, "from": "pair", "chi2_test": sc.chi2_test}
                             for n in pair_names]
                fw.state, fw.chi_tr, fw.chi_te, fw.se = new, sc.chi2_train, sc.chi2_test, sc.stderr
                more = self.above_noise(fw.chi_te)
                if tie:
                    fw.steps.append(tie)
                if "ambiguous" in tie:
                    fw.aside, fw.ambiguous_keys = tie["aside"], tie["ambiguous"]
                    fw.ambiguous = [effect_name(self.library[n]) for n in fw.ambiguous_keys]
                    return
                continue  # a tie names the shared member alone, and the search goes on beside it
            if not ok:
                return
            best, best_state = ok[0]
            tie = self._look_alikes(ok, step)
            if tie is not None and "chosen" in tie:
                fw.steps.append(tie)
                best, best_state = next(r for r in ok if r[0].name == tie["chosen"])
                tie = None
            if tie is not None and "ambiguous" in tie and closed:
                fw.steps.append(_unneeded(step, tie["ambiguous"]))
                return
            if tie is not None:
                fw.steps.append(tie)
                if "ambiguous" in tie:
                    fw.ambiguous_keys = tie["ambiguous"]
                    fw.ambiguous = [effect_name(self.library[n]) for n in fw.ambiguous_keys]
                    if fw.named:  # the names judged beside the best look-alike, as for pairs
                        fw.state, fw.se, fw.aside = best_state, best.stderr, best.name
                return
            fw.named.append(best.name)
            fw.steps.append({"step": step, "added": best.name, "chi2_test": best.chi2_test})
            fw.state, fw.chi_tr, fw.chi_te, fw.se = best_state, best.chi2_train, best.chi2_test, best.stderr
            more = self.above_noise(fw.chi_te)

    def _final_shapes(self, state: ModelState, named: list[str], steps: list, se: dict
                      ) -> tuple[ModelState, dict]:
        """A model left above the noise: the law-shape rounds of `shapes.free_shapes` over every named
        effect at once (a pair's members, and effects named before the step that asked for more, never
        had theirs tried), each freed shape by the same tests.  The state and its standard errors."""
        if not held_shapes(self, tuple(named), state):
            return state, se
        self.progress("law shapes of the named effects")
        cur, rep = self.fit(state, [])
        cur, rep, ce, freed, tried, why = free_shapes(self, tuple(named), cur, rep, self.chi2(cur, self.test))
        steps.append({"step": "shapes", "freed": [f"{n}.{p.name}" for n, p in freed], "chi2_test": ce,
                      "tried": tried, "why": why})
        if not freed:
            return state, se
        return cur, stderr_of(rep)

    def _judged(self, state: ModelState, named: list[str], steps: list, se: dict, fixed: list[str],
                aside: str | None) -> tuple[ModelState, list[str], dict, dict]:
        """The backward check; beside an ambiguity with the best look-alike `aside` in the model and not
        judged (either look-alike closes the gap: a name must matter beside one), then `aside` taken out,
        the names at their values beside it (refit alone, they would take up what it explains)."""
        if aside is None:
            return self.backward(state, named, steps, se, fixed=fixed)
        state, judged, se, drops = self.backward(state, [*named, aside], steps, se, fixed=[*fixed, aside])
        state, se = _without(state, aside, se)
        return state, [n for n in judged if n != aside], se, drops

    def _from_start(self, base: ModelState, start: dict) -> tuple[ModelState, float, float, dict]:
        """The baseline with the faults found before the selection, refitted: (state, χ²_train, χ²_test,
        standard errors)."""
        state, rep = self.fit(ModelState(base.k_v, {k: dict(v) for k, v in start.items()}), [])
        se = stderr_of(rep)
        return state, float(rep.chi2), self.chi2(state, self.test), se

    def _look_alikes(self, ok: list, step: int) -> dict | None:
        """The best two accepted candidates (`ok`, best first) that the held-out data cannot tell apart
        (`outcomes.told_apart`) and not both needed: the step that ends the forward search (`ambiguous`
        when both close the held-out gap, a `tie` naming neither when the best leaves it open); None when
        the best may be named; a step `chosen` when all the data prefer one of the two (`_by_all_data`)."""
        best, best_state = ok[0]
        if len(ok) < 2 or told_apart(self.residuals(best_state, self.test),
                                     self.residuals(ok[1][1], self.test)):
            return None
        rival = ok[1][0]
        try:
            both, _ = self.fit(
                ModelState(best_state.k_v, {**best_state.effects, rival.name: rival.params}, best_state.held),
                [rival.name],
            )
            both_te = self.chi2(both, self.test)
        except Exception:  # noqa: BLE001 - the pair cannot be fitted: not both needed
            both_te = np.inf
        if both_te <= best.chi2_test * (1 - AMBIGUITY):
            return None
        if all(closes(c.chi2_test, self.n_test) for c in (best, rival)):
            return (self._by_all_data(step, (best.name, best_state), (rival.name, ok[1][1]))
                    or {"step": step, "ambiguous": [best.name, rival.name]})
        if not closes(best.chi2_test, self.n_test):  # never "equally good": name neither
            return {"step": step, "tie": [best.name, rival.name], "why": (
                "look-alikes that leave the held-out gap above the practical threshold")}
        return None

    def _by_all_data(self, step: int, a: tuple[str, ModelState], b: tuple[str, ModelState]) -> dict | None:
        """Two look-alikes (name, state) that each close the held-out gap and that the held-out data cannot
        tell apart: the step naming the one all the data prefer (`outcomes.preferred`, Vuong's V of the
        first against the second on every point, each at the law shapes all the data ask for of its own,
        `shapes.shaped_for_all_data`; what both states hold is as the held-out rules left it), None when
        they explain the data equally well.  The name keeps the state the held-out rules chose."""
        (na, sa), (nb, sb) = ((n, shaped_for_all_data(self, s, (n,))) for n, s in (a, b))
        k = [sum(self.n_fitted(s, n) for n in s.effects) for s in (sa, sb)]
        v_all = vuong(self.residuals(sa, "all"), self.residuals(sb, "all"), *k)
        pick = preferred(v_all)
        if not pick:
            return None
        chosen, over = (na, nb) if pick > 0 else (nb, na)
        return {"step": step, "chosen": chosen, "over": over, "vuong_all": pick * v_all,
                "vuong_held_out": pick * vuong(*(self.residuals(x[1], self.test) for x in (a, b)))}

    def _config_kv(self) -> float:
        return self.models.config_kv(self.cfg)
