r"""The first-harmonic model's own error in the standard errors of what a diagnosis names.

The noise gives each fitted value a standard error, but the model has an error of its own: its describing
functions (the gas law's first harmonic) miss part of what the nonlinear rig does, and a value fitted to
many points absorbs that error without a trace in the residuals.  Its shape is what the describing
functions change, ΔT_DF ≈ |T(A)| − |T(A → 0)| (`data.describing_change`), and its size a fraction of it:
on the noise-free rig 0.1–5 % (`data.DF_FLOOR` = 2 % is the floor's share; 2–9 % before the gas springs'
mean volume was modelled).  So the model error is taken as

    e = z · κ ΔT_DF / σ    (`DiagnosisData.describing_error`: κ = DF_FLOOR for |T|, PRESSURE_DF_FLOOR for
                            the pressures),

one z for the whole campaign, z ~ N(0, Z²) with Z = `MODEL_ERROR_Z`.  A linear step of the fit moves the
parameters by δ = (JᵀJ)⁻¹Jᵀe, J the noise-weighted training Jacobian at the final model, so each value's
standard error from the model is Z·|δ₁| (δ₁ for z = 1), and its whole one sqrt(se_noise² + se_model²).

Measured before the mean volume was modelled (synthetic campaigns, tests/recal_helpers.py, one wrong config
value each): the values of the roll inertia, sprung mass, tyre stiffness and suspension damping sat 4–7
noise standard errors off their truths, all in the direction that z = 1.3–2.9 explained (κ ΔT_DF with κ of
4–9 %, as on the noise-free rig then); Z = 2 covered them within 1.5 standard errors.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from hiscli.diagnosis.scores import ModelState
    from hiscli.diagnosis.selection import Selector

MODEL_ERROR_Z = 2.0  # the standard deviation of z, in units of the floor's share κ
STEP = 1e-4  # of a parameter's scale: the finite-difference step of the Jacobian


def model_error_shape(sel: Selector) -> np.ndarray:
    """e for z = 1 on the training residuals, in their order (per sweep (n, 3 + k) raveled, then the
    modal targets, on which the model error is not taken)."""
    d = sel.data
    out = [(d.describing_error(i) / d.output_sigma(i)).ravel() for i in d.indices("train")]
    return np.concatenate(out) if out else np.zeros(0)


def model_error_stderr(sel: Selector, state: ModelState) -> dict[str, float]:
    """Z·|δ| per fitted parameter of `state` ("k_v_cyl", "<key>.<param>"), δ = (JᵀJ)⁻¹Jᵀe at z = 1."""
    names = list(state.effects)
    params = sel._params(state, names)
    x0 = {p.name: p.value for p in params}

    def res(vals):
        return sel.residuals(sel._state(vals, names, state), "train")

    r0 = res(x0)
    cols = []
    for p in params:
        h = STEP * p.scale
        cols.append((res({**x0, p.name: p.value + h}) - r0) / h)
    e = model_error_shape(sel)
    e = np.concatenate([e, np.zeros(r0.size - e.size)])
    delta = np.linalg.lstsq(np.column_stack(cols), e, rcond=None)[0]
    return {p.name: float(MODEL_ERROR_Z * abs(v)) for p, v in zip(params, delta, strict=True)}
