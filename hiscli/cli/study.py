"""`his study`: a design of points (grid or random) over config keys, each a predict or campaign task."""

from __future__ import annotations

from pathlib import Path

import click

from hiscli.cli.common import echo, figures_option, out_option, output_folder, progress_bar
from hiscli.output.folders import check_target


@click.command("study")
@click.argument("study_file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Run on an existing dask cluster (tcp://host:8786).")
@click.option("--scheduler-file", "scheduler_file", default=None, type=click.Path(path_type=Path),
              help="Run on the dask cluster this scheduler file names (dask-jobqueue, dask-mpi).")
@click.option("--serial", is_flag=True, help="Run in this process (tests, debugging).")
@click.option("--workers", type=click.IntRange(1, 1024), default=None,
              help="Worker processes of the local cluster (default: one per core).")
@figures_option
@out_option("study", "<study file name>", note=" (give it to resume a killed study: the point cache is "
                                               "kept beside it)")
def command(study_file, scheduler, scheduler_file, serial, workers, figures, out, force):
    """Run a study: every point of a design through `predict` (modes, peaks, quasi-static stiffness) or
    `campaign` (virtual rig, fit-free, fit-forced, diagnose).

    Writes table.parquet and table.csv (one row per point: its values in SI, status, error, results),
    summary.json (points, failed, table, engine) and figures unless --no-figures (a design map of roll
    f_n and ζ over two grid keys, or histograms for a random design).  Points are cached in .OUT.study/
    beside the output folder until the study completes, so a killed study resumes where it stopped.  Runs
    on a dask LocalCluster unless --serial, --scheduler or --scheduler-file says otherwise.  Without
    --out the results go to a new runs/study-<study file name>-<time>.

    \b
    Examples:
      his study configs/studies/roll-map.yaml --out results/study/roll-map
      his study configs/studies/roll-map.yaml --scheduler tcp://scheduler-host:8786 --out runs/roll-map
    """
    from hiscli.api import study
    from hiscli.study.run import prepare

    prepare(study_file)  # a bad study file before the output folder is looked at
    out = output_folder(out, "study", study_file.stem)
    check_target(out, force)
    with progress_bar("study", 1, unit="point") as bar:
        result = study(study_file, out=out, serial=serial, scheduler=scheduler, scheduler_file=scheduler_file,
                       workers=workers, progress=bar)
    result.write(out, force=force, figures=figures)
    r = result
    echo(f"his study: {r.study}: {r.points} points ({r.failed} failed; {r.computed} computed, "
         f"{r.cached} cached) on {r.engine} in {r.seconds:.1f} s -> {out}")
    for f in result.work.failures.head(5).itertuples():
        echo(f"  point {f.point} failed: {f.error}")
