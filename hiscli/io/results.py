"""`his import`'s result, as `<out>.import.json` holds it: the map and sources with their hashes, the events
or steps found (times in s on each source's clock) and every check's finding."""

from __future__ import annotations

from typing import Literal

import pandas as pd
from pydantic import Field

from hiscli.results import InputRef, Record, Result


class MapRef(Record):
    file: str | None = None
    sha256: str | None = None
    overrides: list[str] = []


class ImportResult(Result):
    """Not to be confused with `importer.ImportResult`, the in-memory import (recording, arrays) it
    describes: `ImportResult.from_import` builds this from that."""

    command: Literal["import"] = "import"
    map: MapRef = Field(default_factory=MapRef)
    sources: list[InputRef] = []
    recording: str | None = None
    kind: str | None = None
    events: list[dict] | None = None  # free decays
    steps: list[dict] | None = None  # stepped sines
    dropped: list[dict] = []  # seen and not kept: source, start_s, end_s, frequency_Hz, why
    excluded: list[dict] = []  # left out by the map's `exclude:`: name, source, start_s, end_s, reason
    checks: list[dict] = []

    @classmethod
    def from_import(cls, res, map_ref: MapRef, sources: list[InputRef], recording: str,
                    provenance: dict | None = None) -> ImportResult:
        """From an `importer.ImportResult`."""
        kind = res.recording.kind
        members = {"events" if kind == "free-decay" else "steps": res.members}
        return cls(map=map_ref, sources=sources, recording=recording, kind=kind, **members,
                   dropped=res.dropped, excluded=res.excluded,
                   checks=[f.as_dict() for f in res.findings], provenance=provenance)

    @property
    def members(self) -> list[dict]:
        return self.events if self.events is not None else (self.steps or [])

    def table(self) -> pd.DataFrame:
        """One row per event or step: its source, start and end (s), and its scalar attributes."""
        return pd.DataFrame([{k: v for k, v in m.items() if not isinstance(v, dict | list)}
                             for m in self.members])
