"""The pair step is for two effects each mimicked alone by a third: the best single is then a look-alike of
their sum, outside the best pair.  When the best single is itself a member of the best pair, no look-alike
of the sum is at work, and the pair's partner was ranked by a joint LM linearised at the baseline, far from
the single's fit.  The single is then named alone and the next step screens every candidate beside it
(`Selector.pair_step`, a step `pair_declined`).  An outside campaign (virtual rig, 3 decays and 6 sweeps at
0.5 Hz steps) is the case: mass config 4's roll inertia 8 % off with a regularised friction of 0.8 N came
out as the roll inertia and a valve whose knee sat below the flows (a friction in disguise), `partial`;
searched beside the roll inertia, the friction was named, at 0.795 N.

Here the control flow on a scripted stand-in (no model): the pairs' refits are given."""

from __future__ import annotations

from hiscli.diagnosis.selection import CandidateScore, ModelState, Selector

KV, N = 3.0e9, 444


def score(name: str, chi2_test: float) -> CandidateScore:
    return CandidateScore(name=name, params={}, k_v=KV, chi2_train=chi2_test, chi2_test=chi2_test,
                          epsilon_test=1e-6, lm=1.0, lrt=1.0, p_value=0.0, delta_aicc=-20.0, at_bound=[],
                          stderr={}, accepted=True)


class Pairs(Selector):
    """`refits`: the pair (a, b) -> its held-out χ² (every pair accepted); no look-alike pairs."""

    def __init__(self, refits: dict[tuple[str, str], float]):
        self.refits, self.n_test = refits, N
        self.progress = lambda msg: None

    def pair_screen(self, names, scores, base):
        return [(a, b, 1.0, {}) for a, b in self.refits]

    def _map(self, method, arglist):
        return [(score("+".join(names), self.refits[names]), ModelState(KV, {n: {} for n in names}))
                for _, names, *_ in arglist]

    def _pair_look_alike(self, ok, state, step):
        return None


def step_of(sel: Pairs, best: CandidateScore) -> tuple[object, list]:
    steps: list = []
    names = sorted({n for pair in sel.refits for n in pair})
    scores = {n: (1.0, {}, "", ((), None, None)) for n in names}
    out = sel.pair_step(ModelState(KV), names, scores, (None, None), (3.0 * N, 40.0 * N, 1), best, steps)
    return out, steps


def test_a_best_single_inside_the_best_pair_is_named_alone():
    sel = Pairs({("inertia", "valve"): 1.6 * N, ("inertia", "gas"): 2.8 * N, ("gas", "valve"): 30.0 * N})
    out, steps = step_of(sel, score("inertia", 3.9 * N))
    assert out is None  # the forward search names the single, then screens beside it
    (declined,) = [st for st in steps if "pair_declined" in st]
    assert declined["pair_declined"] == ["inertia", "valve"] and "inertia" in declined["why"]


def test_a_best_single_outside_the_best_pair_leaves_the_pair_named():
    sel = Pairs({("spring", "valve"): 1.1 * N, ("gain", "valve"): 2.8 * N})
    out, steps = step_of(sel, score("gas", 3.9 * N))  # a look-alike of the pair's sum
    assert out is not None and out[0] == ["spring", "valve"]
    assert not [st for st in steps if "pair_declined" in st]


def test_without_an_accepted_single_the_best_pair_is_named():
    sel = Pairs({("inertia", "valve"): 1.6 * N, ("inertia", "gas"): 2.8 * N})
    out, _ = step_of(sel, None)
    assert out is not None and out[0] == ["inertia", "valve"]
    assert out[2].effects.keys() == {"inertia", "valve"}  # the pair's state goes on
