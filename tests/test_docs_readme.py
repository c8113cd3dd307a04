"""The README's blocks run (exit 0, printed lines as shown) in order, the Quick start first, in a fresh
folder beside a results/ tree like `make all`'s, which stays untouched.  Apart from tests/test_docs.py
(the walkthrough) so that the two longest runs of the suite go to different workers."""

from __future__ import annotations

import pytest
from test_docs import ROOT, assert_untouched, make_all_results, readme_blocks, run_doc, workspace


@pytest.mark.slow
def test_readme_runs_beside_make_all_results(tmp_path):
    cwd = workspace(tmp_path)
    made = make_all_results(cwd)
    run_doc(ROOT / "README.md", cwd, found=readme_blocks())
    assert_untouched(cwd, made)
