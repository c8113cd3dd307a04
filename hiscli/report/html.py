"""One page for a whole results tree: a self-contained HTML report and its Markdown twin.

A results tree is any folder holding output folders (folders with a `summary.json`), nested as deep as
wanted.  `build_report` gathers them, groups them by command in workflow order (predict, fit-free,
fit-forced, diagnose, then anything else) and writes for each: its path, the key results read from
`summary.json` (defensively: missing or unknown keys are skipped), its Markdown tables, its PNG figures
and its provenance.

- HTML: one file, CSS inline, every figure embedded as a `data:image/png;base64` URI, no JavaScript and
  no network or file references, so it can be mailed or archived alone.  Tables are rendered from the
  CSV beside each `*.md` table (full precision, shown to 4 significant digits), or from the Markdown
  pipe table itself when there is no readable CSV.  Other `*.md` files (a command's own write-up, such
  as the report.md of `his diagnose`) are rendered by a small Markdown subset, in a collapsible block.
- Markdown: the same content; figures are *linked* by their path relative to the report folder (e.g.
  `../predict/mc4/transmissibility.png` for a report folder RESULTS_DIR/report), not copied, so the twin
  is meant to be read beside the results tree (a file browser, GitHub); the HTML is the portable copy.

Hidden folders (`.name.tmp-*` of output folders being written), the report folder itself and any folder
whose summary says `"command": "report"` are skipped.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import json
import os
import re
import shlex
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import quote

import pandas as pd

from hiscli import __version__
from hiscli.errors import InputError

SECTIONS = ("predict", "fit-free", "fit-forced", "diagnose", "other")  # workflow order
REPORT_COMMAND = "report"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
MAX_TABLE_ROWS = 200  # longer CSV tables are cut, with a note
DASH = "–"


# ---------------------------------------------------------------------------------------------------------
# Gathering


@dataclass
class OutputFolder:
    """One output folder of the tree and its parsed summary.json."""

    path: Path
    rel: str  # POSIX path relative to the results folder, "." for the results folder itself
    summary: dict
    anchor: str = ""

    @property
    def command(self) -> str:
        c = self.summary.get("command")
        return c if isinstance(c, str) and c else "other"

    @property
    def section(self) -> str:
        return self.command if self.command in SECTIONS else "other"

    def tables(self) -> list[Path]:
        """The `*.md` tables (a caption and one pipe table, as `write_table` writes them)."""
        return [p for p in self._md() if is_table_file(p)]

    def documents(self) -> list[Path]:
        """Other `*.md` files: a command's own write-up (e.g. the report.md of `his diagnose`)."""
        return [p for p in self._md() if not is_table_file(p)]

    def figures(self) -> list[Path]:
        return sorted(self.path.glob("*.png"), key=lambda p: _natural(p.name))

    def other_files(self) -> list[Path]:
        """Files not shown as a table, document or figure (long CSVs, PDFs, LaTeX, ...)."""
        shown = {p.name for p in self._md() + self.figures()} | {"summary.json"}
        shown |= {p.with_suffix(".csv").name for p in self.tables()}
        return sorted((p for p in self.path.iterdir() if p.is_file() and p.name not in shown
                       and not p.name.startswith(".")), key=lambda p: _natural(p.name))

    def _md(self) -> list[Path]:
        return sorted((p for p in self.path.glob("*.md") if p.is_file()), key=lambda p: _natural(p.name))


def is_table_file(md: Path) -> bool:
    """A `*.md` that is a table: it has a CSV twin, or holds one pipe table after a caption paragraph."""
    if md.with_suffix(".csv").is_file():
        return True
    try:
        lines = [ln.strip() for ln in md.read_text(encoding="utf-8").splitlines() if ln.strip()]
    except (OSError, UnicodeDecodeError):
        return False
    table = [i for i, ln in enumerate(lines) if ln.startswith("|")]
    return bool(table) and table == list(range(table[0], len(lines))) and not any(
        ln.startswith(("#", "![", "- ", "* ", "```")) for ln in lines[:table[0]])


def _natural(text: str) -> list:
    """Sort key with numbers compared as numbers (mc2 before mc10)."""
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", text)]


