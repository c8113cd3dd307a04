"""The unit the decay fit judges pole gains in, under noise that grows with the signal (proportional).

The fit weights channels by the pre-trigger σ.  Where the noise grows with the signal, the window's noise
is several times larger, and in those units noise lines passed the gain tests as poles (then pruned
again: the same fit, at twice the cost).  References: the variance the noise was drawn with, and the fit
with the old unit (`noise_excess = inf`: always the pre-trigger σ), which must come out the same.
"""

from __future__ import annotations

import collections
from types import SimpleNamespace

import numpy as np
import pytest
from test_coverage import FS, decay_event

from hiscli.analysis.decay import NOISE_EXCESS, DecayFitParams, fit_event, varpro

N = 751
T = np.arange(N) / FS
DECAY = 50.0 * np.exp(-3.2 * T) * np.cos(7.8 * T)  # a bounce-like decay, 50× the noise


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_window_noise_is_the_variance_the_noise_was_drawn_with(seed):
    e = np.random.default_rng(seed).standard_normal((N, 2))
    assert varpro._window_noise(DECAY[:, None] + e) == pytest.approx(1.0, abs=0.2)  # white, σ = 1
    sig = 1.0 + 10.0 * np.exp(-3.0 * T)  # 11× the pre-trigger σ at the start, 1× late
    v = varpro._window_noise(DECAY[:, None] + sig[:, None] * e)
    assert v == pytest.approx(np.mean(sig**2), rel=0.5) and v > 2 * NOISE_EXCESS


def test_noise_unit_is_the_tighter_bound_above_the_excess():
    fit = SimpleNamespace(resid_ms=np.array([8.0, 10.0]))
    assert varpro._noise_unit(5.0, fit, 2.0) == 5.0  # second differences tighter than the residual
    assert varpro._noise_unit(50.0, fit, 2.0) == 9.0  # the residual tighter (a near noise-free decay)
    assert varpro._noise_unit(50.0, SimpleNamespace(resid_ms=np.array([0.5, 0.7])), 2.0) == 1.0
    assert varpro._noise_unit(1.2, fit, 2.0) == 1.0  # white noise of one level: the pre-trigger σ
    assert varpro._noise_unit(5.0, None, 2.0) == 1.0


def test_proportional_noise_same_fit_with_half_the_nonlinear_fits(monkeypatch):
    calls = collections.Counter()
    nls = varpro._nls

    def counted(*a):
        calls[unit] += 1
        return nls(*a)

    monkeypatch.setattr(varpro, "_nls", counted)
    rng = np.random.default_rng(np.random.SeedSequence([14, 1]))
    for _ in range(4):
        acc = decay_event(rng, "proportional")
        unit = "window"
        new = fit_event(acc, FS, ["sprung_left", "sprung_right"], 0.5)
        unit = "pre-trigger"
        old = fit_event(acc, FS, ["sprung_left", "sprung_right"], 0.5,
                        params=DecayFitParams(noise_excess=np.inf))
        assert new.window == old.window and len(new.poles) == len(old.poles) == 2
        for m, got in new.modes.items():
            for q, x in got.items():
                assert x == pytest.approx(old.modes[m][q], rel=1e-9), (m, q)
    assert calls["window"] <= 0.7 * calls["pre-trigger"], calls
