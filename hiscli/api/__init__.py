"""hiscli from Python: one function per command, each returning the command's typed result.

    result = hiscli.api.diagnose("configs/uts-halfcar.yaml", recordings)
    result.table()          # the key numbers (a DataFrame)
    result.plot()           # its figure (matplotlib)
    result.write("runs/x")  # the command's whole output folder, as `his diagnose` writes it

Each function takes a config (a file, with `overrides` as `--set` gives them, or a loaded config), input
paths and the command's options as keywords; bad input raises `hiscli.errors.InputError`.  `result.work`
holds what the command computed besides its summary (fits, tables, data).  The CLI (`hiscli.cli`) parses,
calls these, prints and writes.  See docs/api.md."""

from __future__ import annotations

import importlib

_FUNCTIONS = {
    "predict": "prediction", "simulate": "simulation", "import_recordings": "importing",
    "fit_free": "free", "fit_forced": "forced", "diagnose": "diagnosis", "study": "studies",
    "ride": "riding", "report": "reporting",
}
__all__ = list(_FUNCTIONS)


def __getattr__(name: str):
    """The functions load with their module (named apart from them) on first use: `import hiscli.api` stays
    light."""
    if name not in _FUNCTIONS:
        raise AttributeError(f"module 'hiscli.api' has no attribute {name!r}")
    return getattr(importlib.import_module(f"hiscli.api.{_FUNCTIONS[name]}"), name)
