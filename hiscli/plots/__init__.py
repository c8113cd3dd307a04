"""The plotting layer: the figures of the results and models, above the numerics, which never import it.

`hiscli.results.plot` loads this package by name only when a figure is asked for (as pandas loads its
plotting backend), so that a result's `.plot()` reaches up to it without an upward import.
"""

from __future__ import annotations


def plot(obj, **kw):
    """The figure of `obj` (a typed result or an FRF, `hiscli.frf.FRF`), drawn by its class's function."""
    from hiscli.plots.results import PLOTTERS

    for cls in type(obj).__mro__:
        if cls in PLOTTERS:
            return PLOTTERS[cls](obj, **kw)
    raise NotImplementedError(f"no figure for a summary of {getattr(obj, 'command', type(obj).__name__)!r}")
