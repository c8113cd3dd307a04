"""`his report`: one self-contained HTML page (and a Markdown twin) for a whole results tree."""

from __future__ import annotations

from pathlib import Path

import click

from hiscli.cli.common import echo, output_folder
from hiscli.errors import InputError
from hiscli.output.folders import atomic_output, check_target
from hiscli.output.provenance import provenance
from hiscli.report.html import build_report, find_output_folders, gist
from hiscli.report.results import GatheredFolder, ReportResult
from hiscli.results import Result


@click.command("report")
@click.argument("results_dir", type=click.Path(path_type=Path))
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Output folder.  [default: a new runs/report-<RESULTS_DIR name>-<time>]")
@click.option("--force", is_flag=True, help="Replace the output folder if it exists (that folder only).")
@click.option("--title", default=None,
              help="Title of the page (default: the rig config(s), what the tree holds, and its folder).")
def command(results_dir, out, force, title):
    """Gather every output folder under RESULTS_DIR into one report.

    Every folder holding a summary.json is an output folder (the report folder itself and hidden
    folders are skipped).  They are grouped by command in workflow order: predict, fit-free,
    fit-forced, diagnose, others.  Each shows its key results, its tables (*.md, rendered from the CSV
    beside them), its figures (*.png) and its provenance.

    Writes report.html (self-contained: CSS inline, figures embedded as compressed PNG, no JavaScript, no
    links out), report.md (the same in Markdown; figures are linked by their path relative to the
    report folder, so keep it beside the results tree) and summary.json.

    \b
    Examples:
      his report results
      his report results --out runs/report --force
      his report results/fit-forced --title "Forced vibration, nominal campaign"
    """
    out = output_folder(out, "report", results_dir.resolve().name)
    folders = find_output_folders(results_dir, exclude=[out])  # bad input before any work
    check_target(out, force)
    _refuse_to_replace_results(out, results_dir)
    html_text, md_text = build_report(results_dir, out, folders=folders, title=title)
    n_figs = sum(len(f.figures()) for f in folders)
    with atomic_output(out, force) as tmp:
        (tmp / "report.html").write_text(html_text, encoding="utf-8")
        (tmp / "report.md").write_text(md_text, encoding="utf-8")
        ReportResult(results_dir=str(results_dir),
                     folders=[GatheredFolder(path=f.rel, command=f.command) for f in folders],
                     files=["report.html", "report.md"],
                     provenance=provenance(None, [f.path / "summary.json" for f in folders]),
                     ).write(tmp / "summary.json")
    echo(f"his report: {len(folders)} output folder(s) from {results_dir} -> {out}")
    width = max(len(f.rel) for f in folders)
    for f in folders:
        echo(f"  {f.section:<10} {f.rel:<{width}}  {gist(f)}")
    echo(f"report.html ({len(html_text.encode()) / 1e6:.2f} MB, {n_figs} figure(s) embedded), report.md")


def _refuse_to_replace_results(out: Path, results_dir: Path) -> None:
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
