r"""The selector: from a calibrated baseline, which candidate effects (if any) the data ask for.

1. Baseline: k_v,cyl fitted to the training sweeps with every known physics in the model (the gas law as
   a describing function at each sweep's drive amplitude).
2. Gap test: the held-out sweeps' reduced χ² (noise-weighted) against `GAP_RED_CHI2`.  Below it the gap
   is at the noise level (and within what a first-harmonic model can represent): outcome `none`.
3. Screening: a score (Lagrange-multiplier) test per candidate at the baseline.  With residuals r, the
   baseline Jacobian J₀ (k_v) and the candidate's J_e, P⊥ = I − J₀(J₀ᵀJ₀)⁻¹J₀ᵀ removes what recalibration
   absorbs; LM = rᵀJ̃(J̃ᵀJ̃)⁻¹J̃ᵀr with J̃ = P⊥J_e is the χ² drop a linear step would give.  For a
   parameter whose null sits on its bound, only steps into the feasible side count.
4. Refit: k_v plus each shortlisted candidate's parameters by bounded least squares from the
   Gauss–Newton step of the screen.  Scores: Λ = χ²₀ − χ²_e on the training sweeps (p-value from the
   boundary mixture ½χ²_{k−1} + ½χ²_k), ΔAICc, and the held-out χ² and Eq. 8 ε.
5. Naming: an effect is accepted when Λ is significant after Bonferroni over the candidates, ΔAICc ≤ −10,
   the held-out χ² falls by at least `MIN_HELDOUT_GAIN`, and no parameter is pinned at a bound other than
   its null.  Effects are added forward (≤ 3), each step re-screening the rest, then each named effect is
   checked to be still needed (drop-one).  Two accepted candidates whose held-out χ² are within
   `AMBIGUITY` of each other, and that are not both needed, give `ambiguous`; a gap no candidate closes
   gives `unexplained`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from scipy.stats import chi2 as chi2_dist

from hiscli.diagnosis.data import DiagnosisData, Evaluator
from hiscli.diagnosis.effects import Candidate, with_effects
from hiscli.fitting.params import FitReport, Param, least_squares_fit

if TYPE_CHECKING:
    from hiscli.config.schema import RigConfig

GAP_RED_CHI2 = 2.0  # held-out reduced χ² above this is a practical gap
ALPHA = 0.01
MIN_DAICC = -10.0
MIN_HELDOUT_GAIN = 0.3  # held-out χ² must fall by ≥ 30 % of its excess over the noise
AMBIGUITY = 0.15  # held-out χ² within 15 % of each other: the data cannot tell the two apart
MAX_EFFECTS = 3
SHORTLIST = 3


@dataclass
class ModelState:
    """A model on the path: k_v and the values of the effects it holds."""

    k_v: float
    effects: dict[str, dict[str, float]] = field(default_factory=dict)  # candidate -> param values

    def config(self, cfg: RigConfig, library: dict[str, Candidate]) -> RigConfig:
        fx = {name: library[name].to_effect(v) for name, v in self.effects.items()}
        return with_effects(cfg, fx, self.k_v)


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

    def as_dict(self) -> dict:
        return {
            "name": self.name,
            "params": self.params,
            "k_v": self.k_v,
            "epsilon": self.epsilon_test,
            "delta_aicc": self.delta_aicc,
            "chi2_train": self.chi2_train,
            "chi2_test": self.chi2_test,
            "lm_score": self.lm,
            "lrt": self.lrt,
            "p_value": self.p_value,
            "at_bound": self.at_bound,
            "stderr": self.stderr,
            "accepted": self.accepted,
            "reasons": self.reasons,
            "step": self.step,
        }


def aicc(chi2: float, k: int, n: int) -> float:
    return chi2 + 2 * k + (2 * k * (k + 1) / (n - k - 1) if n - k - 1 > 0 else np.inf)


class Selector:
    """Runs the baseline, screening, refits and forward/backward selection on `DiagnosisData`."""

    def __init__(
        self,
        cfg: RigConfig,
        data: DiagnosisData,
        library: Sequence[Candidate],
        progress: Callable[[str], None] | None = None,
    ):
        self.cfg, self.data = cfg, data
        self.library = {c.name: c for c in library}
        self.ev = Evaluator(data)
        self.progress = progress or (lambda msg: None)
        self.n_train = self.ev.n_points("train")
        # with nothing held out the gap is judged on the fitted data (and the workflow names nothing)
        self.test = "test" if self.ev.n_points("test") else "train"
        self.n_test = self.ev.n_points(self.test)

    # --- fitting ---------------------------------------------------------------------------------
    def _params(self, state: ModelState, names: Sequence[str]) -> list[Param]:
        out = [Param("k_v_cyl", state.k_v, 1e7, 1e12, scale=1e9)]
        for n in names:
            c = self.library[n]
            vals = state.effects.get(n, {p.name: p.start for p in c.params})
            for p in c.params:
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

    def _state(self, values: dict[str, float], names: Sequence[str], base: ModelState) -> ModelState:
        eff = {k: dict(v) for k, v in base.effects.items()}
        for n in names:
            eff[n] = {p.name: values[f"{n}.{p.name}"] for p in self.library[n].params}
        return ModelState(k_v=values["k_v_cyl"], effects=eff)

    def fit(self, base: ModelState, names: Sequence[str], max_nfev: int = 40) -> tuple[ModelState, FitReport]:
        """Refit k_v and the parameters of `names` (the effects in `base` refit too)."""
        names = list(dict.fromkeys([*base.effects, *names]))
        params = self._params(base, names)

        def residual(values):
            return self.ev.residuals(self._state(values, names, base).config(self.cfg, self.library), "train")

        rep = least_squares_fit(residual, params, sigma_known=True, max_nfev=max_nfev, diff_step=1e-3)
        return self._state(rep.params, names, base), rep

    def chi2(self, state: ModelState, which: str) -> float:
        return self.ev.chi2(state.config(self.cfg, self.library), which)

    def epsilon(self, state: ModelState, which: str = "test") -> float:
        return self.ev.epsilon(state.config(self.cfg, self.library), which)

    # --- screening -------------------------------------------------------------------------------
    def score(self, state: ModelState, name: str) -> tuple[float, dict[str, float]]:
        """LM statistic of adding `name` at `state`, and the Gauss–Newton start it suggests."""
        c = self.library[name]
        base_cfg = state.config(self.cfg, self.library)
        r0 = self.ev.residuals(base_cfg, "train")
        h = 0.01 * state.k_v
        J0 = ((self.ev.residuals(with_effects(base_cfg, {}, state.k_v + h), "train") - r0) / h)[:, None]
        best, best_start = 0.0, {p.name: p.start for p in c.params}
        # parameters that exist only away from the null (the valve's knee) are scanned on a grid
        grids = [{}] if name != "valve_nonlinearity" else [{"knee_flow": q} for q in (3e-5, 1e-4, 3e-4)]
        for fixed in grids:
            free = [p for p in c.params if p.name not in fixed]
            cols = []
            for p in free:
                step = p.start - p.null
                vals = {q.name: fixed.get(q.name, q.null) for q in c.params}
                vals[p.name] = p.null + step
                cfg_e = with_effects(base_cfg, {name: c.to_effect(vals)}, state.k_v)
                cols.append((self.ev.residuals(cfg_e, "train") - r0) / step)
            Je = np.column_stack(cols)
            P = Je - J0 @ np.linalg.lstsq(J0, Je, rcond=None)[0]
            coef, *_ = np.linalg.lstsq(P, -r0, rcond=None)
            # only steps into the physical side of a null on its bound
            ok = all(
                not (p.null <= p.lower and d < 0) and not (p.null >= p.upper and d > 0)
                for p, d in zip(free, coef, strict=True)
            )
            lm = float(np.sum((P @ coef) ** 2)) if ok else 0.0
            if lm > best:
                best = lm
                best_start = {q.name: fixed.get(q.name, q.null) for q in c.params}
                for p, d in zip(free, coef, strict=True):
                    best_start[p.name] = float(np.clip(p.null + d, p.lower, p.upper))
        return best, best_start

    # --- the whole selection ---------------------------------------------------------------------
    def run(self) -> dict:
        self.progress("baseline fit")
        base, rep0 = self.fit(ModelState(k_v=self._config_kv()), [])
        out = {"baseline": {"k_v": base.k_v, "fit": rep0.as_dict()}, "baseline_state": base}
        chi_tr0, chi_te0 = rep0.chi2, self.chi2(base, self.test)
        eps0 = self.epsilon(base, self.test)
        red_test0 = chi_te0 / max(self.n_test, 1)
        out.update(
            chi2_train_before=chi_tr0,
            chi2_test_before=chi_te0,
            epsilon_before=eps0,
            reduced_chi2_test_before=red_test0,
            epsilon_noise=self.ev.noise_epsilon(self.test),
        )
        gap = red_test0 > GAP_RED_CHI2
        out["gap"] = bool(gap)
        steps, named, candidates = [], [], []
        state, chi_tr, chi_te = base, chi_tr0, chi_te0
        m = len(self.library)
        while gap and len(named) < MAX_EFFECTS:
            remaining = [n for n in self.library if n not in named]
            self.progress(f"screening {len(remaining)} candidates")
            scores = {n: self.score(state, n) for n in remaining}
            short = sorted(remaining, key=lambda n: -scores[n][0])[:SHORTLIST]
            results = []
            for n in short:
                self.progress(f"refit with {n}")
                trial = ModelState(state.k_v, {**state.effects, n: scores[n][1]})
                new, rep = self.fit(trial, [n])
                ct, ce = rep.chi2, self.chi2(new, self.test)
                k = len(self.library[n].params)
                lrt = max(chi_tr - ct, 0.0)
                p = 0.5 * chi2_dist.sf(lrt, k) + 0.5 * (
                    chi2_dist.sf(lrt, k - 1) if k > 1 else float(lrt <= 0)
                )
                daicc = aicc(ct, len(rep.names), self.n_train) - aicc(
                    chi_tr, len(rep.names) - k, self.n_train
                )
                vals = new.effects[n]
                pinned = [
                    f"{n}.{q.name}"
                    for q in self.library[n].params
                    if f"{n}.{q.name}" in rep.at_bound() and not np.isclose(vals[q.name], q.null)
                ]
                sc = CandidateScore(
                    name=n,
                    params=vals,
                    k_v=new.k_v,
                    chi2_train=ct,
                    chi2_test=ce,
                    epsilon_test=self.epsilon(new, self.test),
                    lm=scores[n][0],
                    lrt=lrt,
                    p_value=float(p),
                    delta_aicc=float(daicc),
                    at_bound=pinned,
                    stderr={k_: float(v) for k_, v in zip(rep.names, rep.stderr, strict=True)},
                    step=len(named) + 1,
                )
                excess = chi_te - self.n_test  # the part of the held-out χ² above the noise
                if p >= ALPHA / m:
                    sc.reasons.append(f"not significant (p = {p:.2g})")
                if daicc > MIN_DAICC:
                    sc.reasons.append(f"ΔAICc {daicc:.1f} > {MIN_DAICC:g}")
                if not (ce < chi_te - MIN_HELDOUT_GAIN * max(excess, 0.0)):
                    sc.reasons.append("held-out error did not fall enough")
                if pinned:
                    sc.reasons.append(f"pinned at a bound: {', '.join(pinned)}")
                if self.library[n].is_null(vals):
                    sc.reasons.append("fitted to its null value")
                sc.accepted = not sc.reasons
                results.append((sc, new))
            for n in remaining:
                if n not in short:
                    candidates.append(
                        CandidateScore(
                            name=n,
                            params={},
                            k_v=state.k_v,
                            chi2_train=chi_tr,
                            chi2_test=chi_te,
                            epsilon_test=float("nan"),
                            lm=scores[n][0],
                            lrt=0.0,
                            p_value=1.0,
                            delta_aicc=0.0,
                            at_bound=[],
                            stderr={},
                            reasons=["not shortlisted"],
                            step=len(named) + 1,
                        )
                    )
            candidates += [sc for sc, _ in results]
            ok = sorted([(sc, new) for sc, new in results if sc.accepted], key=lambda x: x[0].chi2_test)
            if not ok:
                break
            best, best_state = ok[0]
            if len(ok) > 1 and ok[1][0].chi2_test <= best.chi2_test * (1 + AMBIGUITY):
                rival = ok[1][0]
                both, _ = self.fit(
                    ModelState(best_state.k_v, {**best_state.effects, rival.name: rival.params}), [rival.name]
                )
                if self.chi2(both, self.test) > best.chi2_test * (1 - AMBIGUITY):
                    out["ambiguous"] = [best.name, rival.name]
                    steps.append({"step": len(named) + 1, "ambiguous": [best.name, rival.name]})
                    break
            named.append(best.name)
            steps.append({"step": len(named), "added": best.name, "chi2_test": best.chi2_test})
            state, chi_tr, chi_te = best_state, best.chi2_train, best.chi2_test
            gap = chi_te / max(self.n_test, 1) > GAP_RED_CHI2
        # backward check: each named effect must still be needed
        if len(named) > 1:
            for n in list(named):
                self.progress(f"backward check: {n}")
                without = ModelState(state.k_v, {k: v for k, v in state.effects.items() if k != n})
                reduced, rep = self.fit(without, [])
                if self.chi2(reduced, self.test) <= chi_te * (1 + 0.05):
                    named.remove(n)
                    state, chi_te = reduced, self.chi2(reduced, self.test)
                    steps.append({"removed": n})
        out.update(
            state=state,
            named=named,
            steps=steps,
            candidates=candidates,
            epsilon_after=self.epsilon(state, self.test),
            chi2_test_after=self.chi2(state, self.test),
            chi2_train_after=self.chi2(state, "train"),
        )
        if not out["gap"]:
            out["outcome"] = "none"
        elif named:
            out["outcome"] = "named"
        elif out.get("ambiguous"):
            out["outcome"] = "ambiguous"
        else:
            out["outcome"] = "unexplained"
        return out

    def _config_kv(self) -> float:
        from hiscli.fitting.params import get_param

        return get_param(self.cfg, "k_v_cyl")
