"""The discrepancy workflow (`his diagnose`): where model and data disagree, which effect is missing.

- `data.py`: the campaign's recordings, the fit and held-out split, the noise weights;
- `diagnostics.py`: model-free diagnostics (residual map, peaks, homogeneity);
- `effects.py`, `instruments.py`, `recalibration.py`: the candidate library (effects' candidates, the
  measurement chain, the config's declared uncertain values as `recalibrate:<key>`);
- `selection.py`: the quasi-likelihood selector (`Selector` → a frozen `SelectionResult`), with
  `scores.py` (the state on the path, a candidate's score, the result, the criteria), `screening.py` (the
  score tests) and `judge.py` (a candidate's refit and tests, the drop-one refit);
- `shapes.py`: law-shape parameters freed one at a time where the held-out data ask;
- `outcomes.py`: the honest-outcome rules (physical limits, the drop test, the null, plausible ranges);
- `workflow.py`: `run_diagnosis`, the outcome and the remainder;
- `unseen.py`: free decays of mass configs no held-out sweep holds, off the model: reported, never named;
- `results.py`: `DiagnosisResult`, `his diagnose`'s typed result, and the diagnosis in words from it (for
  the CLI, report.md and the HTML: `report/` reads results alone).
"""
