"""One page for a whole results tree: a self-contained HTML report and its Markdown twin.

Three steps, three modules: `gather` finds the output folders and reads each summary.json as its command's
typed result (`summaries`), `findings` turns each result into a verdict, key numbers and small tables, and
this module renders them with the Jinja2 templates in `templates/` (package data).

- HTML: one file, CSS inline, every figure embedded as a compressed `data:image/png;base64` URI
  (`images.py`), no JavaScript and no network or file references, so it can be mailed or archived alone.
  The page opens with a headline of findings; each folder opens with its verdict and its figures (lead
  figures first, e.g. a diagnosis's residual map), then its key numbers; tables follow, folded and
  scrollable.  Tables are rendered from the CSV beside each `*.md` table (4 significant digits; full
  precision in the CSV), or from the pipe table itself.  Other `*.md` files (a command's write-up, such as
  the report.md of `his diagnose`) are rendered by markdown-it (raw HTML shown as text), folded.
- Markdown: the same content; figures are *linked* by their path relative to the report folder (e.g.
  `../predict/mc4/transmissibility.png` for the default `RESULTS_DIR/report`), not copied.
"""

from __future__ import annotations

import datetime as _dt
import html
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import quote

import jinja2
import pandas as pd
from markdown_it import MarkdownIt

from hiscli import __version__
from hiscli.report.findings import (
    EPS_LABEL,
    EPS_SCALE,
    KV_UNIT,
    View,
    conclusions,
    config_file,
    figure_order,
    folder_view,
    gist,
    headline,
    provenance_view,
)
from hiscli.report.gather import SECTIONS, OutputFolder, find_output_folders
from hiscli.report.images import LEAD_WIDTH, png_data_uri

__all__ = ["build_report", "find_output_folders", "gist", "markdown_to_html", "pipe_table_to_html"]

MAX_TABLE_ROWS = 200  # longer CSV tables are cut, with a note
DASH = "–"
SECTION_TITLES = {"predict": "Model predictions (his predict)",
                  "fit-free": "Free vibration: Theory 1 (his fit-free)",
                  "fit-forced": "Forced vibration: Theory 2 (his fit-forced)",
                  "diagnose": "Model discrepancy (his diagnose)", "ride": "Ride on ISO 8608 roads (his ride)",
                  "other": "Other outputs"}


# ---------------------------------------------------------------------------------------------------------
# Markdown (a command's write-up, pipe tables without a CSV) by markdown-it


def _markdown(heading_offset: int = 0) -> MarkdownIt:
    """CommonMark + tables; raw HTML escaped; images become a note (figures are embedded once, apart);
    links keep their text only (the page links nowhere)."""
    md = MarkdownIt("commonmark", {"html": False}).enable("table")

    def heading(self, tokens, idx, options, env):
        tok = tokens[idx]
        level = min(6, int(tok.tag[1]) + heading_offset)
        return f"<h{level}>" if tok.nesting == 1 else f"</h{level}>\n"

    def image(self, tokens, idx, options, env):
        tok = tokens[idx]
        alt = "".join(t.content for t in tok.children or []) or Path(str(tok.attrGet("src"))).name
        return f'<span class="note">[figure: {html.escape(alt)} — shown with the figures]</span>'

    def table_open(self, tokens, idx, options, env):
        return '<div class="scroll"><table class="data">\n'

    md.add_render_rule("heading_open", heading)
    md.add_render_rule("heading_close", heading)
    md.add_render_rule("image", image)
    md.add_render_rule("link_open", lambda *a: "")
    md.add_render_rule("link_close", lambda *a: "")
    md.add_render_rule("table_open", table_open)
    md.add_render_rule("table_close", lambda *a: "</table></div>\n")
    return md


def markdown_to_html(text: str, heading_offset: int = 3) -> str:
    return _markdown(heading_offset).render(text)


def split_markdown_table(text: str) -> tuple[str, str]:
    """(caption, pipe table) of a table file written by `write_table`: the caption precedes the table."""
    lines = text.splitlines()
    first = next((i for i, ln in enumerate(lines) if ln.lstrip().startswith("|")), len(lines))
    caption = " ".join(ln.strip() for ln in lines[:first] if ln.strip())
    return caption, "\n".join(ln for ln in lines[first:] if ln.strip())


def pipe_table_to_html(table: str) -> str | None:
    """A GitHub pipe table as an HTML table (in a scroll box); None if it is not one."""
    out = _markdown().render(table)
    return out if "<table" in out else None


# ---------------------------------------------------------------------------------------------------------
# Tables from files


def _cell(x: Any) -> str:
    x = x.item() if hasattr(x, "item") else x
    if isinstance(x, float):
        return DASH if x != x else f"{x:.4g}"
    return DASH if x is None else str(x)


