"""The base of every command's typed result: one pydantic model per command, serialised to `summary.json`.

Each command's result (`PredictResult` in `model/results.py`, `FitFreeResult` and `FitForcedResult` in
`fitting/results.py`, `DiagnosisResult` in `diagnosis/results.py`, `ImportResult` in `io/results.py`,
`StudyResult` in `study/results.py`) is a `Result`: `hiscli.api` builds it and writes it with
`.write(folder)`; the report and the tests read it back with `.load(path)`.  Its fields are the keys of
summary.json (a key that is not a Python name has a field alias), so the stable keys of
specs/cli-contract.md are written in one place, the model.  Every model allows extra keys and every
field is optional where older summaries lack it, so a summary of an older or newer hiscli still loads.
`.table()` gives the key numbers as a DataFrame, `.plot()` a matplotlib Figure (drawn by the plotting
layer `hiscli.plots`, see `plot`).
"""

from __future__ import annotations

import importlib
import json
from pathlib import Path
from typing import Any

import pandas as pd
from pydantic import BaseModel, ConfigDict, PrivateAttr, ValidationError

from hiscli.errors import InputError, read_text


class Record(BaseModel):
    """A nested part of a summary: extra keys kept (and written back), fields by name or alias."""

    model_config = ConfigDict(extra="allow", populate_by_name=True)

    def dump(self) -> dict[str, Any]:
        """The keys as set (by alias), extras included: what summary.json holds."""
        return self.model_dump(by_alias=True, exclude_unset=True)


class ConfigRef(Record):
    model_config = ConfigDict(extra="allow", populate_by_name=True, coerce_numbers_to_str=True)

    file: str | None = None
    sha256: str | None = None
    resolved_sha256: str | None = None


class InputRef(Record):
    file: str | None = None
    sha256: str | None = None
    synthetic: bool | None = None  # what the file says (a recording's `synthetic`); None: it says nothing


class Provenance(Record):
    """As `hiscli.output.provenance.provenance` writes it (that function stays the one that builds it)."""

    model_config = ConfigDict(extra="allow", populate_by_name=True, coerce_numbers_to_str=True)

    software: str | None = None
    version: str | None = None
    python: str | None = None
    numpy: str | None = None
    scipy: str | None = None
    command_line: list[str] | str | None = None
    created: str | None = None
    config: ConfigRef | None = None
    inputs: list[InputRef] = []


class Result(Record):
    """Any command's summary.json; the base of the typed results (an unknown command loads as this)."""

    command: str = "?"
    provenance: Provenance | None = None
    # set by `hiscli.api`: writes the command's tables and figures into a folder, (tmp, out, figures) -> None
    _files: Any = PrivateAttr(default=None)
    # set by `hiscli.api` where the output is not a folder (an import's recording): (path, force) -> None
    _save: Any = PrivateAttr(default=None)
    # set by `hiscli.api`: the objects the command computed (its fits, tables, data), for printing and Python
    _work: Any = PrivateAttr(default=None)

    @property
    def work(self) -> Any:
        """What the command computed besides the summary (None for a result read back from summary.json)."""
        return self._work

    def summary(self) -> dict[str, Any]:
        """The summary.json document: `command` first, the keys as set, the provenance last."""
        body = self.dump()
        prov = {"provenance": body.pop("provenance")} if "provenance" in body else {}
        return {"command": self.command, **body, **prov}

    def write(self, path: str | Path, force: bool = False, figures: bool = True) -> None:
        """A `.json` file (or a name holding `.json`, as a temporary `x.json.tmp-1`): the summary alone.
        A folder: the command's whole output as the CLI writes it (tables, figures unless `figures=False`,
        summary.json), atomically (`output.folders`); an existing one is replaced only with `force`.  An
        import writes its recording at `path` instead, with its sidecars."""
        from hiscli.output.provenance import write_json

        path = Path(path)
        if ".json" in path.name:
            write_json(path, self.summary())
            return
        if self._save is not None:
            self._save(path, force)
            return
        from hiscli.output.folders import atomic_output

        with atomic_output(path, force) as tmp:
            if self._files is not None:
                self._files(tmp, path, figures)
            write_json(tmp / "summary.json", self.summary())

    @classmethod
    def load(cls, path: str | Path):
        """Read a summary.json through this model; a file that is not one (not a JSON object, or a key of
        the wrong type) is bad input naming the file and the key."""
        try:
            return cls.model_validate(read_summary(path))
        except ValidationError as exc:
            err = exc.errors()[0]
            raise InputError(f"{path}: {'.'.join(map(str, err['loc']))}", err["msg"]) from None

    def scalars(self) -> list[tuple[str, Any]]:
        """The top-level scalars (a command the report does not know shows these)."""
        return [(k, v) for k, v in self.dump().items()
                if k != "provenance" and (v is None or isinstance(v, str | int | float | bool))]

    def table(self) -> pd.DataFrame:
        """The key numbers: here the top-level scalars, one row each (the typed results say more)."""
        return pd.DataFrame(self.scalars(), columns=["key", "value"])

    def plot(self, **kw):
        """The result's figure (matplotlib), drawn by `hiscli.plots`; NotImplementedError if it has none."""
        return plot(self, **kw)


def plot(obj, **kw):
    """The figure of a result or model, from the plotting layer `hiscli.plots`.  That layer sits above the
    numerics (it imports their results), so it is loaded by name, and only when a figure is asked for, as
    pandas loads its plotting backend: importing a result never imports matplotlib or the layers above."""
    return importlib.import_module("hiscli.plots").plot(obj, **kw)


def read_summary(path: str | Path) -> dict[str, Any]:
    """The JSON object of a summary.json (InputError naming the file if it is not one)."""
    path = Path(path)
    text = read_text(path, not_utf8="corrupt summary.json: not UTF-8 text")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(str(path), f"corrupt summary.json: {exc.msg} at line {exc.lineno}, "
                                    f"column {exc.colno}") from None
    if not isinstance(data, dict):
        raise InputError(str(path), "corrupt summary.json: expected a JSON object, "
                                    f"got {type(data).__name__}")
    return data
