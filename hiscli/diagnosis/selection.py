r"""The selector: from a calibrated baseline, which candidate effects (if any) the data ask for.

1. Baseline: k_v,cyl fitted to the training sweeps with every known physics in the model (the gas law as
   a describing function at each sweep's drive amplitude).
2. Gap test: the held-out sweeps' reduced χ² (noise-weighted) against `GAP_RED_CHI2`.  Below it the gap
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
6. Naming: an effect is accepted when Λ/ĉ is significant after Bonferroni over the candidates, ΔQAICc ≤
   −10, the held-out χ² falls by at least `MIN_HELDOUT_GAIN` of its excess over the noise, and no parameter
   is pinned at a bound other than its null (a bound that is a physical limit, `limit_lower`/`limit_upper`,
   is the candidate's simpler law: the parameter is held there and the candidate judged without it), no
   value lies outside its plausible range and not all lie within a standard error of their null
   (`outcomes`).  Effects are added forward (≤ 3), each step re-screening the
   rest while the held-out χ² is still significantly above the noise (P(χ²_{n_test} ≥ χ²_test) < α: a
   second effect can be asked for below the practical threshold, where the model is near the noise and
   the tests are no longer inflated); then each named effect must pass the same three tests on its own
   with the others in (drop-one, ĉ of the full model), and every named effect the drop test (removing it
   lifts the held-out reduced χ² above the practical threshold, `outcomes.drop_reasons`), else it is
   removed and the check repeats.  Two accepted candidates whose held-out χ² are within `AMBIGUITY` of
   each other, that are not both needed and that each close the held-out gap, give `ambiguous`; if
   the best of such look-alikes leaves the gap open, neither is named (`partial`/`unexplained`).
   Pairs: two effects present together can each be outscored alone by a look-alike of their sum.  So at a
   step with two slots left, the joint (one-sided) LM of every pair comes from the same screening columns,
   the `PAIRS` largest are refit together and judged by the same tests as a block, and the best accepted
   pair is added at once when its held-out χ² is below the best single's by more than `AMBIGUITY`.
7. Outcome: `named` when the held-out reduced χ² of the final model is at most `GAP_RED_CHI2`; `partial`
   when effects were named but it stays above; `unexplained` when no candidate closes a significant gap;
   `none` when there is no gap.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from hiscli.diagnosis.data import DiagnosisData, Evaluator
from hiscli.diagnosis.effects import with_effects
from hiscli.diagnosis.outcomes import GAP_RED_CHI2, closes, drop_reasons, limits, value_reasons
from hiscli.diagnosis.shapes import shape_freed, shape_refit
from hiscli.distributions import chi2_sf
from hiscli.fitting.params import FitReport, Param, least_squares_fit

if TYPE_CHECKING:
    from hiscli.config.schema import RigConfig

ALPHA = 0.01
MIN_DAICC = -10.0  # on the quasi-likelihood scale: ΔQAICc
MIN_HELDOUT_GAIN = 0.3  # held-out χ² must fall by ≥ 30 % of its excess over the noise
AMBIGUITY = 0.15  # held-out χ² within 15 % of each other: the data cannot tell the two apart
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
    gap: bool  # the baseline's reduced χ² was above GAP_RED_CHI2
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

    @property
    def reduced_chi2_test_after(self) -> float:
        return self.chi2_test_after / max(self.n_test, 1)


def outcome_of(named: Sequence[str], gap: bool, ambiguous: Sequence[str], red_after: float) -> str:
    """`named` (the gap closed), `partial` (named, gap stays), `none` (no gap), `ambiguous`, `unexplained`."""
    if named:
        return "named" if red_after <= GAP_RED_CHI2 else "partial"
    if not gap:
        return "none"
    return "ambiguous" if ambiguous else "unexplained"


def aicc(chi2: float, k: int, n: int) -> float:
    return chi2 + 2 * k + (2 * k * (k + 1) / (n - k - 1) if n - k - 1 > 0 else np.inf)


def c_hat(chi2: float, n: int, k: int) -> float:
    """Overdispersion of a model: χ²_min/(n − k), floored at 1 (at the noise level it is 1)."""
    return max(1.0, chi2 / max(n - k, 1))


def boundary_p(lrt: float, k: int) -> float:
    """p of Λ under ½χ²_{k−1} + ½χ²_k (one parameter on its boundary)."""
    return float(0.5 * chi2_sf(lrt, k) + 0.5 * (chi2_sf(lrt, k - 1) if k > 1 else float(lrt <= 0)))


def _failed(name: str, effect: str, state: ModelState, chi_tr: float, chi_te: float, step: int,
            lm: float, why: str) -> CandidateScore:
    return CandidateScore(name=name, params={}, k_v=state.k_v, chi2_train=chi_tr, chi2_test=chi_te,
                          epsilon_test=float("nan"), lm=lm, lrt=0.0, p_value=1.0, delta_aicc=0.0,
                          at_bound=[], stderr={}, reasons=[why], step=step, effect=effect,
                          failed=why.startswith("failed"))


def one_sided_lm(Je: np.ndarray, free: Sequence, r0: np.ndarray, J0: np.ndarray) -> tuple[float, np.ndarray]:
    """LM = ‖P J̃ δ‖² with J̃ = P⊥J_e and δ = argmin ‖J̃δ + r₀‖, one-sided: a parameter whose null sits on
    its bound and whose step would leave the physical side is held at its null (active set), the others
    scored again.  Returns LM and δ (0 for a held parameter)."""
    keep = list(range(len(free)))
    coef = np.zeros(len(free))
    while keep:
        P = Je[:, keep] - J0 @ np.linalg.lstsq(J0, Je[:, keep], rcond=None)[0]
        d, *_ = np.linalg.lstsq(P, -r0, rcond=None)
        out = [i for i, x in zip(keep, d, strict=True)
               if (free[i].null <= free[i].lower and x < 0) or (free[i].null >= free[i].upper and x > 0)]
        if not out:
            coef[keep] = d
            return float(np.sum((P @ d) ** 2)), coef
        keep = [i for i in keep if i not in out]
    return 0.0, coef


def _start(params: Sequence, free: Sequence, coef: np.ndarray, fixed: dict) -> dict[str, float]:
    """The Gauss–Newton start: null + δ for the free parameters (clipped to their bounds), `fixed` else."""
    out = {q.name: fixed.get(q.name, q.null) for q in params}
    for p, d in zip(free, coef, strict=True):
        out[p.name] = float(np.clip(p.null + d, p.lower, p.upper))
    return out


def _warm(state: ModelState, a: str, b: str, starts: dict, fitted: dict) -> tuple:
    """A pair's refit start: from the better of its members' single refits (its k_v and values), the
    other member at the pair's Gauss–Newton start; without one, the Gauss–Newton start of both."""
    done = sorted((fitted[n][0].chi2_train, n) for n in (a, b) if n in fitted)
    if not done:
        return state, (a, b), starts
    n = done[0][1]
    single = fitted[n][1]
    return ModelState(single.k_v, state.effects, state.held), (a, b), {**starts, n: single.effects[n]}


