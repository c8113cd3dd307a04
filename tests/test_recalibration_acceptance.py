"""Acceptance 4 of issue 24: a wrong config value, simulated by the virtual rig (`--set` on the truth config)
and diagnosed with the nominal rig of record, is named `recalibrate:<key>` with its value.

Reference: the truth of each synthetic campaign (tests/recal_helpers.py).  One campaign per key family of
the rig of record's `uncertain:` block (~2 CPU-s simulated, ~3 CPU-s diagnosed each; the sweeps' steps 1 Hz
apart, `recal_helpers.F_STEP`, but the right spring's campaign at rig_data's 0.25 Hz).

At rig_data's 0.25 Hz steps the value is recovered to 0.02-0.16 % of the truth (at 1 Hz 0.02-0.1 %).  Its
standard error from the noise alone is smaller still: 5e-4 of the value and less (4-7 of them off; the
suspension stiffness 2.4; at 1 Hz 1.8-2.6 of them off).  That one is honest about
the noise (the harmonic fit's σ of |T| is within 1 % of the spread over rig seeds; over 9 seeds of the roll
inertia's campaign the value scatters by 0.86 of it), but the point is biased: the linear frequency-domain
model and the nonlinear rig differ by the gas law's second-order response that its first-harmonic
describing function leaves out, in the shape of what the describing functions change, and the value
absorbs it without a trace in the residuals.  summary.json's `stderr` holds that error too
(`hiscli.diagnosis.model_error`: `total` = sqrt(noise² + model²)), and the value is within 3 of those.
One circuit's gas -30 % stays `partial` (the model's describing functions miss what unequal circuits do):
its value is 12 of them off, a strict xfail.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from recal_helpers import CASES, F_STEP, F_STEP_KEPT, OFFSET_TRUE, diagnose, make_campaign

pytestmark = pytest.mark.slow
FAMILIES = [*CASES, "offset"]
# one circuit's gas -30 % was a strict xfail (`partial`, the value biased) until the gas springs' mean volume
# was modelled (`vehicle_effects.mean_gas_volumes`): the model's describing functions had missed 2 % (∝
# amplitude², at 4.5 Hz, ±2.6 mm) of what unequal circuits do on the rig


@pytest.fixture(scope="module")
def campaigns(tmp_path_factory):
    done = {}

    def get(family: str):
        if family not in done:
            base = tmp_path_factory.mktemp(family)
            if family == "offset":
                paths = make_campaign(base / "rec", [], 1, offset=OFFSET_TRUE)
                name, truth = "sensor_offset_error", OFFSET_TRUE
            else:
                sets, key, truth = CASES[family]
                paths = make_campaign(base / "rec", sets, 1, f_step=F_STEP_KEPT.get(family, F_STEP))
                name = f"recalibrate:{key}"
            work = []
            s = diagnose(paths, base / "diag", work)
            done[family] = (s, name, truth, base / "diag", work[0])
        return done[family]

    return get


def _fitted(s: dict, name: str) -> tuple[float, float]:
    """The named value and its whole standard error (noise and the model's own error, summary's `stderr`)."""
    c = [c for c in s["candidates"] if c["key"] == name and c["accepted"]][-1]
    (p, v), = c["fit_params"].items()
    se = s["stderr"][f"{name}.{p}"]
    assert se["model"] > se["noise"] > 0 and se["total"] == pytest.approx(float(np.hypot(se["noise"],
                                                                                       se["model"])))
    return v, se["total"]


@pytest.mark.parametrize("family", FAMILIES)
def test_a_wrong_value_is_named_by_its_key_and_recovered(campaigns, family):
    s, name, truth, out, _ = campaigns(family)
    assert s["outcome"] == "named" and s["named_effects"] == [name], s["named_effects"]
    v, _ = _fitted(s, name)
    assert abs(v / truth - 1) < 2e-3  # recovered to 0.2 %
    if name.startswith("recalibrate:"):
        fx = s["effects"][name]
        assert fx["value"] == pytest.approx(v) and fx["key"] == name.split(":", 1)[1]
        assert fx["ratio"] is None or fx["ratio"] == pytest.approx(v / fx["config_value"])
        assert fx["statement"].startswith("the config's ")
        assert fx["statement"] in (out / "report.md").read_text()
        from hiscli.config import load_config

        back = load_config(out / "config_out.yaml")  # carries the recalibrated value
        from hiscli.config.uncertain import config_value

        assert config_value(back.model_dump(), fx["key"].split(".")) == pytest.approx(v, rel=1e-5)


@pytest.mark.parametrize("family", FAMILIES)
def test_the_value_is_within_three_standard_errors(campaigns, family):
    s, name, truth, _, _ = campaigns(family)
    v, se = _fitted(s, name)
    assert abs(v - truth) <= 3 * se, (v, truth, se)


def test_the_model_errors_step_is_what_a_refit_moves(campaigns):
    """A second method for `hiscli.diagnosis.model_error`: the standard error from the model is Z·|δ|, δ
    the linear step that a model error of the describing functions' shape (z = 1: κ ΔT_DF) moves the fit
    by; the same error added to the measured |T| and the model refitted (bounded nonlinear least squares)
    must move the values by δ (the roll inertia's campaign)."""
    from recal_helpers import CONFIG

    from hiscli.config import load_config
    from hiscli.diagnosis.data import DF_FLOOR
    from hiscli.diagnosis.model_error import MODEL_ERROR_Z, model_error_stderr
    from hiscli.diagnosis.selection import Selector

    _, name, _, _, d = campaigns("roll_inertia")  # the `his diagnose` run's Diagnosis
    cfg = load_config(CONFIG)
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
