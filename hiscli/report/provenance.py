"""Provenance recorded in every summary.json: versions, config and input hashes, command line."""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import platform
import sys
from pathlib import Path
from typing import Any

import numpy as np
import scipy

from hiscli import __version__

# the command line of the running `his` (set by hiscli.cli.main.main; sys.argv otherwise)
COMMAND_LINE: list[str] | None = None


def sha256_file(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def provenance(config: str | Path | None = None, inputs: list[str | Path] = (),
               config_resolved: dict[str, Any] | None = None, argv: list[str] | None = None) -> dict:
    out = {
        "software": "hiscli",
        "version": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "command_line": list(argv if argv is not None else COMMAND_LINE if COMMAND_LINE is not None
                             else sys.argv),
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }
    if config is not None:
        out["config"] = {"file": str(config), "sha256": sha256_file(config)}
        if config_resolved is not None:
            blob = json.dumps(config_resolved, sort_keys=True).encode()
            out["config"]["resolved_sha256"] = hashlib.sha256(blob).hexdigest()
    from hiscli.io.csvdata import stated_synthetic

    out["inputs"] = [{"file": str(p), "sha256": sha256_file(p),
                      **({} if (syn := stated_synthetic(p)) is None else {"synthetic": syn})} for p in inputs]
    return out


def jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not np.isfinite(x):
        return None
    if isinstance(x, complex):
        return {"re": x.real, "im": x.imag}
    return x


def write_json(path: str | Path, data: dict) -> None:
    Path(path).write_text(json.dumps(jsonable(data), indent=2, sort_keys=False) + "\n", encoding="utf-8")
