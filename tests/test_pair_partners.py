"""A pair's partner searched for beside the best single's own fit (`Selector._partners`).  The pair step
ranks pairs by a joint LM linearised at the baseline.  When one member is far off (a large recalibration),
that point is far from the member's own fit, and the ranking of its partners there is poor.  So when the
best single is a member of the best pair and that pair leaves the held-out gap open, the candidates are
screened again beside the single's fit, and the `SHORTLIST` best that were not tried are refit as pairs
with it.

An outside campaign (virtual rig, 3 decays and 6 sweeps at 0.5 Hz steps) is the case.  Mass config 4's
roll inertia was 8 % off, with a regularised friction of 0.8 N.  It came out as the roll inertia and a valve
whose knee sat below the flows (a friction in disguise), `partial`; the friction's pair was never refit.
With its partners screened beside the roll inertia, the friction was named, at 0.795 N.

Here the control flow on a scripted stand-in (no model): the screens and the refits are given."""

from __future__ import annotations

from hiscli.diagnosis.selection import CandidateScore, ModelState, Selector

KV, N = 3.0e9, 444
ALONE = ModelState(2.9e9, {"inertia": {"value": 240.0}})  # the single's own fit


def score(name: str, chi2_test: float) -> CandidateScore:
    return CandidateScore(name=name, params={}, k_v=KV, chi2_train=chi2_test, chi2_test=chi2_test,
                          epsilon_test=1e-6, lm=1.0, lrt=1.0, p_value=0.0, delta_aicc=-20.0, at_bound=[],
                          stderr={}, accepted=True)


class Pairs(Selector):
    """`refits`: frozenset(pair) -> its held-out χ² (every pair accepted); `beside`: each candidate's LM
    screened beside the single's fit; the baseline's pairs are those of `baseline`."""

    def __init__(self, refits: dict, baseline: list[tuple[str, str]], beside: dict[str, float]):
        self.refits, self.baseline, self.beside, self.n_test = refits, baseline, beside, N
        self.progress = lambda msg: None
        self.screened_at, self.refit = [], []

    def pair_screen(self, names, scores, base):
        return [(a, b, 1.0, {}) for a, b in self.baseline]

    def base_jacobian(self, state):
        return None, None

    def _map(self, method, arglist):
        if method == "safe_score":
            self.screened_at += [st for st, _, _ in arglist]
            return [(self.beside[n], {}, "", ()) for _, n, _ in arglist]
        self.refit += [tuple(names) for _, names, *_ in arglist]
        return [(score("+".join(names), self.refits[frozenset(names)]),
                 ModelState(KV, {n: {} for n in names})) for _, names, *_ in arglist]

    def _pair_look_alike(self, ok, state, step):
        return None


def step_of(sel: Pairs, best: CandidateScore | None) -> tuple[object, list]:
    steps: list = []
    names = ["inertia", "valve", "gas", "friction", "gain"]
    scores = {n: (1.0, {}, "", ((), None, None)) for n in names}
    singles = [(best, ALONE)] if best is not None else []
    out = sel.pair_step(ModelState(KV), names, scores, (None, None), (3.0 * N, 40.0 * N, 1), best, steps,
                        singles)
    return out, steps


REFITS = {frozenset(("inertia", "valve")): 1.6 * N, frozenset(("inertia", "gas")): 2.8 * N,
          frozenset(("inertia", "friction")): 1.05 * N, frozenset(("inertia", "gain")): 3.0 * N,
          frozenset(("gas", "valve")): 30.0 * N}
BESIDE = {"valve": 50.0, "gas": 5.0, "friction": 80.0, "gain": 20.0}


def test_the_partner_the_baseline_missed_is_found_beside_the_single():
    sel = Pairs(REFITS, [("inertia", "valve"), ("inertia", "gas"), ("gas", "valve")], BESIDE)
    out, steps = step_of(sel, score("inertia", 3.9 * N))
    assert sel.screened_at == [ALONE] * 4  # every other candidate, beside the single's own fit
    # the three best beside it, less the pair already refit (inertia+valve): friction and gain
    assert sel.refit[3:] == [("inertia", "friction"), ("inertia", "gain")]
    assert out is not None and out[0] == ["inertia", "friction"]
    assert len(steps[0]["pairs"]) == 5


def test_a_best_pair_that_closes_the_gap_is_not_searched_further():
    sel = Pairs({**REFITS, frozenset(("inertia", "valve")): 1.1 * N},
                [("inertia", "valve"), ("inertia", "gas"), ("gas", "valve")], BESIDE)
    out, _ = step_of(sel, score("inertia", 3.9 * N))
    assert sel.screened_at == [] and out[0] == ["inertia", "valve"]


def test_a_best_single_outside_the_best_pair_is_not_screened_again():
    sel = Pairs(REFITS, [("gas", "valve"), ("inertia", "gas")], BESIDE)
    out, _ = step_of(sel, score("friction", 40.0 * N))  # a look-alike of the pair's sum
    assert sel.screened_at == [] and out is not None and out[0] == ["inertia", "gas"]


def test_without_an_accepted_single_the_baseline_pairs_alone_are_refit():
    sel = Pairs(REFITS, [("inertia", "valve"), ("inertia", "gas")], BESIDE)
    out, _ = step_of(sel, None)
    assert sel.screened_at == [] and out[0] == ["inertia", "valve"]