# readable headers for the statistics and symbols commands write in their CSV tables (whole words of a name)
HEADERS = {"omega_n": "ω\0n", "k_v": "k\0v", "zeta": "ζ", "epsilon": "ε", "lm_score": "LM score",
           "lrt": "LR", "p_value": "p", "delta_aicc": "ΔAICc", "chi2_test_red": "reduced χ² (test)",
           "why_not": "why not named"}
UNIT_SUFFIXES = {"_rad_s": "rad/s", "_Hz": "Hz", "_Pa": "Pa", "_pct": "%", "_m": "m", "_s": "s", "_N": "N"}


def _words(name: str) -> str:
    """`bounce_omega_n_measured` → `bounce ω_n measured`; `theory1` → `Theory 1`."""
    text = f"_{name}_"
    for key, sym in HEADERS.items():
        while f"_{key}_" in text:
            text = text.replace(f"_{key}_", f"_{sym}_")
    text = re.sub(r"theory(\d)", r"Theory \1", text)
    return text.strip("_").replace("_", " ").replace("\0", "_").strip()


def _scaled(name: str) -> tuple[str, float] | None:
    """(header, factor) of a column holding a scaled ε or k_v (`theory2_epsilon_e2` is ε × 10²): ε is
    brought to the page's one scale; k_v stays in 10⁹ kg s⁻¹ m⁻⁴."""
    if m := re.fullmatch(r"(.*?)_?epsilon_e(\d+)", name):
        return f"{_words(m[1])} ε ({EPS_LABEL})".strip(), 10.0 ** -int(m[2]) / EPS_SCALE
    if m := re.fullmatch(r"(.*?)_?k_v(_cyl|_acc)?(_ci95)?_e9", name):
        what = "k_v" + (f",{m[2][1:]}" if m[2] else "") + (" 95 % interval" if m[3] else "")
        return f"{_words(m[1])} {what} (10⁹ {KV_UNIT})".strip(), 1.0
    return None


def header(name: str) -> str:
    """`omega_n_rad_s` → `ω_n (rad/s)`: a scaled column, a unit suffix, symbols, underscores as spaces."""
    if scaled := _scaled(name):
        return scaled[0]
    for suffix, unit in UNIT_SUFFIXES.items():
        if name.endswith(suffix) and name != suffix[1:]:
            return f"{_words(name[: -len(suffix)])} ({unit})"
    return _words(name)


@dataclass
class FileTable:
    name: str
    caption: str
    columns: list[str] = field(default_factory=list)
    rows: list[list[str]] = field(default_factory=list)
    numeric: list[bool] = field(default_factory=list)
    html: str = ""  # when not from a CSV: the pipe table (or the text) rendered
    markdown: str = ""
    note: str = ""


def file_table(md: Path) -> FileTable:
    """One `*.md` table, from its CSV twin when readable, else from the pipe table."""
    try:
        text = md.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return FileTable(md.name, "", html='<p class="note">(cannot read this table)</p>',
                         markdown="(cannot read this table)")
    caption, table = split_markdown_table(text)
    out = FileTable(md.name, caption, markdown=table)
    try:
        df = pd.read_csv(md.with_suffix(".csv")) if md.with_suffix(".csv").is_file() else None
    except (OSError, UnicodeDecodeError, ValueError, pd.errors.ParserError, pd.errors.EmptyDataError):
        df = None
    if df is not None:
        if len(df) > MAX_TABLE_ROWS:
            out.note = f"First {MAX_TABLE_ROWS} of {len(df)} rows; all are in {md.with_suffix('.csv').name}."
            df = df.head(MAX_TABLE_ROWS)
        for c in df.columns:
            if (scaled := _scaled(str(c))) and scaled[1] != 1.0 and pd.api.types.is_numeric_dtype(df[c]):
                df[c] = df[c] * scaled[1]
        out.columns = [header(str(c)) for c in df.columns]
        out.rows = [[_cell(x) for x in rec] for rec in df.itertuples(index=False, name=None)]
        out.numeric = [pd.api.types.is_numeric_dtype(df[c]) and not pd.api.types.is_bool_dtype(df[c])
                       for c in df.columns]
    else:
        out.html = pipe_table_to_html(table) or f"<pre>{html.escape(text)}</pre>"
    return out


# ---------------------------------------------------------------------------------------------------------
# What the templates get


@dataclass
class Figure:
    name: str
    uri: str | None  # None: not a readable PNG
    link: str  # relative to the report folder, for the Markdown twin
    lead: bool = False  # shown wide, first


@dataclass
class Document:
    name: str
    html: str
    link: str


@dataclass
class FolderPage:
    folder: OutputFolder
    title: str
    view: View
    figures: list[Figure]
    tables: list[FileTable]
    documents: list[Document]
    others: list[tuple[str, str]]  # (name, link)
    provenance: list[tuple[str, str]]
    inputs: list[tuple[str, str]]
    mono: tuple[str, ...] = ("command line", "config sha256", "resolved config sha256")