def load_summary(path: Path) -> dict:
    """Parse one summary.json; a file that is not a JSON object is bad input naming it."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise InputError(str(path), f"corrupt summary.json: {exc.msg} at line {exc.lineno}, "
                                    f"column {exc.colno}") from None
    except UnicodeDecodeError:
        raise InputError(str(path), "corrupt summary.json: not UTF-8 text") from None
    except OSError as exc:
        raise InputError(str(path), f"cannot read ({exc.strerror or type(exc).__name__})") from None
    if not isinstance(data, dict):
        raise InputError(str(path), "corrupt summary.json: expected a JSON object, "
                                    f"got {type(data).__name__}")
    return data


def find_output_folders(results_dir: str | Path, exclude: Iterable[str | Path] = ()) -> list[OutputFolder]:
    """Every output folder under `results_dir`, in report order (workflow section, then path).

    Raises InputError if `results_dir` is missing, is not a folder, or holds no output folder.
    """
    root = Path(results_dir)
    if not root.exists():
        raise InputError(str(root), "no such folder")
    if not root.is_dir():
        raise InputError(str(root), "is not a folder")
    skip = {Path(p).resolve() for p in exclude}
    found: list[OutputFolder] = []
    for dirpath, dirnames, filenames in os.walk(root):
        here = Path(dirpath)
        dirnames[:] = [d for d in dirnames if not d.startswith(".") and (here / d).resolve() not in skip]
        if here.resolve() in skip or "summary.json" not in filenames:
            continue
        summary = load_summary(here / "summary.json")
        if summary.get("command") == REPORT_COMMAND:
            continue
        rel = here.relative_to(root).as_posix()
        found.append(OutputFolder(here, rel, summary))
    if not found:
        raise InputError(str(root), "holds no output folder (no summary.json below it)")
    found.sort(key=lambda f: (SECTIONS.index(f.section), _natural(f.rel)))
    used: set[str] = set()
    for f in found:
        f.anchor = _unique("f-" + (re.sub(r"[^A-Za-z0-9_-]+", "-", f.rel).strip("-") or "root"), used)
    return found


def _unique(name: str, used: set[str]) -> str:
    out, i = name, 1
    while out in used:
        out, i = f"{name}-{i}", i + 1
    used.add(out)
    return out


# ---------------------------------------------------------------------------------------------------------
# Key results from summary.json (each command's stable keys, read defensively)


@dataclass
class Block:
    """A piece of key results: labelled values, a small table of strings, and notes (warnings)."""

    title: str = ""
    items: list[tuple[str, str]] = field(default_factory=list)
    table: pd.DataFrame | None = None
    notes: list[str] = field(default_factory=list)


def _num(x: Any) -> float | None:
    if isinstance(x, bool) or not isinstance(x, int | float):
        return None
    x = float(x)
    return x if x == x and abs(x) != float("inf") else None


def _g(x: Any, digits: int = 4) -> str:
    v = _num(x)
    return DASH if v is None else f"{v:.{digits}g}"


def _e9(x: Any, digits: int = 4) -> str:
    """A loss coefficient as the paper prints it: k_v × 10⁻⁹."""
    v = _num(x)
    return DASH if v is None else f"{v / 1e9:.{digits}g}"


def _sci(x: Any, digits: int = 4) -> str:
    """2.668e9 rather than 2.668e+09."""
    v = _num(x)
    if v is None:
        return DASH
    text = f"{v:.{digits}g}"
    m = re.fullmatch(r"(-?[\d.]+)e([+-])0*(\d+)", text)
    return f"{m[1]}e{'-' if m[2] == '-' else ''}{m[3]}" if m else text


def _bar(x: Any) -> str:
    v = _num(x)
    return DASH if v is None else f"{v / 1e5:g} bar"


def _d(x: Any) -> dict:
    return x if isinstance(x, dict) else {}


def _l(x: Any) -> list:
    return x if isinstance(x, list) else []


def _text(x: Any) -> str:
    if x is None:
        return DASH
    if isinstance(x, float | int) and not isinstance(x, bool):
        return _g(x)
    if isinstance(x, list):
        return ", ".join(_text(v) for v in x) or DASH
    if isinstance(x, dict):
        return ", ".join(f"{k}={_text(v)}" for k, v in x.items()) or DASH
    return str(x)


def _warnings(*lists: Any) -> list[str]:
    out: list[str] = []
    for ws in lists:
        for w in _l(ws):
            if isinstance(w, str) and w not in out:
                out.append(w)
    return out


def _modes_rows(modes: Any, pressure: str | None = None) -> list[dict]:
    rows = []
    for m in _l(modes):
        m = _d(m)
        if not m:
            continue
        row = {"p": pressure} if pressure is not None else {}
        row.update({"mode": str(m.get("name", DASH)), "ω_n (rad/s)": _g(m.get("omega_n_rad_s")),
                    "f (Hz)": _g(m.get("frequency_Hz")), "ζ": _g(m.get("zeta"))})
        rows.append(row)
    return rows


def _predict(s: dict) -> list[Block]:
    setup = _d(s.get("setup"))
    items = [("mass config", _text(setup.get("mass_config"))),
             ("arrangement", _text(setup.get("arrangement")))]
    ps = [p for p in _l(setup.get("mean_pressures_Pa")) if _num(p) is not None]
    if ps:
        items.append(("mean pressure (gauge)", ", ".join(_bar(p) for p in ps)))
    labels = [_text(_d(c).get("label")) for c in _l(s.get("configs"))]
    if len(labels) > 1:  # `his predict A.yaml B.yaml`: the side-by-side table is modes.md, under Tables
        items.append(("configs compared", ", ".join(labels) + f" (the modes below are {labels[0]}'s)"))
    rows = []
    setups = [_d(x) for x in _l(s.get("setups")) if _d(x)]
    for st in setups:
        rows += _modes_rows(st.get("modes"), _bar(st.get("mean_pressure_Pa")))
    if not rows:
        rows = _modes_rows(s.get("modes"))
    table = pd.DataFrame(rows).rename(columns={"p": "pressure"}) if rows else None
    return [Block("Modes", items, table)]


def _fit_free(s: dict) -> list[Block]:
    setup = _d(s.get("setup"))
    t1 = _d(s.get("theory1"))
    se = _d(t1.get("stderr"))
    files = list(dict.fromkeys(str(_d(r).get("file")) for r in _l(s.get("recordings")) if _d(r).get("file")))
    items = [("arrangement", _text(setup.get("arrangement"))),
             ("mean pressure (gauge)", _bar(setup.get("mean_pressure_Pa"))),
             ("inputs", ", ".join(files) or DASH),
             ("Theory 1 k_v,cyl × 10⁻⁹ (kg s⁻¹ m⁻⁴), joint",
              f"{_e9(t1.get('k_v_cyl'))} ± {_e9(se.get('k_v_cyl'), 2)}"),
             ("Theory 1 k_v,acc × 10⁻⁹ (kg s⁻¹ m⁻⁴), joint",
              f"{_e9(t1.get('k_v_acc'))} ± {_e9(se.get('k_v_acc'), 2)}")]
    ck = _d(t1.get("config_k_v"))
    if ck:
        items.append(("config k_v,cyl / k_v,acc × 10⁻⁹",
                      f"{_e9(ck.get('k_v_cyl'))} / {_e9(ck.get('k_v_acc'))}"))
    per = _d(t1.get("per_mass_config"))
    rows = [{"mass config": str(mc), "k_v,cyl × 10⁻⁹": _e9(_d(v).get("k_v_cyl")),
             "k_v,acc × 10⁻⁹": _e9(_d(v).get("k_v_acc"))} for mc, v in per.items()]
    notes = _warnings(t1.get("warnings"), *([f"mass config {mc}: {w}" for w in _l(_d(v).get("warnings"))
                                             if w not in _l(t1.get("warnings"))] for mc, v in per.items()))
    blocks = [Block("Theory 1", items, pd.DataFrame(rows) if rows else None, notes)]
    blocks += _fit_block("Calibration", s.get("calibration"))
    return blocks


def _fit_block(title: str, fit) -> list[Block]:
    """A FitReport (`as_dict`) as one block of value ± standard error; none when it holds no fit."""
    fit = _d(fit)
    if not _d(fit.get("params")):
        return []
    se = _d(fit.get("stderr"))
    return [Block(title, [(k, f"{_g(v, 6)} ± {_g(se.get(k), 2)}") for k, v in _d(fit.get("params")).items()],
                  notes=_warnings(fit.get("warnings")))]


def _fit_forced(s: dict) -> list[Block]:
    t2, t1 = _d(s.get("theory2")), _d(s.get("theory1"))
    ci = [_e9(c) for c in _l(t2.get("k_v_ci95"))]
    items = [("model", _text(s.get("model"))),
             ("Theory 2 k_v × 10⁻⁹ (kg s⁻¹ m⁻⁴)", _e9(t2.get("k_v")) + (f" (95 %: {ci[0]}–{ci[1]})"
                                                                      if len(ci) == 2 else "")),
             ("Theory 2 ε (Eq. 8)", _g(t2.get("epsilon"))),
             ("Theory 1 k_v × 10⁻⁹", _e9(t1.get("k_v"))),
             ("Theory 1 ε (Eq. 8)", _g(t1.get("epsilon"))),
             ("noise level of ε", _g(t2.get("epsilon_noise")))]
    if _d(s.get("joint")):
        items.insert(1, ("fit", f"joint over {len(_l(s.get('recordings')))} recordings"))
    rows, notes = [], []
    for r in (_d(x) for x in _l(s.get("recordings"))):
        if not r:
            continue
        rows.append({"recording": _text(r.get("file")), "setup": _text(r.get("setup")),
                     "Theory 2 k_v × 10⁻⁹": _e9(r.get("k_v")), "Theory 2 ε": _g(r.get("epsilon")),
                     "Theory 1 ε": _g(_d(r.get("theory1")).get("epsilon"))})
        notes = _warnings(notes, r.get("warnings"))
    blocks = [Block("Theory 1 and 2", items, pd.DataFrame(rows) if rows else None,
                    _warnings(notes, _d(s.get("joint")).get("warnings")))]
    blocks += _fit_block("Joint fit of the free parameters", s.get("free_fit"))
    return blocks


def _diagnose(s: dict) -> list[Block]:
    items = [("outcome", _text(s.get("outcome"))),
             ("named effects", _text(s.get("named_effects")))]
    for name, params in _d(s.get("effects")).items():
        items.append((f"{name} parameters", _text(params)))
    if _l(s.get("ambiguous")):
        items.append(("ambiguous between", _text(s.get("ambiguous"))))
    if isinstance(s.get("remainder_text"), str) and s["remainder_text"]:
        items.append(("where the gap remains", s["remainder_text"]))
    items += [("ε before (held-out data)", _g(s.get("epsilon_before"))),
              ("ε after (held-out data)", _g(s.get("epsilon_after")))]
    if _num(s.get("epsilon_noise")) is not None:
        items.append(("noise level of ε", _g(s.get("epsilon_noise"))))
    if _num(s.get("reduced_chi2_test_before")) is not None:
        items.append(("held-out reduced χ² before → after",
                      f"{_g(s.get('reduced_chi2_test_before'))} → {_g(s.get('reduced_chi2_test_after'))}"))
    if _num(s.get("k_v")) is not None:
        items.append(("k_v × 10⁻⁹ (kg s⁻¹ m⁻⁴)", _e9(s.get("k_v"))))
    for key, label in (("hold_out", "hold-out"), ("recommendation", "next experiment"),
                       ("config_out", "updated config")):
        if isinstance(s.get(key), str) and s[key]:
            items.append((label, s[key]))
    rows = []
    for c in (_d(x) for x in _l(s.get("candidates"))):
        if c:
            rows.append({"candidate": _text(c.get("name")), "params": _text(c.get("params")),
                         "ε": _g(c.get("epsilon")), "ΔAICc": _g(c.get("delta_aicc")),
                         **({"accepted": _text(c.get("accepted"))} if "accepted" in c else {})})
    return [Block("Diagnosis", items, pd.DataFrame(rows) if rows else None, _warnings(s.get("warnings")))]


def _other(s: dict) -> list[Block]:
    items = [(k, _text(v)) for k, v in s.items()
             if k not in ("command", "provenance") and (v is None or isinstance(v, str | int | float | bool))]
    return [Block("Summary", items[:30])] if items else []


KEY_RESULTS = {"predict": _predict, "fit-free": _fit_free, "fit-forced": _fit_forced, "diagnose": _diagnose}


def key_results(folder: OutputFolder) -> list[Block]:
    """The key results of one output folder; a summary of an unexpected shape gives what it can."""
    fn = KEY_RESULTS.get(folder.section, _other)
    try:
        blocks = fn(folder.summary)
    except (TypeError, ValueError, AttributeError, KeyError):  # a shape nobody foresaw: show the scalars
        return _other(folder.summary)
    if folder.section == "diagnose" and (folder.path / "candidates.md").is_file():
        for b in blocks:
            b.table = None  # shown in full under Tables
    return blocks


def gist(folder: OutputFolder) -> str:
    """One line for the table of contents and the command's stdout."""
    s = folder.summary
    try:
        if folder.section == "predict":
            setup = _d(s.get("setup"))
            modes = {_d(m).get("name"): _d(m) for m in _l(s.get("modes"))}
            parts = [f"{n} {_g(modes[n].get('frequency_Hz'))} Hz, ζ {_g(modes[n].get('zeta'), 3)}"
                     for n in ("bounce", "roll") if n in modes]
            ps = ", ".join(_bar(p) for p in _l(setup.get("mean_pressures_Pa"))[:1])
            labels = [_text(_d(c).get("label")) for c in _l(s.get("configs"))]
            compared = f"{' vs '.join(labels)} (modes of the first): " if len(labels) > 1 else ""
            return f"{compared}mass config {_text(setup.get('mass_config'))}, " \
                   f"{_text(setup.get('arrangement'))}{', ' + ps if ps else ''}: " + "; ".join(parts)
        if folder.section == "fit-free":
            t1 = _d(s.get("theory1"))
            return f"Theory 1 k_v,cyl {_sci(t1.get('k_v_cyl'))}, k_v,acc {_sci(t1.get('k_v_acc'))}"
        if folder.section == "fit-forced":
            t2, t1 = _d(s.get("theory2")), _d(s.get("theory1"))
            return (f"Theory 2 k_v {_sci(t2.get('k_v'))} (ε {_sci(t2.get('epsilon'), 3)}), "
                    f"Theory 1 k_v {_sci(t1.get('k_v'))} (ε {_sci(t1.get('epsilon'), 3)})")
        if folder.section == "diagnose":
            named = _text(s.get("named_effects")) if _l(s.get("named_effects")) else ""
            return f"outcome {_text(s.get('outcome'))}{': ' + named if named else ''}; ε " \
                   f"{_g(s.get('epsilon_before'), 3)} → {_g(s.get('epsilon_after'), 3)}"
    except (TypeError, ValueError, AttributeError, KeyError):
        pass
    return folder.command


