"""`report`: one self-contained HTML page (and a Markdown twin) for a whole results tree."""

from __future__ import annotations

from pathlib import Path

from hiscli.errors import InputError
from hiscli.output.provenance import provenance
from hiscli.report.results import GatheredFolder, ReportResult
from hiscli.results import Result


def report(results_dir, *, out=None, title: str | None = None) -> ReportResult:
    """Gather every output folder (a folder holding a summary.json) under `results_dir` into report.html
    and report.md (`his report`).  `out` is the folder it will be written to (skipped when gathering;
    figures in report.md are linked relative to it; default a fresh runs/report-<name>-<time>).  The
    result's `.work` holds the folders and both texts; `.write(folder)` writes what the CLI writes."""
    from types import SimpleNamespace

    from hiscli.output.folders import fresh_folder
    from hiscli.report.html import build_report, find_output_folders

    results_dir = Path(results_dir)
    out = Path(out) if out is not None else fresh_folder("report", results_dir.resolve().name)
    folders = find_output_folders(results_dir, exclude=[out])  # bad input before any work
    refuse_to_replace_results(out, results_dir)
    html_text, md_text = build_report(results_dir, out, folders=folders, title=title)
    result = ReportResult(results_dir=str(results_dir),
                          folders=[GatheredFolder(path=f.rel, command=f.command) for f in folders],
                          files=["report.html", "report.md"],
                          provenance=provenance(None, [f.path / "summary.json" for f in folders]))
    result._work = SimpleNamespace(folders=folders, html=html_text, markdown=md_text)

    def files(tmp: Path, folder: Path, figures: bool) -> None:
        refuse_to_replace_results(folder, results_dir)
        (tmp / "report.html").write_text(html_text, encoding="utf-8")
        (tmp / "report.md").write_text(md_text, encoding="utf-8")

    result._files = files
    return result


def refuse_to_replace_results(out: Path, results_dir: Path) -> None:
    """--force replaces the report folder only: never the results, nor a folder holding results."""
    o, r = out.resolve(), results_dir.resolve()
    if o == r or o in r.parents:
        raise InputError("--out", f"{out} would replace the results folder {results_dir} itself")
    if out.is_dir():
        for summary in out.rglob("summary.json"):
            try:
                command = Result.load(summary).command
            except (InputError, ValueError):  # a corrupt file, or one of another shape (ValidationError)
                command = None
            if command != "report":
                raise InputError(str(out), f"holds results ({summary}), not a report: choose another --out")