def _link(path: Path, report_dir: Path) -> str:
    return quote(Path(os.path.relpath(path.resolve(), report_dir.resolve())).as_posix())


def _title(f: OutputFolder, results_dir: Path) -> str:
    return f.rel if f.rel != "." else (results_dir.resolve().name or str(results_dir))


def folder_page(f: OutputFolder, results_dir: Path, report_dir: Path) -> FolderPage:
    view = folder_view(f)
    lead = view.lead_figures[:1]
    figs = [Figure(p.name, png_data_uri(p, LEAD_WIDTH) if p.name.startswith(lead) else png_data_uri(p),
                   _link(p, report_dir), p.name.startswith(lead))
            for p in figure_order(f.figures(), view.lead_figures)]
    tables = [file_table(md) for md in f.tables() if md.name not in view.hide_tables]
    docs = []
    for d in f.documents():
        try:
            body = markdown_to_html(d.read_text(encoding="utf-8"), heading_offset=3)
        except (OSError, UnicodeDecodeError):
            body = '<p class="note">(cannot read this file)</p>'
        docs.append(Document(d.name, body, _link(d, report_dir)))
    hidden = [f.path / n for n in view.hide_tables if (f.path / n).is_file()]
    others = [(p.name, _link(p, report_dir)) for p in hidden + f.other_files()]
    items, inputs = provenance_view(f.summary.provenance)
    return FolderPage(f, _title(f, results_dir), view, figs, tables, docs, others, items, inputs)


def default_title(folders: list[OutputFolder], results_dir: Path) -> str:
    """The rig config(s) the results come from and what the results show (`findings.conclusions`: k_v by
    Theory 1 and 2, the diagnoses, synthetic data said); without fits or diagnoses, what the tree holds
    and its folder with its parent."""
    configs = []
    for f in folders:
        cfg = config_file(f.summary)
        if cfg and Path(cfg).stem not in configs:
            configs.append(Path(cfg).stem)
    here = results_dir.resolve()
    where = f"{here.parent.name}/{here.name}" if here.parent.name else here.name
    counts = [f"{len(fs)} {NOUNS.get(sec, ('output', 'outputs'))[len(fs) != 1]}"
              for sec, fs in _groups(folders)]
    rig = ", ".join(configs[:3]) + (" …" if len(configs) > 3 else "") if configs else "HIS half-car"
    shown = conclusions(folders)
    return f"{rig}: {'; '.join(shown)}" if shown else f"{rig}: {', '.join(counts)} — {where}"


NOUNS = {"predict": ("prediction", "predictions"),
         "fit-free": ("free-vibration fit", "free-vibration fits"),
         "fit-forced": ("forced-vibration fit", "forced-vibration fits"),
         "diagnose": ("diagnosis", "diagnoses"), "ride": ("ride study", "ride studies")}


def _groups(folders: list[OutputFolder]) -> list[tuple[str, list[OutputFolder]]]:
    return [(sec, [f for f in folders if f.section == sec]) for sec in SECTIONS
            if any(f.section == sec for f in folders)]


# ---------------------------------------------------------------------------------------------------------
# Rendering


def _env() -> jinja2.Environment:
    env = jinja2.Environment(loader=jinja2.PackageLoader("hiscli.report", "templates"),
                             autoescape=jinja2.select_autoescape(enabled_extensions=("html",),
                                                                 default_for_string=False),
                             trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True,
                             undefined=jinja2.StrictUndefined)
    env.filters["md_cell"] = lambda s: str(s).replace("|", "\\|").replace("\n", " ")
    return env


def build_report(results_dir: str | Path, report_dir: str | Path | None = None, *,
                 folders: list[OutputFolder] | None = None, title: str | None = None,
                 generated: str | None = None) -> tuple[str, str]:
    """(HTML, Markdown) of every output folder under `results_dir`.

    `report_dir` (default `results_dir/report`) is where the report will live: it is skipped while
    gathering, and the Markdown links its figures relative to it.  `folders` reuses a gathering by
    `find_output_folders`; `generated` fixes the time stamp (default: now, UTC).
    """
    results_dir = Path(results_dir)
    report_dir = Path(report_dir) if report_dir is not None else results_dir / "report"
    if folders is None:
        folders = find_output_folders(results_dir, exclude=[report_dir])
    pages = {f.anchor: folder_page(f, results_dir, report_dir) for f in folders}
    ctx = {
        "title": title or default_title(folders, results_dir),
        "generated": generated or _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "version": __version__, "results_dir": str(results_dir), "n": len(folders),
        "headline": headline([(f, pages[f.anchor].view) for f in folders]),
        "sections": [(sec, SECTION_TITLES[sec], [pages[f.anchor] for f in fs])
                     for sec, fs in _groups(folders)],
    }
    env = _env()
    return env.get_template("report.html").render(**ctx), env.get_template("report.md").render(**ctx)
