"""Tables as CSV, Markdown (tabulate) and LaTeX, written side by side."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pandas as pd


def write_table(df: pd.DataFrame, stem: str | Path, formats: Sequence[str] = ("csv", "md"),
                floatfmt: str = ".4g", caption: str | None = None) -> list[Path]:
    """Write `df` as `stem.csv` (full precision) and `stem.md` / `stem.tex` (rounded for reading)."""
    stem = Path(stem)
    written = []
    if "csv" in formats:
        p = stem.with_suffix(".csv")
        df.to_csv(p, index=False)
        written.append(p)
    if "md" in formats:
        p = stem.with_suffix(".md")
        text = df.to_markdown(index=False, floatfmt=floatfmt)
        if caption:
            text = f"{caption}\n\n{text}"
        p.write_text(text + "\n", encoding="utf-8")
        written.append(p)
    if "tex" in formats:
        p = stem.with_suffix(".tex")
        fmt = "{:" + floatfmt + "}"
        text = df.to_latex(index=False, float_format=fmt.format, caption=caption, escape=True)
        p.write_text(text, encoding="utf-8")
        written.append(p)
    return written