# ---------------------------------------------------------------------------------------------------------
# Tables


def split_markdown_table(text: str) -> tuple[str, str]:
    """(caption, pipe table) of a table file written by `write_table`: the caption precedes the table."""
    lines = text.splitlines()
    first = next((i for i, ln in enumerate(lines) if ln.lstrip().startswith("|")), len(lines))
    caption = " ".join(ln.strip() for ln in lines[:first] if ln.strip())
    table = "\n".join(ln for ln in lines[first:] if ln.strip())
    return caption, table


def _cells(line: str) -> list[str]:
    line = line.strip()
    line = line[1:] if line.startswith("|") else line
    line = line[:-1] if line.endswith("|") and not line.endswith("\\|") else line
    return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line)]


def pipe_table_to_html(table: str) -> str | None:
    """A GitHub pipe table (as pandas `to_markdown` writes it) as an HTML table; None if it is not one."""
    rows = [_cells(ln) for ln in table.splitlines() if ln.strip().startswith("|")]
    if not rows:
        return None
    header, body, align = rows[0], rows[1:], [""] * len(rows[0])
    if body and all(re.fullmatch(r":?-+:?", c) for c in body[0] if c):
        align = [("right" if c.endswith(":") and not c.startswith(":") else
                  "center" if c.startswith(":") and c.endswith(":") else "left" if c.startswith(":") else "")
                 for c in body[0]]
        body = body[1:]

    def cell(tag: str, text: str, i: int) -> str:
        a = align[i] if i < len(align) else ""
        style = f' style="text-align: {a}"' if a else ""
        return f"<{tag}{style}>{html.escape(text)}</{tag}>"

    out = ['<table class="data">', "<thead><tr>" + "".join(cell("th", h, i) for i, h in enumerate(header))
           + "</tr></thead>", "<tbody>"]
    out += ["<tr>" + "".join(cell("td", c, i) for i, c in enumerate(r)) + "</tr>" for r in body]
    out.append("</tbody></table>")
    return "\n".join(out)


