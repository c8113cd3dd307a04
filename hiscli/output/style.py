"""The house figure style, the figure factory outside pyplot and the one figure writer (PNG and PDF)."""

from __future__ import annotations

import functools
from pathlib import Path

import matplotlib
from matplotlib.figure import Figure

# the house style: applied while a figure is made and saved (`styled`), never to matplotlib's globals
STYLE = {
    "figure.dpi": 110,
    "savefig.dpi": 200,
    "font.size": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "legend.fontsize": 8,
}


def styled(fn):
    """Run a function that makes, draws on or saves a figure in the house style (`rc_context(STYLE)`)."""
    @functools.wraps(fn)
    def wrapper(*args, **kw):
        with matplotlib.rc_context(STYLE):
            return fn(*args, **kw)

    return wrapper


def subplots(*args, figsize=None, constrained_layout: bool = False, **kw):
    """(figure, axes) as `plt.subplots` makes them, but outside pyplot: no global list of figures and no
    GUI backend (a `Figure` saves through its own canvas)."""
    fig = Figure(figsize=figsize, constrained_layout=constrained_layout)
    return fig, fig.subplots(*args, **kw)


@styled
def save(fig: Figure, stem: str | Path) -> list[Path]:
    """Save PNG and PDF next to each other, then close the figure.  The PDF keeps the layout solved for
    the PNG (within 0.3 pt of its own): solving it again costs two more layout passes and a dry-run draw,
    about a third of the saving."""
    stem = Path(stem)
    out = [stem.with_suffix(".png"), stem.with_suffix(".pdf")]
    fig.savefig(out[0])
    fig.set_layout_engine(None)  # the axes stay where the PNG's layout put them
    fig.savefig(out[1])
    import matplotlib.pyplot as plt  # a figure made through pyplot is released from its list

    plt.close(fig)
    return out
