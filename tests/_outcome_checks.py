"""The rules of specs/effects.md ("Outcomes of a diagnosis") checked on a `his diagnose` summary."""

from __future__ import annotations

import pytest

FOUND_APART = ("phase", "polarity check")  # names found before or after the selection, not by |T|


def assert_honest(s: dict) -> None:
    """`ambiguous` only among candidates that each close the held-out gap; every name the selection made
    passes the drop test (without it the held-out reduced χ² is above the threshold); a lone name's drop is
    the baseline (its held-out reduced χ² computed before any candidate)."""
    thr, n = s["gap_threshold_reduced_chi2"], s["n_test"]
    if s["outcome"] == "ambiguous":
        for key in s["ambiguous"]:
            red = [c["chi2_test"] / n for c in s["candidates"] if c["key"] == key and c["accepted"]]
            assert red and min(red) <= thr, (key, red, s["steps"])
    if s["outcome"] == "named":
        assert s["reduced_chi2_test_after"] <= thr
    apart = {st["added"] for st in s["steps"] if st.get("from") in FOUND_APART}
    judged = [k for k in s["named_keys"] if k not in apart]
    assert sorted(s["drop_test"]) == sorted(judged), (s["drop_test"], judged)
    for k in judged:
        assert s["drop_test"][k] > thr, (k, s["drop_test"])
    if len(s["named_keys"]) == 1 and judged:
        assert s["drop_test"][judged[0]] == pytest.approx(s["reduced_chi2_test_before"], rel=1e-9)
