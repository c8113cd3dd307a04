"""hiscli.distributions against scipy.stats (the second method), and the ζ trend's slope and p-value against
scipy.stats.linregress; `his` starts without importing scipy.stats."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy import stats

from hiscli import distributions as d
from hiscli.diagnosis.diagnostics import linear_trend


@pytest.mark.parametrize("k", [1, 3, 24, 400])
def test_chi2_tails_match_scipy_stats(k):
    x = np.array([0.01, 0.5, 1.0, 3.0, 10.0, 80.0, 500.0])
    assert d.chi2_sf(x, k) == pytest.approx(stats.chi2.sf(x, k), rel=1e-12, abs=1e-300)
    for p in (1e-5, 0.05, 0.5, 0.95):
        assert d.chi2_isf(p, k) == pytest.approx(stats.chi2.isf(p, k), rel=1e-12)


@pytest.mark.parametrize(("d1", "d2"), [(2, 5), (10, 300), (40, 41)])
def test_f_and_t_and_normal_quantiles_match_scipy_stats(d1, d2):
    for p in (0.005, 0.025, 0.5, 0.975):
        assert d.f_isf(p, d1, d2) == pytest.approx(stats.f.isf(p, d1, d2), rel=1e-10)
        assert d.t_ppf(p, d2) == pytest.approx(stats.t.ppf(p, d2), rel=1e-12)
        assert d.norm_ppf(p) == pytest.approx(stats.norm.ppf(p), rel=1e-12)
    assert d.t_sf(2.0, d1) == pytest.approx(stats.t.sf(2.0, d1), rel=1e-12)
    assert d.norm_ppf(0.975) == pytest.approx(1.959963984540054, rel=1e-14)  # the familiar 1.96


def test_linear_trend_is_linregress():
    rng = np.random.default_rng(7)
    x = np.log(rng.uniform(1e-3, 1e-2, 12))
    for slope in (0.0, 0.004, -0.02):
        y = 0.1 + slope * x + rng.normal(0, 0.003, x.size)
        ref = stats.linregress(x, y)
        b, p = linear_trend(x, y)
        assert b == pytest.approx(ref.slope, rel=1e-10)
        assert p == pytest.approx(ref.pvalue, rel=1e-8)
    assert linear_trend(x, 0.1 + 0.01 * x) == pytest.approx((0.01, 0.0), abs=1e-12)  # exact: p = 0


def test_the_commands_start_without_scipy_stats():
    code = ("import sys, hiscli.cli.fit_free, hiscli.cli.fit_forced, hiscli.cli.diagnose, "
            "hiscli.cli.predict; print('scipy.stats' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
