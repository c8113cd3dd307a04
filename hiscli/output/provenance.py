"""Provenance recorded in every summary.json: versions, config and input hashes, command line."""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import platform
import re
import sys
from pathlib import Path
from typing import Any

import numpy as np
import scipy

from hiscli import __version__

# a `# key: value` line above a CSV table's header (its metadata: `# synthetic: true`, units, ...)
META_RE = re.compile(r"^#\s*([A-Za-z_][A-Za-z0-9_]*)\s*:\s*(.*?)\s*$")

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


def stated_synthetic(path: str | os.PathLike) -> bool | None:
    """What a file says of its origin: the root attribute `synthetic` of an HDF5 recording, or a CSV's
    `# synthetic: true|false` line (read up to the header row only); None where it says nothing or cannot
    be read (this never raises: provenance is written after the inputs were checked)."""
    p = Path(path)
    try:
        if p.suffix.lower() in (".h5", ".hdf5"):
            import h5py

            with h5py.File(p, "r") as f:
                v = f.attrs.get("synthetic")
            return None if v is None else bool(v)
        if p.suffix.lower() != ".csv":
            return None
        with open(p, encoding="utf-8-sig") as fh:
            for line in fh:
                if line.strip() and not line.lstrip().startswith("#"):
                    return None
                m = META_RE.match(line.strip())
                if m and m[1] == "synthetic":
                    return {"true": True, "false": False}.get(m[2].lower())
    except (OSError, UnicodeDecodeError, ValueError, TypeError):
        return None
    return None
