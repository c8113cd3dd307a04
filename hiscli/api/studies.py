"""`study`: a design of points (grid or random) over config keys, each a predict or campaign task."""

from __future__ import annotations

from pathlib import Path

from hiscli.output.provenance import provenance
from hiscli.study.results import StudyResult


def study(study_file, *, out=None, serial: bool = False, scheduler: str | None = None,
          scheduler_file=None, workers: int | None = None, progress=None) -> StudyResult:
    """Run a study file (`his study`) on a dask LocalCluster, unless `serial` (this process), `scheduler` or
    `scheduler_file` says otherwise.  `out` is the folder it will be written to: its point cache is kept
    beside it (`.OUT.study/`) until `write`, so a killed study resumes (default: a fresh
    runs/study-<file>-<time>).  `progress` is a tqdm-like bar.  The result's `.work` holds the table; its
    `.write(folder)` writes what the CLI writes and drops the point cache."""
    from types import SimpleNamespace

    from hiscli.output.folders import fresh_folder
    from hiscli.study.engine import open_engine
    from hiscli.study.results import Design
    from hiscli.study.run import describe_axes, execute, prepare, statistics

    study_file = Path(study_file)
    prep = prepare(study_file)
    cache_of = Path(out) if out is not None else fresh_folder("study", study_file.stem)
    with open_engine(serial, scheduler, str(scheduler_file) if scheduler_file else None, workers) as engine:
        res = execute(prep, engine, cache_of, progress)
    table = res.table
    name = prep.study.name or study_file.stem
    failures = table[table.status != "ok"]
    result = StudyResult(
        study=name, points=int(len(table)), failed=res.failed, table="table.parquet",
        table_csv="table.csv", engine=res.engine, workers=res.workers, computed=res.computed,
        cached=res.cached, seconds=res.seconds, task=prep.task,
        design=Design(kind=prep.design.kind, axes=describe_axes(prep.design), seed=prep.study.seed,
                      chunk=prep.study.chunk),
        setup=prep.setup, statistics=statistics(table) if prep.design.kind != "grid" else None,
        failures=[{"point": int(r.point), "error": r.error} for r in failures.head(100).itertuples()],
        figures={}, provenance=provenance(study_file, [prep.config], prep.base))
    result._work = SimpleNamespace(table=table, failures=failures, name=name)

    def files(tmp: Path, folder: Path, figures: bool) -> None:
        from hiscli.output.style import save
        from hiscli.plots.study import study_figures

        table.to_parquet(tmp / "table.parquet", index=False)
        table.to_csv(tmp / "table.csv", index=False)
        written = {}
        for stem, fig in (study_figures(table, prep.design, name) if figures else {}).items():
            save(fig, tmp / stem)
            written[stem] = f"{stem}.png"
        result.figures = written

    result._files = files
    result._cache = cache_of
    return result
