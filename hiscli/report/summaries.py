"""Which typed result each command's summary.json is read through: the report itself knows no key.

The models (`hiscli.results.Result` and one per command, beside the computation each describes) allow extra
keys and make every field optional, so a summary of an older or newer hiscli loads.  A key of the wrong type
is dropped (its field keeps its default, None or empty), so an odd summary still gives what it can.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import ValidationError

from hiscli.diagnosis.results import DiagnosisResult
from hiscli.fitting.results import FitForcedResult, FitFreeResult, VehicleFitFreeResult
from hiscli.model.results import PredictResult, RideResult
from hiscli.report.results import ReportResult
from hiscli.results import Result, read_summary
from hiscli.study.results import StudyResult

RESULTS: dict[str, type[Result]] = {"predict": PredictResult, "fit-free": FitFreeResult,
                                    "fit-forced": FitForcedResult, "diagnose": DiagnosisResult,
                                    "study": StudyResult, "report": ReportResult, "ride": RideResult}


def load_result(path: str | Path) -> Result:
    """The summary.json at `path` through its command's model (InputError if it is not a JSON object)."""
    return typed(read_summary(path))


# a command whose summaries come in kinds, each with its model (which requires its discriminating fields)
KINDS: dict[str, tuple[type[Result], ...]] = {"fit-free": (VehicleFitFreeResult,)}


def typed(data: dict[str, Any]) -> Result:
    """`data` as its command's model (or its kind's, `KINDS`), or as the base `Result` for a command without
    one."""
    base = _lenient(Result, data)
    kinds = [k for k in KINDS.get(base.command, ()) if _of_kind(k, data)]
    cls = kinds[0] if kinds else RESULTS.get(base.command, Result)
    return _lenient(cls, data)


def _of_kind(cls: type[Result], data: dict[str, Any]) -> bool:
    """Whether `data` holds the fields `cls` requires (its kind), right (other keys may still be odd)."""
    required = {n for n, f in cls.model_fields.items() if f.is_required()}
    try:
        cls.model_validate(data)
    except ValidationError as exc:
        return not any(e["loc"] and e["loc"][0] in required for e in exc.errors())
    return True


def _lenient(cls: type[Result], data: dict[str, Any]) -> Result:
    """Validate, dropping the top-level keys whose values do not fit the model (at most a few rounds)."""
    for _ in range(len(data) + 1):
        try:
            return cls.model_validate(data)
        except ValidationError as exc:
            bad = {e["loc"][0] for e in exc.errors() if e["loc"]}
            if not bad & set(data):
                break
            data = {k: v for k, v in data.items() if k not in bad}
    return cls()