_NUMBER = re.compile(r"[-+−]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?( ?[–-] ?[-+]?(\d+\.?\d*)([eE][-+]?\d+)?)?")


def _cell_text(x: Any) -> str:
    if isinstance(x, float):
        return DASH if x != x else f"{x:.4g}"
    return DASH if x is None else str(x)


def df_to_html(df: pd.DataFrame) -> str:
    """A DataFrame as an HTML table: floats to 4 significant digits, numbers right-aligned."""
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in df.columns)
    rows = []
    for rec in df.itertuples(index=False, name=None):
        cells = []
        for x in rec:
            text = _cell_text(x.item() if hasattr(x, "item") else x)
            num = text == DASH or _NUMBER.fullmatch(text) is not None
            cells.append(('<td class="num">' if num else "<td>") + html.escape(text) + "</td>")
        rows.append("<tr>" + "".join(cells) + "</tr>")
    return (f'<table class="data"><thead><tr>{head}</tr></thead>\n<tbody>\n' + "\n".join(rows)
            + "\n</tbody></table>")


def csv_table_html(csv: Path, max_rows: int = MAX_TABLE_ROWS) -> str | None:
    """A CSV table as HTML; None if it cannot be read."""
    try:
        df = pd.read_csv(csv)
    except (OSError, UnicodeDecodeError, ValueError, pd.errors.ParserError, pd.errors.EmptyDataError):
        return None
    note = ""
    if len(df) > max_rows:
        note = f'<p class="note">First {max_rows} of {len(df)} rows; all are in {html.escape(csv.name)}.</p>'
        df = df.head(max_rows)
    return df_to_html(df) + note


