"""`his report`: one self-contained HTML page (and a Markdown twin) for a whole results tree."""

from __future__ import annotations

from pathlib import Path

import click

from hiscli.cli.common import echo, output_folder
from hiscli.output.folders import check_target
from hiscli.report.html import find_output_folders, gist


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
    from hiscli.api import report
    from hiscli.api.reporting import refuse_to_replace_results

    out = output_folder(out, "report", results_dir.resolve().name)
    find_output_folders(results_dir, exclude=[out])  # bad input before any work
    check_target(out, force)
    refuse_to_replace_results(out, results_dir)
    result = report(results_dir, out=out, title=title)
    result.write(out, force=force)
    folders = result.work.folders
    n_figs = sum(len(f.figures()) for f in folders)
    echo(f"his report: {len(folders)} output folder(s) from {results_dir} -> {out}")
    width = max(len(f.rel) for f in folders)
    for f in folders:
        echo(f"  {f.section:<10} {f.rel:<{width}}  {gist(f)}")
    size = len(result.work.html.encode()) / 1e6
    echo(f"report.html ({size:.2f} MB, {n_figs} figure(s) embedded), report.md")
