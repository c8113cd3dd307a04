"""Run a study: validate it, make its points, evaluate those not cached, and write the output folder.

The client alone touches files.  Points are batched into chunks (the study's `chunk`, fixed by the
study, not by the number of workers) so each task amortises its overhead over many points.
"""

from __future__ import annotations

import copy
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from pydantic import ValidationError

from hiscli.config import config_to_si_dict
from hiscli.config.load import read_yaml, validate
from hiscli.config.schema import RigConfig
from hiscli.errors import InputError
from hiscli.study.design import SETUP_KEYS, Design, build_design, to_si
from hiscli.study.engine import Engine, Shared
from hiscli.study.spec import Range, Study, load_study
from hiscli.study.store import PointStore, code_fingerprint, digest, point_key, work_folder
from hiscli.study.tasks import run_chunk, set_path
from hiscli.units import parse_quantity

log = logging.getLogger("hiscli")


@dataclass
class Prepared:
    study: Study
    source: str
    config: Path
    base: dict  # the base config, resolved to SI (plain JSON types)
    setup: dict
    task: dict  # the task's options in SI
    design: Design
    common: str  # digest of what every point shares


@dataclass
class StudyResult:
    prepared: Prepared
    table: pd.DataFrame
    engine: str
    workers: int
    computed: int
    cached: int
    seconds: float

    @property
    def failed(self) -> int:
        return int((self.table.status != "ok").sum())


def prepare(path: Path) -> Prepared:
    """Everything a run needs, with every study-file error raised before any work."""
    study, config = load_study(path)
    src = str(path)
    raw = read_yaml(config)
    for k, v in study.set.items():
        set_path(raw, k, v)
    base_cfg = validate(raw, f"{src}: set" if study.set else str(config))
    base = config_to_si_dict(base_cfg)
    setup = _setup(study, base_cfg, src)
    task = _task(study, src)
    for key, first in _first_values(study):
        _check_key(base, key, first, setup, src)
    design = build_design(study, src)
    common = digest([code_fingerprint(), task, base, setup])
    for p in design.points:
        p["key"] = point_key(common, p)
    return Prepared(study, src, config, base, setup, task, design, common)


def _setup(study: Study, cfg: RigConfig, src: str) -> dict:
    s = study.setup
    if s.mass_config is not None and s.mass_config not in cfg.mass_configs:
        raise InputError(f"{src}: setup.mass_config",
                         f"{s.mass_config} is not a mass config of the rig (has {sorted(cfg.mass_configs)})")
    out = {"mass_config": s.mass_config, "arrangement": s.arrangement, "pressure": None}
    if s.pressure is not None:
        try:
            out["pressure"] = parse_quantity(s.pressure, "pressure")
        except ValueError as exc:
            raise InputError(f"{src}: setup.pressure", str(exc)) from None
    return out


def _task(study: Study, src: str) -> dict:
    t = study.task
    if t.kind == "predict":
        f = _quantity(t.fmax, "frequency", f"{src}: task.fmax")
        if not 0 < f <= 1000:
            raise InputError(f"{src}: task.fmax", "must be in (0, 1000] Hz")
        return {"kind": "predict", "fmax_Hz": f, "frequencies": t.frequencies}
    from hiscli.study.campaign import resolve_campaign

    return resolve_campaign(t, src)


def _quantity(v, dim: str, where: str) -> float:
    try:
        return parse_quantity(v, dim)
    except ValueError as exc:
        raise InputError(where, str(exc)) from None


def _first_values(study: Study):
    d = study.design
    if d.grid is not None:
        for k, v in d.grid.items():
            yield f"grid.{k}", (v.start if isinstance(v, Range) else v[0])
    else:
        for k, dist in d.random.parameters.items():
            yield f"random.parameters.{k}", getattr(dist, {"normal": "mean", "lognormal": "median",
                                                           "uniform": "low"}[dist.distribution])


