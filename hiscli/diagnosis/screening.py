"""Screening (`selection`, step 3): the one-sided score (Lagrange-multiplier) test of each candidate, and of
pairs, at the current model, from forward-difference columns of the residuals."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hiscli.diagnosis.scores import PAIRS, ModelState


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


def gn_start(params: Sequence, free: Sequence, coef: np.ndarray, fixed: dict) -> dict[str, float]:
    """The Gauss–Newton start: null + δ for the free parameters (clipped to their bounds), `fixed` else."""
    out = {q.name: fixed.get(q.name, q.null) for q in params}
    for p, d in zip(free, coef, strict=True):
        out[p.name] = float(np.clip(p.null + d, p.lower, p.upper))
    return out



class Screening:
    """The screening steps of `selection.Selector` (a mixin: states are evaluated by the selector's
    `residuals`)."""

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
                best_start = gn_start(c.params, free, coef, fixed)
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
                starts = {a: gn_start(self.library[a].params, fa, coef[:len(fa)], xa),
                          b: gn_start(self.library[b].params, fb, coef[len(fa):], xb)}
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
