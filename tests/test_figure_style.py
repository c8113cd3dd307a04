"""Matplotlib's global state is left alone at import; the house style applies where figures are made."""

from __future__ import annotations

import subprocess
import sys

import numpy as np


def test_import_leaves_matplotlib_globals_alone():
    code = ("import matplotlib as mpl; before = dict(mpl.rcParams); "
            "import hiscli.plots.figures, hiscli.plots.study, hiscli.cli.main; "
            "changed = [k for k, v in mpl.rcParams.items() if before[k] != v]; "
            "print(changed, mpl.rcParams['font.size'])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[] 10.0"


def test_figures_are_made_and_saved_in_the_house_style(tmp_path):
    import matplotlib as mpl

    from hiscli.model.halfcar import Transmissibility
    from hiscli.output.style import STYLE, save
    from hiscli.plots.figures import plot_transmissibility

    w = 2 * np.pi * np.linspace(0.5, 20.0, 50)
    t = Transmissibility(w, 1 / (1 + 1j * w), 0.5 / (1 + 1j * w), 0.1 / (1 + 1j * w))
    fig = plot_transmissibility([t], labels=["a"])
    assert fig.dpi == STYLE["figure.dpi"]
    assert fig.axes[-1].xaxis.get_label().get_fontsize() == STYLE["font.size"]
    assert mpl.rcParams["font.size"] != STYLE["font.size"]  # only inside the figure functions
    png, pdf = save(fig, tmp_path / "t")
    from PIL import Image

    with Image.open(png) as im:  # saved at savefig.dpi: 200 dpi of a 6 × 7.5 in figure
        assert im.size == (1200, 1500)
    assert pdf.stat().st_size > 1000
