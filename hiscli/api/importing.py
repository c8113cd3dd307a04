"""`import_recordings`: acquisition files (CSV, TDMS, UFF-58, MDF) -> a rig recording, by an import map."""

from __future__ import annotations

import os
from pathlib import Path

from hiscli.errors import InputError
from hiscli.io.results import ImportResult, MapRef
from hiscli.output.provenance import provenance, sha256_file
from hiscli.results import InputRef


def sidecars(out: Path) -> tuple[Path, Path]:
    """(<out>.import.json, <out>.segmentation.png) beside the recording."""
    return out.with_name(out.name + ".import.json"), out.with_name(out.name + ".segmentation.png")


def check_target(out: Path, force: bool) -> None:
    """An .h5 recording, not replaced (nor its sidecars) without `force`."""
    if out.suffix not in (".h5", ".hdf5"):
        raise InputError(str(out), "the recording must be an .h5 file")
    if any(p.exists() for p in (out, *sidecars(out))) and not force:
        raise InputError(str(out), "exists (use --force to replace it)")


def import_recordings(map_path, sources, *, config=None, overrides=()) -> ImportResult:
    """Acquisition files, joined in the order given, into a recording by the import map `map_path` (`his
    import`): the events or steps found, the data checked (`result.checks`; `result.work` is the
    in-memory import, its `.recording` the recording).  `config` (else the map's `config:` key) checks the
    map's setup.  `.write(path)` writes the recording (.h5) with <path>.import.json and
    <path>.segmentation.png beside it, all or none."""
    from hiscli.io.importer import run_import
    from hiscli.io.importmap import check_setup, load_map

    map_path, sources = Path(map_path), [Path(p) for p in sources]
    m = load_map(map_path, overrides)
    if config is not None or m.config is not None:
        check_setup(m, config if config is not None else map_path.parent / m.config, str(map_path))
    res = run_import(m, sources, str(map_path))
    result = ImportResult.from_import(
        res, MapRef(file=str(map_path), sha256=sha256_file(map_path), overrides=list(overrides)),
        [InputRef(file=str(p), sha256=sha256_file(p)) for p in sources], None, provenance(None, sources))
    result._work = res
    result._save = lambda out, force: _save(result, Path(out), force)
    return result


def _save(result: ImportResult, out: Path, force: bool) -> None:
    from hiscli.io.recording import write_recording
    from hiscli.plots.segmentation import plot_segmentation

    check_target(out, force)
    js, png = sidecars(out)
    for p in result.sources:
        if Path(p.file).resolve() in (out.resolve(), js.resolve(), png.resolve()):
            raise InputError(str(p.file), "is also the output")
    out.parent.mkdir(parents=True, exist_ok=True)
    tag = f".tmp-{os.getpid()}"
    tmp = [p.with_name(f".{p.name}{tag}") for p in (out, js, png)]
    result.recording = str(out)
    try:
        write_recording(result.work.recording, tmp[0])
        result.write(tmp[1])
        fig = plot_segmentation(result.work)
        fig.savefig(tmp[2], dpi=110, format="png")
        import matplotlib.pyplot as plt

        plt.close(fig)
        for t, p in zip(tmp, (out, js, png), strict=True):
            os.replace(t, p)
    finally:
        for t in tmp:
            t.unlink(missing_ok=True)