def table_html(md: Path) -> tuple[str, str]:
    """(caption, HTML) of one `*.md` table, from its CSV twin when readable, else from the pipe table."""
    try:
        text = md.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return "", '<p class="note">(cannot read this table)</p>'
    caption, table = split_markdown_table(text)
    csv = md.with_suffix(".csv")
    body = csv_table_html(csv) if csv.is_file() else None
    if body is None:
        body = pipe_table_to_html(table)
    if body is None:  # not a table: show the text as it is
        body = f"<pre>{html.escape(text)}</pre>"
    return caption, body


def _inline(text: str) -> str:
    """Escape, then `code`, **bold**, *em*; links keep only their text (the page links nowhere)."""
    out = html.escape(text, quote=False)
    out = re.sub(r"`([^`]+)`", r"<code>\1</code>", out)
    out = re.sub(r"\*\*([^*]+)\*\*", r"<strong>\1</strong>", out)
    out = re.sub(r"(?<![\w*])\*([^*\s][^*]*)\*(?![\w*])", r"<em>\1</em>", out)
    return re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", out)


_BULLET = re.compile(r"^\s*([-*+]|\d+\.)\s+")


def markdown_to_html(text: str, heading_offset: int = 3) -> str:
    """A small Markdown subset (headings, paragraphs, lists, pipe tables, code blocks, quotes) as HTML.

    Enough for the write-ups commands put beside their results.  Raw HTML is shown as text; images
    become a note (the figures are embedded once, under Figures); links keep their text only.
    """
    out: list[str] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        ln = lines[i].rstrip()
        st = ln.strip()
        if not st:
            i += 1
        elif st.startswith("```"):
            j = i + 1
            while j < len(lines) and not lines[j].strip().startswith("```"):
                j += 1
            out.append("<pre>" + html.escape("\n".join(lines[i + 1:j])) + "</pre>")
            i = j + 1
        elif m := re.match(r"(#{1,6})\s+(.*)", st):
            level = min(6, len(m[1]) + heading_offset)
            out.append(f"<h{level}>{_inline(m[2])}</h{level}>")
            i += 1
        elif st.startswith("|"):
            j = i
            while j < len(lines) and lines[j].strip().startswith("|"):
                j += 1
            out.append(f'<div class="scroll">{pipe_table_to_html(chr(10).join(lines[i:j]))}</div>')
            i = j
        elif re.match(r"([-*+]|\d+\.)\s", st):
            tag = "ol" if st[0].isdigit() else "ul"
            items = []
            while i < len(lines) and re.match(r"\s*([-*+]|\d+\.)\s", lines[i]):
                items.append("<li>" + _inline(_BULLET.sub("", lines[i])) + "</li>")
                i += 1
            out.append(f"<{tag}>{''.join(items)}</{tag}>")
        elif st.startswith(">"):
            quote = []
            while i < len(lines) and lines[i].strip().startswith(">"):
                quote.append(lines[i].strip()[1:].strip())
                i += 1
            out.append(f"<blockquote>{_inline(' '.join(quote))}</blockquote>")
        else:
            para = []
            while i < len(lines) and lines[i].strip() and not re.match(
                    r"(#{1,6}\s|\||```|>|([-*+]|\d+\.)\s)", lines[i].strip()):
                para.append(lines[i].strip())
                i += 1
            images = [m for p_ in para for m in re.findall(r"!\[([^\]]*)\]\(([^)]*)\)", p_)]
            rest = " ".join(re.sub(r"!\[[^\]]*\]\([^)]*\)", "", p_) for p_ in para).strip()
            if rest:
                out.append(f"<p>{_inline(rest)}</p>")
            if images:
                out.append('<p class="note">Figures: ' + ", ".join(
                    f"{html.escape(a or Path(u).name)} (<code>{html.escape(Path(u).name)}</code>)"
                    for a, u in images) + " — embedded below.</p>")
    return "\n".join(out)