def _check_key(base: dict, where: str, first, setup: dict, src: str) -> None:
    """A design key must name a config key (or setup.*) and take the dimension of its first value.

    Values the validator refuses for their size are not errors of the study file: their points fail."""
    key = where.split(".", 1)[1] if where.startswith("grid.") else where.split(".", 2)[2]
    loc = f"{src}: design.{where}"
    if key.startswith("setup."):
        if key not in SETUP_KEYS:
            raise InputError(loc, f"unknown setup key (expected one of {', '.join(SETUP_KEYS)})")
        if setup[key.split(".")[1]] is not None:
            raise InputError(loc, f"{key} is given in setup too")
        return
    if key == "hydraulics.mean_pressure" and setup["pressure"] is not None:
        raise InputError(loc, "setup.pressure would override it: drop setup.pressure")
    data = copy.deepcopy(base)
    try:
        set_path(data, key, first)
        RigConfig.model_validate(data)
    except InputError as exc:
        raise InputError(loc, exc.what) from None
    except ValidationError as err:
        for e in err.errors():
            if ".".join(map(str, e["loc"])).replace(".valve.", ".").replace(".pipe.", ".").replace(
                    ".hose.", ".") != key and e["type"] != "extra_forbidden":
                continue
            msg = e["msg"]
            if e["type"] == "extra_forbidden":
                raise InputError(loc, "unknown config key") from None
            if any(s in msg for s in ("expected units compatible", "cannot read", "expected a number",
                                      "not a plain quantity")) or e["type"].endswith("_type"):
                raise InputError(loc, msg.removeprefix("Value error, ")) from None


def execute(prep: Prepared, engine: Engine, out: Path, progress=None) -> StudyResult:
    """Evaluate the points missing from the cache; returns the whole table (cached and new)."""
    t0 = time.perf_counter()
    store = PointStore(work_folder(out))
    points = prep.design.points
    todo = [p for p in points if p["key"] not in store]
    cached = len(points) - len(todo)
    lost: dict[str, str] = {}  # points of chunks that crashed on a worker (not cached)
    chunk = prep.study.chunk
    jobs = [(i, (prep.task["kind"], Shared("base"), prep.common[:16], prep.setup, prep.task,
                 [{k: p[k] for k in ("index", "values", "seed", "key")} for p in todo[i:i + chunk]]))
            for i in range(0, len(todo), chunk)]
    sizes = {i: len(a[-1]) for i, a in jobs}
    engine.share("base", prep.base)
    failed = sum(1 for p in points if p["key"] in store and "error" in store.results[p["key"]])
    done = cached
    if progress is not None:
        progress.reset(total=len(points))
        progress.update(cached)
    try:
        for tag, res in engine.run(run_chunk, jobs):
            if isinstance(res, Exception):
                for p in todo[tag:tag + sizes[tag]]:
                    lost[p["key"]] = f"the chunk failed on its worker: {type(res).__name__}: {res}"
                n_new, n_fail = sizes[tag], sizes[tag]
            else:
                store.add_many(res)
                n_new, n_fail = len(res), sum("error" in r for _, _, r in res)
            done += n_new
            failed += n_fail
            if progress is not None:
                progress.set_postfix_str(f"done {done}, failed {failed}, left {len(points) - done}",
                                         refresh=False)
                progress.update(n_new)
    finally:
        store.close()
    results = {**store.results, **{k: {"error": v} for k, v in lost.items()}}
    table = make_table(prep.design, results)
    return StudyResult(prep, table, engine.name, engine.workers, store.computed, cached,
                       time.perf_counter() - t0)


def make_table(design: Design, results: dict[str, dict]) -> pd.DataFrame:
    """One row per point: index, the design values (SI), status, error, then the outputs."""
    outputs = next((r["outputs"] for r in results.values() if "outputs" in r), {})
    rows = []
    for p in design.points:
        r = results[p["key"]]
        row = {"point": p["index"], **p["values"], "status": "ok" if "outputs" in r else "failed",
               "error": r.get("error", "")}
        row.update({k: np.nan for k in outputs})
        row.update(r.get("outputs", {}))
        rows.append(row)
    df = pd.DataFrame(rows)
    for a in design.axes:  # a column of words stays words (an arrangement), never mixed types
        if df[a.key].map(lambda v: isinstance(v, str)).any():
            df[a.key] = df[a.key].astype(str)
    return df


def statistics(table: pd.DataFrame) -> dict:
    """Mean, standard deviation and the 2.5/50/97.5 % points of each mode's ω_n, f and ζ (ok points)."""
    ok = table[table.status == "ok"]
    out = {}
    for col in [c for c in ok.columns if c.endswith(("_omega_n_rad_s", "_frequency_Hz", "_zeta"))]:
        v = ok[col].to_numpy(float)
        v = v[np.isfinite(v)]
        if v.size:
            lo, med, hi = np.percentile(v, [2.5, 50, 97.5])
            out[col] = {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
                        "p2.5": float(lo), "median": float(med), "p97.5": float(hi), "n": int(v.size)}
    return out


def describe_axes(design: Design) -> list[dict]:
    return [{"key": a.key, "unit": a.unit or "SI", "SI_per_unit": a.factor,
             **({"values_SI": list(a.values)} if a.values is not None else {})} for a in design.axes]


__all__ = ["prepare", "execute", "make_table", "statistics", "describe_axes", "to_si", "StudyResult"]
