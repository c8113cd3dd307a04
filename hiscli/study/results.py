"""`his study`'s result: how many points ran, failed or came from the cache, on which engine, and where the
results table is (`table`: the Parquet file, one row per point)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

import pandas as pd
from pydantic import Field, PrivateAttr

from hiscli.results import Record, Result


class Design(Record):
    kind: str | None = None  # grid, monte-carlo or lhs
    axes: list[dict] | dict | None = None
    seed: int | None = None
    chunk: int | None = None


class StudyResult(Result):
    command: Literal["study"] = "study"
    study: str | None = None
    points: int | None = None
    failed: int | None = None
    table_file: str | None = Field(default=None, alias="table")  # `.table()` is the key numbers
    table_csv: str | None = None
    engine: str | None = None
    workers: int | None = None
    computed: int | None = None
    cached: int | None = None
    seconds: float | None = None
    task: str | dict | None = None
    design: Design | None = None
    setup: dict | None = None
    statistics: dict | list | None = None
    failures: list[dict] = []
    figures: dict[str, str] = {}
    _cache: Any = PrivateAttr(default=None)  # the folder whose point cache (`.<name>.study/`) the run used

    def write(self, path, force: bool = False, figures: bool = True) -> None:
        """As `Result.write`; once the study is written whole, its point cache goes (its job is done)."""
        super().write(path, force, figures)
        if self._cache is not None and ".json" not in Path(path).name:
            from hiscli.study.store import PointStore, work_folder

            PointStore(work_folder(self._cache)).remove()

    def table(self) -> pd.DataFrame:
        """The counts: points, failed, computed, cached, and the time taken (s)."""
        keys = ("points", "failed", "computed", "cached", "seconds")
        return pd.DataFrame([{"study": self.study, "engine": self.engine,
                              **{k: getattr(self, k) for k in keys}}])


class PowerCase(Record):
    """One power-study case as the store keeps it: the case (kind, truth, what is expected) and its
    diagnosis' outcome, names, fitted values and remainder (the keys of the diagnosis summary)."""

    kind: str | None = None
    truth: str | None = None
    expect: list[str] | None = None
    where: list | None = None  # outside effects: the channel and band the remainder should name
    channel: str | None = None  # instrument faults: the faulty channel
    exit_code: int = 0
    outcome: str | None = None
    named: list[str] = []
    named_params: list[dict] = []
    first: str | None = None
    remainder: list[dict] = []
    ambiguous: list[str] | None = None
    reduced_chi2_test_before: float | None = None
    reduced_chi2_test_after: float | None = None
    epsilon_before: float | None = None
    epsilon_after: float | None = None

    @classmethod
    def from_diagnosis(cls, d) -> PowerCase:
        """From a `hiscli.diagnosis.workflow.Diagnosis`: what the power study scores."""
        s = d.selection
        return cls(outcome=d.outcome, named=d.named_effects, named_params=[d.effects[n] for n in d.named],
                   first=d.named_effects[0] if d.named else d.outcome, remainder=list(d.remainder)[:3],
                   ambiguous=list(s.ambiguous_keys or s.ambiguous) or None,
                   reduced_chi2_test_before=s.reduced_chi2_test_before,
                   reduced_chi2_test_after=s.chi2_test_after / d.n_test,
                   epsilon_before=s.epsilon_before, epsilon_after=s.epsilon_after)
