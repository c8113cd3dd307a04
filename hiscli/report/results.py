"""`his report`'s own result: which output folders the page gathered, and the files it wrote."""

from __future__ import annotations

from typing import Literal

import pandas as pd

from hiscli.results import Record, Result


class GatheredFolder(Record):
    path: str | None = None  # relative to the results folder
    command: str | None = None


class ReportResult(Result):
    command: Literal["report"] = "report"
    results_dir: str | None = None
    folders: list[GatheredFolder] = []
    files: list[str] = []

    def table(self) -> pd.DataFrame:
        """One row per output folder gathered: its path and command."""
        return pd.DataFrame([{"path": f.path, "command": f.command} for f in self.folders],
                            columns=["path", "command"])
