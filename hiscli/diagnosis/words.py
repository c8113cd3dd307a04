"""A diagnosis in words, said once: the outcome, each named effect (or recalibration) with its values and its
law, where a remaining gap sits and the next experiment, from the typed result (`results.DiagnosisResult`).
The CLI's printout, report.md (`workflow.Diagnosis.to_markdown`) and the HTML report (`report.findings`)
all say it with these; each formats numbers its own way (`values`: plain `k = v` here, with units in HTML).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from hiscli.diagnosis.scores import is_instrument
from hiscli.diagnosis.shapes import shape_words

if TYPE_CHECKING:
    from hiscli.diagnosis.results import DiagnosisResult

OUTCOME_WORDS = {"named": "named", "partial": "partly explained", "ambiguous": "ambiguous",
                 "unexplained": "unexplained", "none": "nothing missing"}
DASH = "–"
NO_REMAINDER = "no block of the residual map stays above the threshold"


def values_text(params: dict) -> str:
    """`k = v, …` (floats to 4 digits; a string, e.g. an instrument's channel, as it is)."""
    return ", ".join(f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {v}" for k, v in params.items())


def effect_note(c, values: dict[str, float], held: list[str]) -> str:
    """What a named candidate's values do not say: that it is the measurement chain, the parameters held at
    a physical limit (its simpler law) and how its law's shape came out (`shapes.shape_words`).  Made where
    the candidate is at hand (`DiagnosisResult.from_diagnosis`) and kept in the result's `effect_notes`."""
    parts = ["measurement chain, not rig physics"] if is_instrument(c) else []
    if held:
        parts.append(f"the simpler law: {', '.join(sorted(held))} at its physical limit")
    shape = shape_words(c, values)
    return "; ".join([*parts, shape] if shape else parts)


def effect_text(s: DiagnosisResult, name: str, values: Callable[[dict], str] = values_text) -> str:
    """A named effect in words: a recalibration's statement, else its values and its note."""
    statement = s.statement(name)
    if statement:
        return statement
    note = (s.effect_notes or {}).get(name, "")
    return values(s.effects.get(name, {})) + (f"; {note}" if note else "")


def outcome_sentence(s: DiagnosisResult, named: str | None = None) -> str:
    """The decision in one sentence; `named`: the named effects as the caller words them (their names)."""
    named = ", ".join(s.effects) if named is None else named
    return {"named": f"Named {named}.", "partial": f"Named {named}, but a gap remains.",
            "ambiguous": f"Ambiguous between {' and '.join(s.ambiguous or []) or DASH}.",
            "unexplained": "A gap remains that no candidate effect closes.",
            "none": "Model and measurement agree to the noise: no effect is missing."
            }.get(s.outcome or "", f"Outcome: {s.outcome or DASH}.")


def reason_sentence(s: DiagnosisResult) -> str:
    """Why the outcome is what it is, where the outcome alone does not say ("" : it does)."""
    amb = s.ambiguous or []
    if s.outcome == "ambiguous":
        if len(amb) >= 2:
            return f"Two effects explain the data equally well: {amb[0]} and {amb[1]}."
        if amb:
            return (f"{amb[0]} would explain the gap, but nothing could be held out to check it on data the "
                    "fit has not seen, so it is not named.")
        return "The data cannot decide between the candidates."
    if s.outcome == "partial":
        return (f"the held-out reduced χ² stays above {s.gap_threshold_reduced_chi2:g}, so these effects do "
                f"not explain all of the gap; {remainder_sentence(s)}")
    if s.outcome == "unexplained":
        return f"A significant gap remains that no candidate closes; {remainder_sentence(s)}"
    return ""


def remainder_sentence(s: DiagnosisResult) -> str:
    """Where the remaining gap sits (`diagnostics.describe_remainder`, kept in `remainder_text`)."""
    return f"{s.remainder_text or NO_REMAINDER} (boxed on the residual map)."


def recommendation_sentence(s: DiagnosisResult) -> str:
    return f"Recommended next experiment: {s.recommendation}" if s.recommendation else ""


def printout(s: DiagnosisResult, out: str) -> list[str]:
    """The CLI's lines: the outcome with the named keys, the held-out error, each named effect, where the
    gap remains and the next experiment."""
    head = f"his diagnose: {s.outcome}" + (f": {', '.join(s.named_keys)}" if s.named_keys else "")
    if s.outcome == "ambiguous" and s.ambiguous:
        head += f" ({' vs '.join(s.ambiguous)})"
    lines = [f"{head} -> {out}",
             f"held-out Eq. 8 error: {s.epsilon_before:.3g} -> {s.epsilon_after:.3g}"
             + (f" (noise {s.epsilon_noise:.3g})" if s.epsilon_noise else "")]
    lines += [f"  {n}: {effect_text(s, n)}" for n in s.effects]
    if s.remainder_text:
        lines.append(s.remainder_text)
    if s.recommendation:
        lines.append(recommendation_sentence(s))
    return lines
