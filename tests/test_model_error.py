"""The model's own error in a named value's standard error (`hiscli.diagnosis.model_error`).

Reference: a second method.  The standard error from the model is Z·|δ|, δ the linear step that a model
error of the describing functions' shape (z = 1: κ ΔT_DF) moves the fit by; the same error added to the
measured |T| and the model refitted (bounded nonlinear least squares) must move the values by δ.  Synthetic
data: the virtual rig, the roll inertia of mass config 4 set 6 % off the config's (tests/recal_helpers.py).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

pytestmark = pytest.mark.slow


def test_the_model_errors_step_is_what_a_refit_moves(tmp_path):
    from recal_helpers import CASES, CONFIG, make_campaign

    from hiscli.config import load_config
    from hiscli.diagnosis.data import DF_FLOOR
    from hiscli.diagnosis.model_error import MODEL_ERROR_Z, model_error_stderr
    from hiscli.diagnosis.selection import Selector
    from hiscli.diagnosis.workflow import run_diagnosis

    sets, key, _ = CASES["roll_inertia"]
    cfg = load_config(CONFIG)
    d = run_diagnosis(cfg, make_campaign(tmp_path, sets, 3), jobs=1)
    name = f"recalibrate:{key}"
    assert d.named == [name]
    state = d.selection.state

    def refit(data):
        sel = Selector(cfg, data, list(d.library.values()), jobs=1)
        new, rep = sel.fit(state, list(state.effects), max_nfev=60)
        return sel, {"k_v_cyl": new.k_v, f"{name}.value": new.effects[name]["value"]}

    sel, before = refit(d.data)
    se = model_error_stderr(sel, state)
    shifted = [replace(f, magnitude=f.magnitude + (DF_FLOOR * d.data.describing[i][:, :3]
                                                    if d.data.split[i] == "train" else 0.0))
               for i, f in enumerate(d.data.frf)]
    _, after = refit(replace(d.data, frf=shifted))
    for k in before:
        moved = after[k] - before[k]
        assert abs(moved) == pytest.approx(se[k] / MODEL_ERROR_Z, rel=0.1), (k, moved, se[k])
    assert se[f"{name}.value"] > 2 * dict(d.selection.stderr)[f"{name}.value"]  # it matters here
    assert np.isfinite(list(se.values())).all()