# ---------------------------------------------------------------------------------------------------------
# Provenance


def _command_line(argv: Any) -> str:
    if isinstance(argv, list):
        return shlex.join(str(a) for a in argv)
    return DASH if argv is None else str(argv)


def provenance_items(s: dict) -> tuple[list[tuple[str, str]], list[tuple[str, str]]]:
    """(labelled values, inputs as (file, sha256)) of a summary's provenance."""
    p = _d(s.get("provenance"))
    items: list[tuple[str, str]] = []
    if p.get("version") is not None:
        items.append(("software", f"{p.get('software', 'hiscli')} {p.get('version')}"))
    libs = [f"{k} {p[k]}" for k in ("python", "numpy", "scipy") if p.get(k) is not None]
    if libs:
        items.append(("environment", ", ".join(libs)))
    if p.get("created") is not None:
        items.append(("created", str(p["created"])))
    if "command_line" in p:
        items.append(("command line", _command_line(p.get("command_line"))))
    cfg = _d(p.get("config"))
    if cfg:
        items.append(("config", _text(cfg.get("file"))))
        items.append(("config sha256", _text(cfg.get("sha256"))))
        if cfg.get("resolved_sha256"):
            items.append(("resolved config sha256", _text(cfg.get("resolved_sha256"))))
    inputs = [(_text(_d(i).get("file")), _text(_d(i).get("sha256"))) for i in _l(p.get("inputs")) if _d(i)]
    return items, inputs


# ---------------------------------------------------------------------------------------------------------
# HTML

CSS = """
body { font: 15px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; color: #1b1f23;
       margin: 0 auto; max-width: 1180px; padding: 0 1.2em 3em; }
h1 { font-size: 1.6em; margin: 1em 0 0.2em; }
h2 { font-size: 1.35em; border-bottom: 2px solid #d0d7de; padding-bottom: 0.2em; margin-top: 2em; }
h3 { font-size: 1.15em; margin: 1.6em 0 0.3em; }
h4 { font-size: 0.95em; margin: 1.1em 0 0.3em; color: #57606a; text-transform: uppercase;
     letter-spacing: 0.04em; }
article { border: 1px solid #d0d7de; border-radius: 6px; padding: 0.2em 1.2em 1em; margin: 1.2em 0; }
code, pre, .mono { font-family: ui-monospace, SFMono-Regular, Menlo, Consolas, monospace; font-size: 0.88em; }
.meta, .path, .note, figcaption, .caption { color: #57606a; font-size: 0.9em; }
.warn { color: #9a6700; }
table.data { border-collapse: collapse; margin: 0.4em 0 0.8em; font-size: 0.86em;
             font-variant-numeric: tabular-nums; }
table.data th, table.data td { border: 1px solid #d0d7de; padding: 0.2em 0.55em; }
table.data th { background: #f6f8fa; }
table.data tbody tr:nth-child(even) { background: #fafbfc; }
table.data td.num { text-align: right; }
.scroll { overflow-x: auto; }
dl.kv { display: grid; grid-template-columns: max-content auto; gap: 0.15em 1.2em; margin: 0.3em 0; }
dl.kv dt { color: #57606a; } dl.kv dd { margin: 0; font-variant-numeric: tabular-nums; }
.figs { display: flex; flex-wrap: wrap; gap: 1em; }
.figs figure { margin: 0; max-width: 560px; flex: 1 1 420px; }
.figs img { width: 100%; height: auto; border: 1px solid #eaeef2; }
details { margin-top: 1em; } summary { cursor: pointer; color: #0969da; }
div.doc { border-left: 3px solid #d0d7de; padding: 0 1em; margin: 0.5em 0; }
blockquote { border-left: 3px solid #d0d7de; margin: 0.5em 0; padding: 0 1em; color: #57606a; }
nav ol { padding-left: 1.4em; } nav li { margin: 0.1em 0; } .gist { color: #57606a; font-size: 0.9em; }
a { color: #0969da; text-decoration: none; } a:hover { text-decoration: underline; }
"""