_ACTIVE: Selector | None = None  # the selector a forked worker process works for
_SNAP: tuple = ()  # its evaluator's warm starts and cache when the workers were forked


def _worker(task: tuple) -> object:
    from threadpoolctl import threadpool_limits

    method, args = task
    _ACTIVE.ev.restore(_SNAP)  # a worker may take several tasks: each starts where the serial loop does
    with threadpool_limits(limits=1, user_api="blas"):
        return getattr(_ACTIVE, method)(*args)


class Selector:
    """Runs the baseline, screening, refits and forward/backward selection on `DiagnosisData`."""

    def __init__(
        self,
        cfg: RigConfig,
        data: DiagnosisData,
        library: Sequence,
        progress: Callable[[str], None] | None = None,
        jobs: int | None = None,
    ):
        self.cfg, self.data = cfg, data
        self.library = {c.name: c for c in library}
        self.ev = Evaluator(data)
        self.progress = progress or (lambda msg: None)
        self.jobs = jobs if jobs is not None else int(os.environ.get("HIS_JOBS", min(2, os.cpu_count() or 1)))
        self.n_train = self.ev.n_points("train")
        # with nothing held out the gap is judged on the fitted data (and the workflow names nothing)
        self.test = "test" if self.ev.n_points("test") else "train"
        self.n_test = self.ev.n_points(self.test)
        self._base: tuple | None = None  # the baseline fit, as `drop_one` returns it (set by `run`)

    # --- evaluating a state ----------------------------------------------------------------------
    def residuals(self, state: ModelState, which: str) -> np.ndarray:
        cfg = state.config(self.cfg, self.library)
        return self.ev.residuals(cfg, which, state.faults(self.library), state.rig_key(self.library))

    def chi2(self, state: ModelState, which: str) -> float:
        return float(np.sum(self.residuals(state, which) ** 2))

    def epsilon(self, state: ModelState, which: str = "test") -> float:
        cfg = state.config(self.cfg, self.library)
        return self.ev.epsilon(cfg, which, state.faults(self.library), state.rig_key(self.library))

    def curves(self, state: ModelState, which: str = "all") -> list:
        """Model curves as the analysis would see them through the state's measurement chain."""
        from hiscli.diagnosis.instruments import measured_view

        curves = self.ev.curves(state.config(self.cfg, self.library), which, state.rig_key(self.library))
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
        from hiscli.diagnosis.data import solve_describing
        from hiscli.diagnosis.instruments import measured_view
        from hiscli.model import halfcar_from_config
        from hiscli.units import hz_to_rad

        d = self.data.frf[i]
        model = halfcar_from_config(state.config(self.cfg, self.library), d.mass_config, d.arrangement,
                                    d.mean_pressure_Pa, d.source)
        c = solve_describing(model, hz_to_rad(f_hz), d.amplitude_m, 1e-6).transmissibility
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

    # --- screening -------------------------------------------------------------------------------
    def _grid(self, c) -> tuple[dict, ...]:
        """Values of alt-only parameters held fixed while screening (the candidate's own grid)."""
        return tuple(getattr(c, "screen_grid", ())) or ({},)

    def base_jacobian(self, state: ModelState) -> tuple[np.ndarray, np.ndarray]:
        """Residuals r₀ at `state` and J₀ = ∂r/∂k_v (forward difference, 1 %): shared by every screen."""
        r0 = self.residuals(state, "train")
        h = 0.01 * state.k_v
        J0 = ((self.residuals(ModelState(state.k_v + h, state.effects), "train") - r0) / h)[:, None]
        return r0, J0

    def score(self, state: ModelState, name: str, base: tuple | None = None
              ) -> tuple[float, dict[str, float], tuple]:
        """LM statistic of adding `name` at `state`, the Gauss–Newton start it suggests, and its screening
        columns (free parameters, J_e, the fixed grid values) for screening it in a pair."""
        c = self.library[name]
        r0, J0 = base if base is not None else self.base_jacobian(state)
        best, best_start, cols = 0.0, {p.name: p.start for p in c.params}, ()
        for fixed in self._grid(c):
            free = [p for p in c.params if p.name not in fixed and not getattr(p, "shape", False)]
            Je = np.column_stack([self._column(state, name, p, fixed, r0) for p in free])
            lm, coef = one_sided_lm(Je, free, r0, J0)
            if lm > best:
                best, cols = lm, (free, Je, fixed)
                best_start = _start(c.params, free, coef, fixed)
        return best, best_start, cols

    def _column(self, state: ModelState, name: str, p, fixed: dict, r0: np.ndarray) -> np.ndarray:
        """∂r/∂p of candidate `name` at its null (a secant to its start value), the others at `fixed`/null."""
        c = self.library[name]
        step = p.start - p.null
        vals = {q.name: fixed.get(q.name, q.null) for q in c.params}
        vals[p.name] = p.null + step
        return (self.residuals(ModelState(state.k_v, {**state.effects, name: vals}), "train") - r0) / step

    def pair_screen(self, names: Sequence[str], scores: dict, base: tuple) -> list[tuple]:
        """The `PAIRS` pairs of candidates with the largest joint LM statistic (their screening columns
        side by side, one-sided as for one): (a, b, LM_ab, {a: start, b: start})."""
        r0, J0 = base
        out = []
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                (fa, Ja, xa), (fb, Jb, xb) = scores[a][3], scores[b][3]
                lm, coef = one_sided_lm(np.column_stack([Ja, Jb]), [*fa, *fb], r0, J0)
                starts = {a: _start(self.library[a].params, fa, coef[:len(fa)], xa),
                          b: _start(self.library[b].params, fb, coef[len(fa):], xb)}
                out.append((a, b, lm, starts))
        return sorted(out, key=lambda t: -t[2])[:PAIRS]

    def safe_score(self, state: ModelState, name: str, base: tuple | None = None
                   ) -> tuple[float, dict[str, float], str, tuple]:
        """`score`, with a failure (a config the validator refuses, a model that fails) as its reason."""
        try:
            lm, start, cols = self.score(state, name, base)
            return (lm if np.isfinite(lm) else 0.0), start, "", cols
        except Exception as exc:  # noqa: BLE001 - any failure of one candidate is that candidate's
            why = f"failed in screening: {type(exc).__name__}: {str(exc).splitlines()[0][:160]}"
            return 0.0, {}, why, ()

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

    # --- one candidate's refit and tests ----------------------------------------------------------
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
            return _failed(key, eff, state, chi_tr, chi_te, step, lm, why), None
        if not (np.isfinite(ct) and np.isfinite(ce)):
            why = "failed in the refit: non-finite χ²"
            return _failed(key, eff, state, chi_tr, chi_te, step, lm, why), None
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
        pinned = [f"{n}.{q.name}" for n in names for q in self.library[n].params
                  if f"{n}.{q.name}" in rep.at_bound() and not np.isclose(new.effects[n][q.name], q.null)
                  and not q.limit_at(new.effects[n][q.name])]
        sc = CandidateScore(
            name=key, params=vals, k_v=new.k_v, chi2_train=ct, chi2_test=ce, epsilon_test=eps, lm=lm,
            lrt=lrt, p_value=boundary_p(lrt / ch, k), delta_aicc=float(daicc), at_bound=pinned,
            stderr={k_: float(v) for k_, v in zip(rep.names, rep.stderr, strict=True)}, step=step,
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
            se = {k: float(v) for k, v in zip(rep.names, rep.stderr, strict=True)}
            return reduced, float(rep.chi2), self.chi2(reduced, self.test), "", se
        except Exception as exc:  # noqa: BLE001
            return None, np.inf, np.inf, f"{type(exc).__name__}: {exc}", {}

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
                why += drop_reasons(chi_te / max(self.n_test, 1), ce_w / max(self.n_test, 1))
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
        drop-one check like any named effect."""
        chi_tr, chi_te, step = at
        tries = self.pair_screen([n for n in names if scores[n][3]], scores, base)
        if not tries:
            return None
        self.progress(f"refit in pairs: {', '.join(a + '+' + b for a, b, _, _ in tries)}")
        fitted = {sc.name: (sc, new) for sc, new in singles if new is not None}
        res = self._map("refit", [(*_warm(state, a, b, st, fitted), lm, chi_tr, chi_te, step)
                                  for a, b, lm, st in tries])
        steps.append({"step": step, "pairs": [
            {"pair": sc.name, "chi2_test": sc.chi2_test, "accepted": sc.accepted,
             "why": "; ".join(sc.reasons)} for sc, _ in res]})
        ok = sorted([(sc, new, [a, b]) for (sc, new), (a, b, _, _) in zip(res, tries, strict=True)
                     if sc.accepted], key=lambda r: r[0].chi2_test)
        if ok and (best is None or ok[0][0].chi2_test < best.chi2_test * (1 - AMBIGUITY)):
            sc, new, names = ok[0]
            return names, sc, new
        return None

    def above_noise(self, chi_te: float) -> bool:
        """After a name: is the held-out χ² still significantly above the noise (χ² with n_test dof)?"""
        return bool(chi2_sf(chi_te, max(self.n_test, 1)) < ALPHA)

    # --- the whole selection ---------------------------------------------------------------------
    def run(self, start: dict[str, dict[str, float]] | None = None) -> SelectionResult:
        """The selection; `start` holds faults found before it (a reversed polarity), in the model from the
        first step on and named (they face the drop-one check like the rest)."""
        self.progress("baseline fit")
        base, rep0 = self.fit(ModelState(k_v=self._config_kv()), [])
        chi_tr0, chi_te0 = rep0.chi2, self.chi2(base, self.test)
        self._base = (base, float(chi_tr0), chi_te0, "", {"k_v_cyl": float(rep0.stderr[0])})
        eps0 = self.epsilon(base, self.test)
        red_test0 = chi_te0 / max(self.n_test, 1)
        eps_noise = self.ev.noise_epsilon(self.test)
        gap = red_test0 > GAP_RED_CHI2
        gap0 = bool(gap)
        ambiguous: list[str] = []
        ambiguous_keys: list[str] = []
        steps, named, candidates = [], [], []
        state, chi_tr, chi_te, se = base, chi_tr0, chi_te0, {}
        if start:
            state, rep = self.fit(ModelState(base.k_v, {k: dict(v) for k, v in start.items()}), [])
            chi_tr, chi_te = float(rep.chi2), self.chi2(state, self.test)
            se = {k: float(v) for k, v in zip(rep.names, rep.stderr, strict=True)}
            named = list(start)
            steps = [{"step": 0, "added": n, "from": "polarity check"} for n in start]
            gap = chi_te / max(self.n_test, 1) > GAP_RED_CHI2
        more = self.above_noise(chi_te) if named else gap
        while more and len(named) < MAX_EFFECTS:
            remaining = [n for n in self.library if n not in named]
            step = len(named) + 1
            self.progress(f"screening {len(remaining)} candidates")
            r0J0 = self.base_jacobian(state)
            screened = self._map("safe_score", [(state, n, r0J0) for n in remaining])
            scores = dict(zip(remaining, screened, strict=True))
            ok_names = [n for n in remaining if not scores[n][2]]
            short = sorted(ok_names, key=lambda n: -scores[n][0])[:SHORTLIST]
            self.progress(f"refit with {', '.join(short)}")
            results = self._map("refit", [(state, n, scores[n][1], scores[n][0], chi_tr, chi_te, step)
                                          for n in short])
            for n in remaining:
                if n not in short:
                    why = scores[n][2] or "not shortlisted"
                    candidates.append(_failed(n, effect_name(self.library[n]), state, chi_tr, chi_te, step,
                                              scores[n][0], why))
            candidates += [sc for sc, _ in results]
            ok = sorted([(sc, new) for sc, new in results if sc.accepted], key=lambda x: x[0].chi2_test)
            pair = (self.pair_step(state, ok_names, scores, r0J0, (chi_tr, chi_te, step),
                                   ok[0][0] if ok else None, steps, results)
                    if len(named) + 2 <= MAX_EFFECTS else None)
            if pair is not None:
                pair_names, sc, new = pair
                named += pair_names
                steps += [{"step": step, "added": n, "from": "pair", "chi2_test": sc.chi2_test}
                          for n in pair_names]
                state, chi_tr, chi_te, se = new, sc.chi2_train, sc.chi2_test, sc.stderr
                more = self.above_noise(chi_te)
                continue
            if not ok:
                break
            best, best_state = ok[0]
            if len(ok) > 1 and ok[1][0].chi2_test <= best.chi2_test * (1 + AMBIGUITY):
                rival = ok[1][0]
                try:
                    both, _ = self.fit(
                        ModelState(best_state.k_v, {**best_state.effects, rival.name: rival.params},
                                   best_state.held),
                        [rival.name],
                    )
                    both_te = self.chi2(both, self.test)
                except Exception:  # noqa: BLE001 - the pair cannot be fitted: not both needed
                    both_te = np.inf
                if both_te > best.chi2_test * (1 - AMBIGUITY):
                    if all(closes(c.chi2_test, self.n_test) for c in (best, rival)):
                        ambiguous = [effect_name(self.library[best.name]),
                                     effect_name(self.library[rival.name])]
                        ambiguous_keys = [best.name, rival.name]
                        steps.append({"step": step, "ambiguous": ambiguous_keys})
                        break
                    if not closes(best.chi2_test, self.n_test):  # never "equally good": name neither
                        steps.append({"step": step, "tie": [best.name, rival.name], "why": (
                            "look-alikes that leave the held-out gap above the practical threshold")})
                        break
            named.append(best.name)
            steps.append({"step": step, "added": best.name, "chi2_test": best.chi2_test})
            state, chi_tr, chi_te, se = best_state, best.chi2_train, best.chi2_test, best.stderr
            more = self.above_noise(chi_te)
        state, named, se, drops = self.backward(state, named, steps, se, fixed=list(start or ()))
        eps_after, chi_te = self.epsilon(state, self.test), self.chi2(state, self.test)
        chi_tr = self.chi2(state, "train")
        return SelectionResult(
            outcome=outcome_of(named, gap0, ambiguous, chi_te / max(self.n_test, 1)),
            named=tuple(named), state=state, baseline_state=base, baseline_fit=rep0,
            candidates=tuple(candidates), steps=tuple(steps), gap=gap0,
            chi2_train_before=float(chi_tr0), chi2_test_before=float(chi_te0), epsilon_before=float(eps0),
            reduced_chi2_test_before=float(red_test0), epsilon_noise=eps_noise,
            chi2_train_after=chi_tr, chi2_test_after=chi_te, epsilon_after=eps_after, n_train=self.n_train,
            n_test=self.n_test,
            ambiguous=tuple(ambiguous), ambiguous_keys=tuple(ambiguous_keys),
            drop_test=tuple(drops.items()))

    def _config_kv(self) -> float:
        from hiscli.fitting.params import get_param

        return get_param(self.cfg, "k_v_cyl")
