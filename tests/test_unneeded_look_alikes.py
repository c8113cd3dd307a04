"""Look-alikes beside names that already close the held-out gap (`Selector._forward`, `_unneeded`): they
close nothing, so neither is named and the outcome is not `ambiguous`; where the gap is still open, the same
tie is `ambiguous`.  The control flow on a scripted stand-in (no model): screens, refits and ties are given.

The end-to-end case was a fluid compliance with a roll inertia 4 % off (seed 1, 0.5 Hz steps): after the
pair, a gas index and a circuit's gas volume tied beside names at the threshold.  With the gas springs' mean
volume modelled the case goes another way, so the rule is tested here."""

from __future__ import annotations

from types import SimpleNamespace

from hiscli.diagnosis.outcomes import gap_threshold
from hiscli.diagnosis.selection import CandidateScore, ModelState, Selector, _Forward

KV, N = 2.7e9, 444
CLOSED, OPEN = 1.1 * N, 2.0 * N  # held-out χ² of the names so far: within G(444) = 1.3, and above it


def score(name: str, chi2_test: float) -> CandidateScore:
    return CandidateScore(name=name, params={}, k_v=KV, chi2_train=chi2_test, chi2_test=chi2_test,
                          epsilon_test=1e-6, lm=1.0, lrt=1.0, p_value=0.0, delta_aicc=-20.0, at_bound=[],
                          stderr={}, accepted=True)


class Scripted(Selector):
    """Every candidate screened and refit to `refits[name]`; `pair` is what the pair step returns and
    `tie` what the singles' look-alike test says."""

    def __init__(self, refits: dict[str, float], pair=None, tie=None):
        self.refits, self.pair, self.tie, self.n_test = refits, pair, tie, N
        self.library = {n: SimpleNamespace(name=n) for n in ("fluid", *refits)}
        self.progress = lambda msg: None

    def base_jacobian(self, state):
        return None, None

    def _map(self, method, arglist):
        if method == "safe_score":
            return [(1.0, {}, "", ((), None, None)) for _ in arglist]
        return [(score(a[1], self.refits[a[1]]), ModelState(KV, {**a[0].effects, a[1]: {}})) for a in arglist]

    def pair_step(self, *args):
        return self.pair

    def _look_alikes(self, ok, step):
        return self.tie

    def above_noise(self, chi_te):
        return True


def forward(sel: Scripted, chi_te: float) -> _Forward:
    fw = _Forward(ModelState(KV, {"fluid": {}}), ["fluid"], [], [], chi_te, chi_te, {})
    sel._forward(fw, True)
    return fw


def test_single_look_alikes_beside_names_that_close_the_gap_are_unneeded():
    assert CLOSED / N <= gap_threshold(N) < OPEN / N
    tie = {"step": 2, "ambiguous": ["gas", "volume"]}
    fw = forward(Scripted({"gas": 0.95 * N, "volume": 0.96 * N}, tie=tie), CLOSED)
    assert fw.named == ["fluid"] and fw.ambiguous == []
    assert fw.steps[-1]["unneeded"] == ["gas", "volume"] and "beside" not in fw.steps[-1]
    fw = forward(Scripted({"gas": 0.95 * N, "volume": 0.96 * N}, tie=tie), OPEN)  # the gap still open
    assert fw.named == ["fluid"] and fw.ambiguous == ["gas", "volume"] and fw.steps[-1] is tie


def test_a_pairs_look_alike_partners_beside_names_that_close_the_gap_are_unneeded():
    pair = (["gas", "mount"], score("gas+mount", 0.9 * N), ModelState(KV), {"ambiguous": ["mount", "gain"]})
    fw = forward(Scripted({"gas": 0.95 * N}, pair=pair), CLOSED)
    assert fw.named == ["fluid"] and fw.ambiguous == []
    assert fw.steps[-1]["unneeded"] == ["mount", "gain"] and fw.steps[-1]["beside"] == ["gas", "mount"]
