"""Tables as CSV, Markdown (tabulate) and LaTeX, written side by side."""

from __future__ import annotations

import math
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


def fmt_number(x: float, sig: int = 4) -> str:
    """A number to `sig` significant digits, for people (`0.0301`, `2.665e+09`, `nan`)."""
    return f"{x:.{sig}g}"


def fmt_pm(value: float, err: float, err_digits: int = 2) -> str:
    """`value ± err` with the value rounded to the error's last digit: `2.6760e+09 ± 4.8e+06`, and a value
    within its error of zero as `0 ± 0.00023` (never `4.701e-11 ± 0.00023`)."""
    if not (math.isfinite(value) and math.isfinite(err) and err > 0):
        return fmt_number(value, 6) + ("" if math.isnan(err) else f" ± {err:.{err_digits}g}")
    q = math.floor(math.log10(err)) - (err_digits - 1)  # decimal exponent of the error's last digit
    rounded = round(value / 10.0**q) * 10.0**q
    e_text = f"{err:.{err_digits}g}"
    if rounded == 0:
        return f"0 ± {e_text}"
    digits = max(1, math.floor(math.log10(abs(rounded))) - q + 1)
    return f"{rounded:.{digits}g} ± {e_text}"


def clean_float(x: float, sig: int = 12) -> float:
    """`x` without binary float noise from a unit conversion (30.1 mm -> 0.0301, not 0.030100000000000002)."""
    return float(f"{x:.{sig}g}") if math.isfinite(x) else x


def clean_floats(obj):
    """`clean_float` applied to every float in nested dicts and lists (for printing a resolved config)."""
    if isinstance(obj, float):
        return clean_float(obj)
    if isinstance(obj, dict):
        return {k: clean_floats(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [clean_floats(v) for v in obj]
    return obj


def format_frame(df: pd.DataFrame, sig: int = 4) -> str:
    """A table for stdout: every float to `sig` significant digits, no index."""
    return df.to_string(index=False, float_format=lambda x: fmt_number(x, sig))
