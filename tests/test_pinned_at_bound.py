"""When a fitted value is pinned at a bound (`outcomes.pinned_at_bound`): at it, or within its standard error
of it, unless that bound is the parameter's null, a physical limit of its law, or a declared range's edge.  A
regularised friction of 0.8 N beside a roll inertia 8 % off (virtual rig, seed 2) was named as a valve whose
knee sat at 1.003e-5 ± 2.0e-6 m³/s: 0.015 standard errors above the 1e-5 below which a valve is a friction
in disguise (`valve_nonlinearity.KNEE_MIN`), yet not at it by the fit's tolerance."""

from __future__ import annotations

from dataclasses import replace

import pytest

from hiscli.diagnosis.outcomes import pinned_at_bound as _pinned
from hiscli.effects import valve_nonlinearity


@pytest.fixture(scope="module")
def valve(cfg):
    return {p.name: p for p in valve_nonlinearity.candidate(cfg).params}


def test_a_knee_within_its_standard_error_of_its_minimum_is_pinned(valve):
    knee = valve["knee_flow"]
    assert knee.lower == valve_nonlinearity.KNEE_MIN
    assert _pinned(knee, 1.003e-5, 2.0e-6)
    assert not _pinned(knee, 1.003e-5, 1.0e-8)  # well determined, 3 se inside
    assert _pinned(knee, 1.0e-5, 1.0e-8)


def test_a_null_a_physical_limit_and_a_declared_edge_are_never_pins(valve):
    slope, asym = valve["slope_ratio"], valve["asymmetry"]
    assert slope.upper == slope.null and not _pinned(slope, 0.999, 0.01)  # the null: no valve
    assert _pinned(slope, 0.06, 0.02)  # 0.05 is the search box's edge, not a law's
    assert asym.limit_at(asym.upper) and not _pinned(asym, 0.95, 0.1)  # one way only
    assert not _pinned(replace(slope, declared=True), 0.06, 0.02)
