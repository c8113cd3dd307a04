"""The practical threshold, Vuong's test and a declared range's edge (`hiscli.diagnosis.outcomes`).

References: the χ² distribution's quantiles (scipy, a second implementation), Vuong's statistic's expected
value for two models a constant d apart on n points of unit noise (d√n/2), and the truth of a synthetic
campaign (the virtual rig, a config value set on the edge of its declared range)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from hiscli.diagnosis.outcomes import GAP_ALPHA, GAP_RED_CHI2, closes, gap_threshold, told_apart


@pytest.mark.parametrize("n", [20, 50, 100, 444, 2000])
def test_the_threshold_is_the_practical_size_or_the_noise_quantile(n):
    expect = max(GAP_RED_CHI2, stats.chi2.isf(GAP_ALPHA, n) / n)
    assert gap_threshold(n) == pytest.approx(expect, rel=1e-9)
    assert closes(expect * n * (1 - 1e-9), n) and not closes(expect * n * (1 + 1e-9), n)


def test_the_noise_alone_rarely_passes_the_threshold():
    """Pure noise on n held-out points: a gap (χ²/n > G(n)) in at most α_G of the draws, at any n."""
    rng = np.random.default_rng(7)
    for n in (30, 444):
        red = (rng.standard_normal((20000, n)) ** 2).mean(axis=1)
        assert np.mean(red > gap_threshold(n)) <= GAP_ALPHA * 1.5


def test_vuong_tells_apart_what_the_noise_cannot_hide():
    """Two models a constant d apart on n points of unit noise: V ≈ d√n/2.  d = 0.5 on 444 points gives
    V ≈ 5.3 (told apart in nearly every draw); d = 0.05 gives 0.53 (told apart in ≈ 8 %, the one-sided 1 %
    test at a mean of 0.53: P(N(0.53, 1) > 2.33) = 3.6 %, plus the variance of s_ℓ)."""
    rng = np.random.default_rng(3)
    n, hits = 444, {0.5: 0, 0.05: 0}
    for _ in range(400):
        e = rng.standard_normal(n)
        for d in hits:
            hits[d] += told_apart(e, e + d)
    assert hits[0.5] >= 396 and hits[0.05] <= 32
    e = rng.standard_normal(n)
    assert not told_apart(e, e) and not told_apart(e + 0.5, e)  # the rival better: nothing to prefer


@pytest.mark.slow
def test_a_value_on_the_edge_of_its_declared_range_is_named_so(tmp_path):
    """The left suspension spring 12 % stiff, beyond the declared ±10 %: the fit stops on the edge and is
    named (not rejected as pinned at a bound), its value the edge, and the words say it may be further off."""
    from recal_helpers import CONFIG, diagnose, make_campaign

    from hiscli.config import load_config

    k0 = load_config(CONFIG).mechanics.suspension_stiffness.left
    paths = make_campaign(tmp_path / "rec", [f"mechanics.suspension_stiffness.left={1.12 * k0} N/m"], 2)
    s = diagnose(paths, tmp_path / "diag")
    key = "recalibrate:mechanics.suspension_stiffness.left"
    assert s["named_keys"][:1] == [key], (s["outcome"], s["named_keys"])  # first; the rest is beyond the edge
    eff = s["effects"][key]
    assert eff["value"] == pytest.approx(1.1 * k0, rel=1e-6)
    assert "edge of its declared range" in eff["statement"]
