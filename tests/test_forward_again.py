"""The forward search runs once more when the backward check removes a name and the held-out gap stays
open, above the practical threshold (`Selector.run`, `AGAIN`).  On the virtual rig, both circuits 25 % short
of gas with a 1 N friction (3 decays, 6 sweeps at 0.5 Hz steps) came out as the two volumes and a sensor
gain as a pair's member; the gain did not matter and was removed, and the friction, which the three slots
had no room for, stayed out (`partial`, held-out χ²/n 2.7).  Searched again beside the volumes without
the gain, the friction is named (0.81 N) and the gap closes.

Here the selector's control flow on a scripted stand-in (no model): each named set has its held-out χ²,
the forward search adds what its script says, the backward check removes the gain."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
from scipy.stats import chi2 as chi2_dist

from hiscli.diagnosis import selection
from hiscli.diagnosis.outcomes import gap_threshold
from hiscli.diagnosis.selection import AGAIN, ModelState, Selector

KV, N = 3.0e9, 444
NOISE = float(N)  # a held-out χ² at the noise


class Scripted(Selector):
    """`script`: the names each forward search adds, in turn; `held_out`: frozenset(named) -> χ²."""

    def __init__(self, script: list[list[str]], held_out: dict, removes: str = "gain"):
        self.test, self.n_test, self.n_train, self.cfg = "test", N, 2 * N, None
        self.script, self.held_out, self.removes, self.calls = list(script), held_out, removes, []
        self.library = {n: SimpleNamespace(name=n, params=[]) for s in script for n in s}
        self.ev = SimpleNamespace(noise_epsilon=lambda which: None)
        self.progress = lambda msg: None

    def _config_kv(self):
        return KV

    def fit(self, base, names, max_nfev=40):
        return base, SimpleNamespace(chi2=float(N), stderr=[1.0], names=["k_v_cyl"])

    def chi2(self, state, which):
        return self.held_out[frozenset(state.effects)] if which == "test" else float(2 * N)

    def gap_chi2(self, state):
        return self.chi2(state, "test")

    def epsilon(self, state, which="test"):
        return 1e-6

    def _forward(self, fw, more, skip=()):
        self.calls.append((list(fw.named), list(skip), more))
        if not more or not self.script:
            return
        fw.named += [n for n in self.script.pop(0) if n not in skip]
        fw.state = ModelState(KV, {n: {} for n in fw.named})
        fw.chi_te = self.chi2(fw.state, "test")

    def _final_shapes(self, state, named, steps, se):
        return state, se

    def _judged(self, state, named, steps, se, fixed, aside):
        kept = [n for n in named if n != self.removes]
        return ModelState(KV, {n: {} for n in kept}), kept, se, {n: 2.0 for n in kept}


@pytest.fixture(autouse=True)
def _no_model_error(monkeypatch):
    monkeypatch.setattr(selection, "model_error_stderr", lambda sel, state: {})


def chi2_at(p: float) -> float:
    """A held-out χ² whose noise probability is p (n = 444 degrees of freedom)."""
    return float(chi2_dist.isf(p, N))


def test_a_name_removed_with_the_gap_open_gives_the_search_a_second_go_without_it():
    held_out = {frozenset(): 100 * NOISE, frozenset({"volumes", "gain"}): 1.5 * NOISE,
                frozenset({"volumes"}): 2.7 * NOISE, frozenset({"volumes", "friction"}): NOISE}
    sel = Scripted([["volumes", "gain"], ["gain", "friction"]], held_out)
    res = sel.run()
    assert sel.calls[1][:2] == (["volumes"], ["gain"])  # beside the names kept, the gain not tried
    assert res.named == ("volumes", "friction") and res.outcome == "named"
    assert {"step": "again", "beside": ["volumes"], "without": ["gain"]} in res.steps


@pytest.mark.parametrize("p", [0.5, 1e-4])
def test_no_second_go_when_the_gap_is_closed_after_the_removal(p):
    """At a noise probability of 0.5, or of 1e-4 (above the noise, as the first search goes on, but
    within the practical threshold: χ²/n 1.17 against 1.3), there is no gap left to search for."""
    held_out = {frozenset(): 100 * NOISE, frozenset({"volumes", "gain"}): NOISE,
                frozenset({"volumes"}): chi2_at(p)}
    assert chi2_at(p) / N <= gap_threshold(N)
    sel = Scripted([["volumes", "gain"], ["friction"]], held_out)
    res = sel.run()
    assert len(sel.calls) == 1 and res.named == ("volumes",) and res.outcome == "named"


def test_the_search_goes_again_at_most_once():
    held_out = {frozenset(): 100 * NOISE, frozenset({"a", "gain"}): 3 * NOISE, frozenset({"a"}): 4 * NOISE}
    sel = Scripted([["a", "gain"], ["gain"], ["gain"]], held_out)
    res = sel.run()
    assert AGAIN == 1 and len(sel.calls) == 1 + AGAIN
    assert res.named == ("a",) and res.outcome == "partial"
