"""Two pairs of effects that share a member and that the held-out data cannot tell apart (a suspension
damping with a gas index, or with one circuit's gas volume: the same n·p/V to first order) are judged as
two single look-alikes are: the shared member is named alone, the other two are `ambiguous` when both
pairs close the held-out gap, a `tie` naming neither when they do not.  The selector's judgement on
stand-in residuals: Vuong's statistic of `outcomes.told_apart` decides, computed here by hand as the
second method."""

from __future__ import annotations

import numpy as np

from hiscli.diagnosis.outcomes import ALPHA_APART, gap_threshold
from hiscli.diagnosis.selection import CandidateScore, ModelState, Selector

KV = 3.0e9
N = 444


def score(name: str, chi2_test: float) -> CandidateScore:
    return CandidateScore(name=name, params={}, k_v=KV, chi2_train=chi2_test, chi2_test=chi2_test,
                          epsilon_test=1e-6, lm=1.0, lrt=1.0, p_value=0.0, delta_aicc=-20.0, at_bound=[],
                          stderr={}, accepted=True)


class Stand(Selector):
    """A selector whose residuals are given per state (no model): `fit` keeps its start."""

    def __init__(self, residuals: dict):
        self.test, self.n_test, self._r = "test", N, residuals

    def residuals(self, state, which):
        return self._r[tuple(sorted(state.effects))]

    def chi2(self, state, which):
        return float(np.sum(self.residuals(state, which) ** 2))

    def fit(self, base, names, max_nfev=40):
        class Rep:
            chi2, names, stderr = 500.0, ["k_v_cyl"], [1.0]
        return base, Rep()


def vuong(r_best, r_rival) -> float:
    ell = r_rival**2 - r_best**2
    return ell.sum() / (np.sqrt(ell.size) * ell.std(ddof=1))


def campaign(shift: float, scale: float = 1.0):
    rng = np.random.default_rng(7)
    noise = rng.standard_normal(N) * scale
    rival = noise + shift * rng.standard_normal(N)
    st = {k: {"p": 1.0} for k in ("damping", "gas", "volume")}
    r = {("damping", "gas"): noise, ("damping", "volume"): rival, ("damping",): 3.0 * noise}
    ok = [(score("damping+gas", float(noise @ noise)), ModelState(KV, {k: st[k] for k in ("damping", "gas")}),
           ["damping", "gas"]),
          (score("damping+volume", float(rival @ rival)),
           ModelState(KV, {k: st[k] for k in ("damping", "volume")}), ["damping", "volume"])]
    return Stand(r), ok, vuong(noise, rival)


def test_look_alike_pairs_name_the_shared_member_and_leave_the_others_ambiguous():
    sel, ok, v = campaign(shift=0.02)
    assert v < 2.326 and ALPHA_APART == 0.01  # not told apart at 1 %, one-sided
    names, one, full, tie = sel._pair_look_alike(ok, ModelState(KV), step=1)
    assert names == ["damping"] and full is ok[0][1]  # the best pair, its look-alike still in
    assert tie["ambiguous"] == ["gas", "volume"] and tie["beside"] == "damping" and tie["aside"] == "gas"
    assert one.name == "damping" and one.chi2_test == ok[0][0].chi2_test


class Judged(Stand):
    """`backward` records what it judged and drops nothing."""

    def backward(self, state, named, steps, se, fixed=()):
        self.seen = (state, list(named), list(fixed))
        return state, named, se, {n: 1.0 for n in named if n not in fixed}


def test_a_name_beside_look_alikes_is_judged_with_the_best_look_alike_in_then_without_it():
    """Refit or judged alone, a weak name beside a look-alike is measured against the gap the look-alike
    closes (a suspension damping of 7.7 N s/m beside a gas index: held-out χ²/n 13.1 with it, 15.2 without,
    short of the drop test's margin, so it was dropped); beside the best look-alike it is judged as it
    was added, and named at that model's values."""
    stand, ok, _ = campaign(shift=0.02)
    sel = Judged(stand._r)
    _, _, full, tie = sel._pair_look_alike(ok, ModelState(KV), step=1)
    se = {"k_v_cyl": 1.0, "damping.p": 0.1, "gas.p": 0.2}
    state, named, se_out, drops = sel._judged(full, ["damping"], [], se, [], tie["aside"])
    assert sorted(sel.seen[0].effects) == ["damping", "gas"] and sel.seen[1:] == (["damping", "gas"], ["gas"])
    assert named == ["damping"] and sorted(state.effects) == ["damping"] and drops == {"damping": 1.0}
    assert state.effects["damping"] is full.effects["damping"]
    assert se_out == {"k_v_cyl": 1.0, "damping.p": 0.1}
    assert sel._judged(full, ["damping", "gas"], [], se, [], None)[1] == ["damping", "gas"]


def test_pairs_the_data_tell_apart_are_named_as_the_best_pair():
    sel, ok, v = campaign(shift=0.5)
    assert v > 5.0
    assert sel._pair_look_alike(ok, ModelState(KV), step=1) is None


def test_look_alike_pairs_that_leave_the_gap_open_name_neither_other():
    sel, ok, v = campaign(shift=0.02, scale=1.5)  # χ²/n ≈ 2.25, above the threshold
    assert ok[0][0].chi2_test / N > gap_threshold(N) and v < 2.326
    tie = sel._pair_look_alike(ok, ModelState(KV), step=1)[3]
    assert tie["tie"] == ["gas", "volume"] and "ambiguous" not in tie


def test_pairs_without_a_shared_member_are_left_to_the_singles():
    sel, ok, _ = campaign(shift=0.02)
    ok[1] = (ok[1][0], ModelState(KV, {"valve": {}, "volume": {}}), ["valve", "volume"])
    assert sel._pair_look_alike(ok, ModelState(KV), step=1) is None
