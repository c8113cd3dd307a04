"""`his study`: a design of points (grid or random) over config keys, each a predict or campaign task."""

from __future__ import annotations

from pathlib import Path

import click

from hiscli.cli.common import echo, figures_option, out_option, output_folder, progress_bar
from hiscli.output.folders import atomic_output, check_target
from hiscli.output.provenance import provenance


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
    from hiscli.output.style import save
    from hiscli.plots.study import study_figures
    from hiscli.study.engine import open_engine
    from hiscli.study.results import Design, StudyResult
    from hiscli.study.run import describe_axes, execute, prepare, statistics
    from hiscli.study.store import PointStore, work_folder

    prep = prepare(study_file)
    out = output_folder(out, "study", study_file.stem)
    check_target(out, force)
    with open_engine(serial, scheduler, str(scheduler_file) if scheduler_file else None, workers) as engine, \
            progress_bar("study", len(prep.design.points), unit="point") as bar:
        res = execute(prep, engine, out, bar)
    table = res.table
    name = prep.study.name or study_file.stem
    with atomic_output(out, force) as tmp:
        table.to_parquet(tmp / "table.parquet", index=False)
        table.to_csv(tmp / "table.csv", index=False)
        written = {}
        for stem, fig in (study_figures(table, prep.design, name) if figures else {}).items():
            save(fig, tmp / stem)
            written[stem] = f"{stem}.png"
        failures = table[table.status != "ok"]
        StudyResult(
            study=name, points=int(len(table)), failed=res.failed, table="table.parquet",
            table_csv="table.csv", engine=res.engine, workers=res.workers, computed=res.computed,
            cached=res.cached, seconds=res.seconds, task=prep.task,
            design=Design(kind=prep.design.kind, axes=describe_axes(prep.design), seed=prep.study.seed,
                          chunk=prep.study.chunk),
            setup=prep.setup, statistics=statistics(table) if prep.design.kind != "grid" else None,
            failures=[{"point": int(r.point), "error": r.error} for r in failures.head(100).itertuples()],
            figures=written, provenance=provenance(study_file, [prep.config], prep.base),
        ).write(tmp / "summary.json")
    PointStore(work_folder(out)).remove()  # the study is whole: its point cache has done its job
    echo(f"his study: {name}: {len(table)} points ({res.failed} failed; {res.computed} computed, "
         f"{res.cached} cached) on {res.engine} in {res.seconds:.1f} s -> {out}")
    for r in failures.head(5).itertuples():
        echo(f"  point {r.point} failed: {r.error}")