def _esc(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _dl(items: list[tuple[str, str]], mono: tuple[str, ...] = ()) -> str:
    rows = "".join(f"<dt>{_esc(k)}</dt>" + ('<dd class="mono">' if k in mono else "<dd>") + f"{_esc(v)}</dd>"
                   for k, v in items)
    return f'<dl class="kv">{rows}</dl>'


def png_data_uri(path: Path) -> str | None:
    """`data:image/png;base64,...` of a PNG file; None if it is unreadable or not a PNG."""
    try:
        data = path.read_bytes()
    except OSError:
        return None
    if not data.startswith(PNG_SIGNATURE):
        return None
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def _folder_html(f: OutputFolder, results_dir: Path) -> str:
    out = [f'<article id="{_esc(f.anchor)}">', f"<h3>{_esc(_title(f, results_dir))}</h3>",
           f'<p class="path">folder <code>{_esc(f.path)}</code> · command <code>{_esc(f.command)}</code></p>']
    blocks = key_results(f)
    if blocks:
        out.append("<h4>Key results</h4>")
    for b in blocks:
        if b.title and len(blocks) > 1:
            out.append(f"<p><strong>{_esc(b.title)}</strong></p>")
        if b.items:
            out.append(_dl(b.items))
        if b.table is not None and not b.table.empty:
            out.append(f'<div class="scroll">{df_to_html(b.table)}</div>')
        out += [f'<p class="warn">warning: {_esc(n)}</p>' for n in b.notes]
    tables = f.tables()
    if tables:
        out.append("<h4>Tables</h4>")
    for md in tables:
        caption, body = table_html(md)
        cap = f"{_esc(caption)} " if caption else ""
        out.append(f'<p class="caption">{cap}<code>{_esc(md.name)}</code></p>'
                   f'<div class="scroll">{body}</div>')
    for doc in f.documents():
        try:
            body = markdown_to_html(doc.read_text(encoding="utf-8"), heading_offset=3)
        except (OSError, UnicodeDecodeError):
            body = '<p class="note">(cannot read this file)</p>'
        out.append(f'<h4>Write-up</h4><details class="doc"><summary>{_esc(doc.name)}: the command\'s own '
                   f'write-up</summary><div class="doc">{body}</div></details>')
    figs = f.figures()
    if figs:
        out.append('<h4>Figures</h4><div class="figs">')
        for png in figs:
            uri = png_data_uri(png)
            if uri is None:
                out.append(f'<p class="note">{_esc(png.name)}: not a readable PNG, left out</p>')
                continue
            out.append(f'<figure><img src="{uri}" alt="{_esc(png.name)}">'
                       f"<figcaption>{_esc(png.name)}</figcaption></figure>")
        out.append("</div>")
    others = f.other_files()
    if others:
        out.append('<p class="note">Other files: ' + ", ".join(f"<code>{_esc(p.name)}</code>" for p in others)
                   + "</p>")
    items, inputs = provenance_items(f.summary)
    out.append("<details><summary>Provenance</summary>")
    if items or inputs:
        out.append(_dl(items, mono=("command line", "config sha256", "resolved config sha256")))
        if inputs:
            rows = "".join(f"<tr><td><code>{_esc(a)}</code></td><td><code>{_esc(b)}</code></td></tr>"
                           for a, b in inputs)
            out.append(f'<table class="data"><thead><tr><th>input file</th><th>sha256</th></tr></thead>'
                       f"<tbody>{rows}</tbody></table>")
    else:
        out.append('<p class="note">No provenance recorded in summary.json.</p>')
    out.append("</details></article>")
    return "\n".join(out)


def _title(f: OutputFolder, results_dir: Path) -> str:
    return f.rel if f.rel != "." else (results_dir.resolve().name or str(results_dir))


def _groups(folders: list[OutputFolder]) -> list[tuple[str, list[OutputFolder]]]:
    return [(sec, [f for f in folders if f.section == sec]) for sec in SECTIONS
            if any(f.section == sec for f in folders)]


def render_html(folders: list[OutputFolder], results_dir: Path, title: str, generated: str) -> str:
    """The self-contained page: header, table of contents, one section per command."""
    toc = ["<nav><h2>Contents</h2><ol>"]
    body = []
    for sec, fs in _groups(folders):
        toc.append(f'<li><a href="#sec-{sec}">{_esc(sec)}</a> ({len(fs)})<ol>')
        toc += [f'<li><a href="#{_esc(f.anchor)}">{_esc(_title(f, results_dir))}</a> '
                f'<span class="gist">{_esc(gist(f))}</span></li>' for f in fs]
        toc.append("</ol></li>")
        body.append(f'<section id="sec-{sec}"><h2>{_esc(sec)}</h2>')
        body += [_folder_html(f, results_dir) for f in fs]
        body.append("</section>")
    toc.append("</ol></nav>")
    header = (f"<header><h1>{_esc(title)}</h1>"
              f'<p class="meta">Generated {_esc(generated)} by hiscli {_esc(__version__)} from '
              f"<code>{_esc(results_dir)}</code>: {len(folders)} output "
              f"folder{'s' if len(folders) != 1 else ''}."
              " Tables show 4 significant digits (full precision in the CSV files); ε is Eq. 8; "
              "k_v in kg s⁻¹ m⁻⁴.</p></header>")
    return "\n".join(['<!DOCTYPE html>', '<html lang="en">', "<head>", '<meta charset="utf-8">',
                      '<meta name="viewport" content="width=device-width, initial-scale=1">',
                      f"<title>{_esc(title)}</title>", f"<style>{CSS}</style>", "</head>", "<body>",
                      header, *toc, "<main>", *body, "</main>", "</body>", "</html>", ""])


# ---------------------------------------------------------------------------------------------------------
# Markdown


class _Slugger:
    """GitHub's heading anchors: lower case, punctuation dropped, spaces to '-', repeats numbered."""

    def __init__(self):
        self.seen: dict[str, int] = {}

    def __call__(self, text: str) -> str:
        base = re.sub(r"[^\w\- ]", "", text.strip().lower()).replace(" ", "-")
        n = self.seen.get(base, 0)
        self.seen[base] = n + 1
        return base if n == 0 else f"{base}-{n}"


def _md_escape(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _md_df(df: pd.DataFrame) -> str:
    return df.map(lambda x: _md_escape(_cell_text(x))).to_markdown(index=False, disable_numparse=True)


def _md_link(path: Path, report_dir: Path) -> str:
    rel = os.path.relpath(path.resolve(), report_dir.resolve())
    return quote(Path(rel).as_posix())


def _folder_md(f: OutputFolder, results_dir: Path, report_dir: Path) -> list[str]:
    out = [f"### {_title(f, results_dir)}", "", f"Folder `{f.path}` · command `{f.command}`", ""]
    blocks = key_results(f)
    if blocks:
        out += ["**Key results**", ""]
    for b in blocks:
        if b.title and len(blocks) > 1:
            out += [f"*{b.title}*", ""]
        if b.items:
            out += [f"- {k}: {_md_escape(v)}" for k, v in b.items] + [""]
        if b.table is not None and not b.table.empty:
            out += [_md_df(b.table), ""]
        out += [f"- warning: {_md_escape(n)}" for n in b.notes] + ([""] if b.notes else [])
    tables = f.tables()
    if tables:
        out += ["**Tables**", ""]
    for md in tables:
        try:
            caption, table = split_markdown_table(md.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError):
            caption, table = "", "(cannot read this table)"
        out += [f"{caption + ' ' if caption else ''}(`{md.name}`)", "", table, ""]
    docs = f.documents()
    if docs:
        out += ["Write-up: " + ", ".join(f"[`{p.name}`]({_md_link(p, report_dir)})" for p in docs), ""]
    figs = [p for p in f.figures() if png_data_uri(p) is not None]
    if figs:
        out += ["**Figures**", ""]
        out += [f"![{p.name}]({_md_link(p, report_dir)})" + "\n" for p in figs]
    others = f.other_files()
    if others:
        out += ["Other files: " + ", ".join(f"[`{p.name}`]({_md_link(p, report_dir)})" for p in others), ""]
    items, inputs = provenance_items(f.summary)
    out += ["<details><summary>Provenance</summary>", ""]
    if items or inputs:
        out += [f"- {k}: `{v}`" if k in ("command line", "config sha256", "resolved config sha256")
                else f"- {k}: {v}" for k, v in items]
        out += [f"- input `{a}`: `{b}`" for a, b in inputs]
    else:
        out.append("No provenance recorded in summary.json.")
    out += ["", "</details>", ""]
    return out


def render_markdown(folders: list[OutputFolder], results_dir: Path, report_dir: Path, title: str,
                    generated: str) -> str:
    """The Markdown twin: the same sections; figures linked relative to `report_dir`."""
    slug = _Slugger()
    slug(title)
    slug("Contents")
    toc, body = [], []
    for sec, fs in _groups(folders):
        toc.append(f"- [{sec}](#{slug(sec)}) ({len(fs)})")
        body += [f"## {sec}", ""]
        for f in fs:
            toc.append(f"  - [{_title(f, results_dir)}](#{slug(_title(f, results_dir))}) — {gist(f)}")
            body += _folder_md(f, results_dir, report_dir)
    n = len(folders)
    head = [f"# {title}", "",
            f"Generated {generated} by hiscli {__version__} from `{results_dir}`: {n} output folder"
            f"{'s' if n != 1 else ''}. Figures are linked from the results folders (relative paths); "
            "report.html holds the same report with every figure embedded.", "", "## Contents", ""]
    return "\n".join(head + toc + [""] + body).rstrip() + "\n"


# ---------------------------------------------------------------------------------------------------------
# Entry point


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
    title = title or f"HIS results: {results_dir.resolve().name or results_dir}"
    generated = generated or _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    return (render_html(folders, results_dir, title, generated),
            render_markdown(folders, results_dir, report_dir, title, generated))
