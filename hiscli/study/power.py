r"""The power study of `his diagnose` as a study: classes of virtual-rig campaigns with hidden truths, each
campaign a point that is simulated, diagnosed and scored on a worker (`benchmarks/diagnose_power.py`).

The study file (YAML, strict) names the base config, the test programme of every campaign, how strengths
are set, the plug-ins (channel post-processing that only the study holds, such as effects outside the
library) and the classes:

- `single`: each effect of `strengths.effects` alone at each of `levels`;
- `control`: nominal campaigns (no effect);
- `pairs`: two effects together, each at its moderate strength;
- `damped_mount`: the top mount at moderate stiffness with viscous damping c = η k/ω at `loss`, `at`;
- `outside`: a plug-in's effect (its module's `OUTSIDE[name] = (function, kwargs, (channel, band))`) applied
  to every recording's channels;
- `gain`, `delay`: an instrument fault on one channel drawn from `channels`, of a size drawn uniformly from
  `magnitude` (a gain error of either sign, or a delay), applied as `diagnosis.instruments.inject_fault`;
- `recalibration`: each of `keys` (declared `uncertain:`; `up` or `down`) wrong at each of `levels` in the
  truth (as `--set` makes it), not in the diagnosis' config; `sprung_sensor_offset`: the true offset;
- `outside_laws`: a plug-in's law (`LAWS[name] = (factory, effect)`, on the rig's `RigLaw` hooks), each
  parameter a value or (family, level, factor): factor × the family's parameter at that level;
- `gas_loss`: one of `circuits`' gas volume changed by each of `changes`; `error_plus_effect`: each of
  `errors` (key, effect), both at moderate strength.

Strength (as in issue 11): an effect's parameter (a wrong value: towards its declared bound, where it stops)
is set, by bisection on the frequency-domain model at the sweeps' drive amplitude, so that RMS_sweeps(Δ|T|/σ)
equals the level (σ: the measurement noise of |T| from the harmonic fits of `noise_reference`'s sweeps).

Seeds: case k of class c takes SeedSequence(seed, spawn_key=(crc32(c), k)); each recording's noise and
pushes take a child of that, and a case's drawn fault (channel, size) comes from its own seed too: a case's
numbers depend only on the study file, its class and its index, on any number of workers.  A point's result
is stored under the hash of the code, the task and the case (`study.store.PointStore`): a study resumes.

The task returns the outcome, the names and fitted values, the remainder, the held-out reduced χ², the exit
code `his diagnose` would give (1, an internal error, must never happen on valid data), seconds, the score.
"""

from __future__ import annotations

import logging
import tempfile
import time
import traceback
import types
import zlib
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from hiscli.config.uncertain import OFFSET_KEY
from hiscli.config.uncertain import values as uncertain_values
from hiscli.diagnosis.recalibration import effect_of
from hiscli.errors import InputError
from hiscli.study.results import PowerCase

log = logging.getLogger("hiscli")

CHANNELS = ("wheel_left", "wheel_right", "sprung_left", "sprung_right")
KINDS = ("single", "control", "pairs", "damped_mount", "outside", "gain", "delay", "recalibration",
         "outside_laws", "gas_loss", "error_plus_effect")
STATED_OFFSET = 0.6  # m: the sprung accelerometers' offset the recordings state (the virtual rig's default)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Programme(_Strict):
    """Each campaign's recordings (default: the layout of rig_data/)."""

    free_decay_mass_configs: list[int] = [1, 2, 3]
    free_decay_pressure: float | str = "10 bar"
    sweep_mass_config: int = 4
    sweep_pressures: list[float | str] = ["15 bar", "20 bar", "25 bar"]
    sweep_arrangements: list[Literal["anti-oppositional", "anti-synchronous"]] = [
        "anti-oppositional", "anti-synchronous"]
    f_start: float | str = "0.5 Hz"
    f_stop: float | str = "20 Hz"
    f_step: float | str = "0.25 Hz"


class Family(_Strict):
    """An effect's strength along one parameter, from where it is absent to a strong end (log scale)."""

    param: str
    absent: float
    strong: float
    log: bool = False
    fixed: dict[str, float] = {}
    tied: dict[str, float] = {}  # further parameters at factor × param


class Strengths(_Strict):
    levels: dict[str, Annotated[float, Field(gt=0)]] = {"weak": 1.5, "moderate": 4.0, "strong": 10.0}
    effects: dict[str, Family] = {}


class ClassSpec(_Strict):
    kind: Literal["single", "control", "pairs", "damped_mount", "outside", "gain", "delay", "recalibration",
                  "outside_laws", "gas_loss", "error_plus_effect"]
    seeds: Annotated[int, Field(ge=0)] = 4  # single, recalibration, gas_loss: per truth and level;
    # outside_laws, error_plus_effect: per law, per pair; the others: per class
    target: str = ""  # what counts as right, as issue 11 states it (printed with the report)
    levels: list[str] = ["moderate"]  # single
    effects: list[str] = []  # single (default: all of strengths.effects), outside (the plug-in's names)
    pairs: list[tuple[str, str]] = []  # pairs
    loss: float = 0.1  # damped_mount: η at `at`
    at: float | str = "10 Hz"
    plugin: str | None = None  # outside: the module (a file named in `plugins`)
    channels: list[str] = list(CHANNELS)  # gain, delay
    magnitude: tuple[float | str, float | str] = (0.02, 0.05)  # gain: |g − 1|; delay: seconds
    pressures: bool = False  # the sweeps also record pressure_A, pressure_B (further outputs of diagnose)
    lookalikes: list[str] = []  # single: effects the truth must be told apart from (scored as `told_apart`)
    keys: dict[str, Literal["up", "down"]] = {}  # recalibration: the wrong values and their direction
    laws: dict[str, dict[str, tuple[str, str, float] | float]] = {}  # outside_laws (the docstring's)
    circuits: list[str] = ["A", "B"]  # gas_loss
    changes: list[float] = [-0.3, -0.5]  # gas_loss: relative change of the circuit's gas volume
    errors: list[tuple[str, str]] = []  # error_plus_effect: (key, effect), each at moderate strength


class PowerStudy(_Strict):
    name: str = "power study"
    config: str
    noise_reference: str
    plugins: list[str] = []
    seed: Annotated[int, Field(ge=0)] = 0
    fs: float | str = "200 Hz"
    noise: Annotated[float, Field(ge=0)] = 0.02  # m/s², accelerometer noise per channel
    programme: Programme = Programme()
    strengths: Strengths = Strengths()
    classes: dict[str, ClassSpec]


# --- the study file --------------------------------------------------------------------------------
def _si(v, dim: str, where: str) -> float:
    from hiscli.units import parse_quantity

    try:
        return float(parse_quantity(v, dim))
    except ValueError as exc:
        raise InputError(where, str(exc)) from None


def load_power_study(path: str | Path) -> tuple[PowerStudy, dict]:
    """The study and what every task shares (`task`): base config (SI), programme in SI, plug-in sources."""
    from hiscli.config import config_to_si_dict, load_config
    from hiscli.config.load import read_yaml

    path = Path(path)
    try:
        study = PowerStudy.model_validate(read_yaml(path))
    except ValidationError as err:
        e = err.errors()[0]
        raise InputError(f"{path}: {'.'.join(map(str, e['loc'])) or '(top level)'}",
                         e["msg"].removeprefix("Value error, ")) from None
    rel = path.parent
    cfg = load_config(rel / study.config)
    plugins = {}
    for p in study.plugins:
        f = rel / p
        if not f.is_file():
            raise InputError(f"{path}: plugins", f"no such file {str(f)!r}")
        plugins[f.stem] = f.read_text(encoding="utf-8")
    pr = study.programme
    w = f"{path}: programme"
    task = {
        "base": config_to_si_dict(cfg),
        "fs_Hz": _si(study.fs, "frequency", f"{path}: fs"), "noise_m_s2": study.noise,
        "free_decay_mass_configs": pr.free_decay_mass_configs,
        "free_decay_pressure_Pa": _si(pr.free_decay_pressure, "pressure", w),
        "sweep_mass_config": pr.sweep_mass_config,
        "sweeps": [(a, _si(p, "pressure", w)) for a in pr.sweep_arrangements for p in pr.sweep_pressures],
        "f_Hz": [_si(pr.f_start, "frequency", w), _si(pr.f_stop, "frequency", w),
                 _si(pr.f_step, "frequency", w)],
        "plugins": plugins,
    }
    known, declared = set(study.strengths.effects), {u.key for u in uncertain_values(cfg)}
    for name, c in study.classes.items():
        where = f"{path}: classes.{name}"
        bad = [e for e in (*(c.effects if c.kind == "single" else []), *(x for p in c.pairs for x in p),
                           *(e for _, e in c.errors), *law_families(c)) if e not in known]
        if bad:
            raise InputError(where, f"{bad[0]!r} is not in strengths.effects ({', '.join(sorted(known))})")
        if c.kind in ("single", "recalibration") and set(c.levels) - set(study.strengths.levels):
            raise InputError(f"{where}.levels", f"unknown level (have {', '.join(study.strengths.levels)})")
        if c.kind in ("outside", "outside_laws") and (c.plugin not in plugins or not (c.effects or c.laws)):
            raise InputError(where, f"{c.kind} needs a plugin named in plugins and its effects or laws")
        if c.kind in ("gain", "delay") and set(c.channels) - set(CHANNELS):
            raise InputError(f"{where}.channels", f"channels are {', '.join(CHANNELS)}")
        bad = {*c.keys, *(k for k, _ in c.errors), *(gas_key(x) for x in c.circuits if c.kind == "gas_loss")}
        if bad - declared:
            raise InputError(where, f"{sorted(bad - declared)[0]!r} is not an uncertain value of the config")
    return study, task


def law_families(c: ClassSpec) -> set[str]:  # the families an outside_laws class takes its values from
    return {p[0] for law in c.laws.values() for p in law.values() if isinstance(p, tuple)}


def gas_key(circuit: str) -> str:  # a circuit's own accumulator gas volume
    return f"hydraulics.circuits.{circuit}.accumulator.gas_volume"


def noise_reference(study: PowerStudy, folder: Path) -> list[dict]:
    """The reference sweeps for strengths: arrangement, pressure, ω, amplitude and σ of |T| (plain)."""
    from hiscli.analysis.frf import load_frf as load_forced

    paths = sorted(Path(folder).glob("stepped-sine_*.h5"))
    if not paths:
        raise InputError(str(folder), "no stepped-sine_*.h5 recordings (noise_reference)")
    out = []
    for p in paths:
        d = load_forced(p)
        out.append({"arrangement": d.arrangement, "pressure": float(d.mean_pressure_Pa),
                    "omega": np.asarray(d.omega).tolist(), "amplitude": float(d.amplitude_m),
                    "sigma": np.asarray(d.sigma).tolist()})
    return out


# --- strengths ---------------------------------------------------------------------------------------
def truth_strength(base: dict, truth: dict, sweeps: list[dict], mass_config: int = 4) -> float:
    """RMS over the reference sweeps of (|T_truth| − |T_nominal|)/σ (frequency-domain model, DFs in); `truth`:
    `effects`, `sets` (config values, SI), `offset` (the sensors' true one: roll × true/stated offset)."""
    from hiscli.config.schema import RigConfig
    from hiscli.config.uncertain import with_values
    from hiscli.diagnosis.effects import with_effects
    from hiscli.model import halfcar_from_config

    cfg = RigConfig.model_validate(base)
    eff = with_effects(with_values(cfg, truth.get("sets") or {}), truth.get("effects") or {})
    scale = np.array([1.0, 1.0, truth.get("offset", STATED_OFFSET) / STATED_OFFSET])
    r = []
    for s in sweeps:
        w = np.asarray(s["omega"])
        a = halfcar_from_config(cfg, mass_config, s["arrangement"], s["pressure"]).transmissibility(
            w, s["amplitude"]).magnitudes()
        b = halfcar_from_config(eff, mass_config, s["arrangement"], s["pressure"]).transmissibility(
            w, s["amplitude"]).magnitudes() * scale
        r.append(((b - a) / np.asarray(s["sigma"])).ravel())
    return float(np.sqrt(np.mean(np.concatenate(r) ** 2)))


def _bisect(f, null: float, strong: float, target: float, log_scale: bool = False) -> float:
    """The value between the null and the strong end where f (growing from the null end) reaches target."""
    lo, hi = (np.log(null), np.log(strong)) if log_scale else (null, strong)
    for _ in range(16):
        mid = 0.5 * (lo + hi)
        if f(float(np.exp(mid)) if log_scale else float(mid)) < target:
            lo = mid
        else:
            hi = mid
    return float(np.exp(0.5 * (lo + hi))) if log_scale else float(0.5 * (lo + hi))


def calibrate(base: dict, effect: str, family: dict, levels: dict, sweeps: list[dict]) -> dict:
    """Each level's parameter value (16 bisection steps from the null end to the strong end) and strength."""
    from threadpoolctl import threadpool_limits

    param, null, strong, log_scale, fixed = (family[k] for k in ("param", "absent", "strong", "log", "fixed"))

    def params(v):
        return {**fixed, param: v, **{k: f * v for k, f in family.get("tied", {}).items()}}

    def strength(v):
        return truth_strength(base, {"effects": {effect: params(v)}}, sweeps)

    with threadpool_limits(1):
        vs = {lv: _bisect(strength, null, strong, t, log_scale) for lv, t in levels.items()}
        return {lv: {"params": params(v), "strength": strength(v)} for lv, v in vs.items()}


def value_truth(key: str, v: float) -> dict:
    return {"offset": v} if key == OFFSET_KEY else {"sets": {key: v}}


def calibrate_value(base: dict, key: str, toward: str, levels: dict, sweeps: list[dict],
                    changes: tuple[float, ...] = ()) -> dict:
    """A wrong config value per level: bisected from the config's value towards its declared bound (`up`
    or `down`), stopping at the bound; and each relative change of `changes` (level `+30 %`) as it is."""
    from threadpoolctl import threadpool_limits

    from hiscli.config.schema import RigConfig
    from hiscli.config.uncertain import accepted_bounds, offset_bounds

    cfg = RigConfig.model_validate(base)
    if key == OFFSET_KEY:  # the bounds of the diagnosis' sensor_offset_error, and of its recalibrations
        null, (lo, hi) = STATED_OFFSET, offset_bounds(cfg, STATED_OFFSET)
    else:
        u = {u.key: u for u in uncertain_values(cfg)}[key]
        null, (lo, hi) = u.value, accepted_bounds(cfg, u)
    end = hi if toward == "up" else lo

    def strength(v):
        return truth_strength(base, value_truth(key, v), sweeps)

    with threadpool_limits(1):
        vs = {lv: _bisect(strength, null, end, t) for lv, t in levels.items()} | {
            change_label(c): null * (1.0 + c) for c in changes}
        return {lv: {"value": v, "strength": strength(v)} for lv, v in vs.items()}


# --- the cases -----------------------------------------------------------------------------------------
def case_seed(seed: int, cls: str, k: int) -> list[int]:
    """Case k of class `cls`: SeedSequence(seed, spawn_key=(crc32(cls), k)) as plain ints."""
    return np.random.SeedSequence(seed, spawn_key=(zlib.crc32(cls.encode()), k)).generate_state(4).tolist()


def _plugin(task: dict, name: str) -> types.ModuleType:
    """A plug-in module from its source (sent with the task, so a cluster's workers need no shared files)."""
    mod = _PLUGINS.get((name, hash(task["plugins"][name])))
    if mod is None:
        mod = types.ModuleType(name)
        exec(compile(task["plugins"][name], f"<plugin {name}>", "exec"), mod.__dict__)  # noqa: S102
        _PLUGINS[(name, hash(task["plugins"][name]))] = mod
    return mod


_PLUGINS: dict[tuple, types.ModuleType] = {}


def make_cases(study: PowerStudy, task: dict, levels: dict,
               seeds: dict[str, int] | None = None) -> list[dict]:
    """Every case of every class, in the file's order: class, truth, level, effects, post-processing,
    what is expected, its seed.  `levels` = {effect: {level: {params, strength}}}; `seeds` overrides the
    study's seed per class."""
    out = []
    for cls, c in study.classes.items():
        seed = (seeds or {}).get(cls, study.seed)
        base = {"class": cls, "kind": c.kind, "level": "moderate", "strength": None, "effects": {},
                "post": [], "expect": []}
        rows = []
        if c.kind == "single":
            for e in c.effects or list(study.strengths.effects):
                for lv in c.levels:
                    cal = levels[e][lv]
                    rows += [{"truth": e, "level": lv, "effects": {e: cal["params"]}, "expect": [e],
                              "strength": cal["strength"]}] * c.seeds
        elif c.kind == "control":
            rows = [{"truth": "none", "level": "control"}] * c.seeds
        elif c.kind == "pairs":
            for k in range(c.seeds):
                a, b = c.pairs[k % len(c.pairs)]
                rows.append({"truth": f"{a}+{b}", "expect": [a, b], "effects": {
                    a: levels[a]["moderate"]["params"], b: levels[b]["moderate"]["params"]}})
        elif c.kind == "damped_mount":
            kt = levels["top_mount_compliance"]["moderate"]["params"]["stiffness"]
            w = 2 * np.pi * _si(c.at, "frequency", f"classes.{cls}.at")
            rows = [{"truth": "top_mount_compliance", "expect": ["top_mount_compliance"], "effects": {
                "top_mount_compliance": {"stiffness": kt, "damping": c.loss * kt / w}}}] * c.seeds
        elif c.kind == "outside":
            table = _plugin(task, c.plugin).OUTSIDE
            for k in range(c.seeds):
                name = c.effects[k % len(c.effects)]
                rows.append({"truth": name, "where": list(table[name][2]),
                             "post": [{"kind": "outside", "plugin": c.plugin, "name": name}]})
        elif c.kind in ("gain", "delay"):  # the fault is drawn from each case's seed, below
            rows = [{}] * c.seeds
        else:
            rows = _value_rows(study, task, c, levels)
        rows = [dict(r) | ({"pressures": True} if c.pressures else {})
                | ({"lookalikes": [e for e in c.lookalikes if e != r.get("truth")]} if c.lookalikes else {})
                for r in rows]
        for k, r in enumerate(rows):
            r["seed"] = case_seed(seed, cls, k)
            if c.kind in ("gain", "delay"):
                rng = np.random.default_rng(np.random.SeedSequence(r["seed"]).spawn(1)[0])
                ch = str(rng.choice(c.channels))
                lo, hi = (_si(m, "dimensionless" if c.kind == "gain" else "time", f"classes.{cls}.magnitude")
                          for m in c.magnitude)
                v = float(rng.uniform(lo, hi))
                post = ({"kind": "gain", "channel": ch, "gain": 1.0 + v * float(rng.choice([-1, 1]))}
                        if c.kind == "gain" else {"kind": "delay", "channel": ch, "delay": v})
                r |= {"truth": f"sensor_{c.kind}", "expect": [f"sensor_{c.kind}"], "channel": ch,
                      "post": [post]}
            out.append({**base, **r, "index": len(out)})
    return out


def _value_row(key: str, cal: dict, level: str) -> dict:
    """A wrong config value (or the sensors' true offset) as a case's truth."""
    name = "sensor_offset_error" if key == OFFSET_KEY else f"recalibrate:{key}"
    return {"truth": name, "expect": [name], "level": level, "strength": cal["strength"],
            **value_truth(key, cal["value"])}


def _value_rows(study: PowerStudy, task: dict, c: ClassSpec, levels: dict) -> list[dict]:
    """The rows of the recalibration, gas_loss, outside_laws and error_plus_effect classes (`levels` holds
    each wrong value's calibration under `value:<key>`)."""
    rows = []
    if c.kind in ("recalibration", "gas_loss"):
        pairs = [(k, lv) for k in c.keys for lv in c.levels] if c.kind == "recalibration" else [
            (gas_key(x), change_label(ch)) for x in c.circuits for ch in c.changes]
        rows = [_value_row(k, levels[f"value:{k}"][lv], lv) for k, lv in pairs for _ in range(c.seeds)]
    elif c.kind == "outside_laws":
        table = _plugin(task, c.plugin).LAWS
        for name, pars in c.laws.items():
            kw = {p: v if not isinstance(v, list | tuple) else
                  v[2] * levels[v[0]][v[1]]["params"][study.strengths.effects[v[0]].param]
                  for p, v in pars.items()}
            rows += [{"truth": name, "expect": [table[name][1]],
                      "laws": [{"plugin": c.plugin, "name": name, "kwargs": kw}]}] * c.seeds
    elif c.kind == "error_plus_effect":
        for key, e in c.errors:
            v = _value_row(key, levels[f"value:{key}"]["moderate"], "moderate")
            rows += [v | {"truth": f"{v['truth']}+{e}", "expect": [*v["expect"], e],
                          "effects": {e: levels[e]["moderate"]["params"]}}] * c.seeds
    return rows


def change_label(change: float) -> str:  # a relative change as a level's name: -0.3 -> '-30 %'
    return f"{100 * change:+.0f} %"


# --- the task ------------------------------------------------------------------------------------------
def simulate(task: dict, case: dict) -> list:
    """The case's recordings: free decays, then stepped sines (with the circuit pressures when the case says
    `pressures`), each with a child of the case's seed."""
    from hiscli.config.schema import RigConfig
    from hiscli.config.uncertain import with_values
    from hiscli.rig.campaign import STEPPED
    from hiscli.rig.experiments import simulate_free_decay, simulate_stepped_sine

    cfg = with_values(RigConfig.model_validate(task["base"]), case.get("sets") or {})  # the truth's config
    mcs, sweeps = task["free_decay_mass_configs"], task["sweeps"]
    seeds = [int(c.generate_state(1)[0]) for c in np.random.SeedSequence(case["seed"]).spawn(
        1 + len(mcs) + len(sweeps))[1:]]  # child 0 drew the case's fault
    laws = {w["name"]: _plugin(task, w["plugin"]).LAWS[w["name"]][0](**w["kwargs"])
            for w in case.get("laws", [])}
    common = dict(fs=task["fs_Hz"], noise_std=task["noise_m_s2"], effects=case["effects"] or None,
                  laws=laws or None, sprung_sensor_offset_m=case.get("offset", STATED_OFFSET))
    recs = []
    for mc, s in zip(mcs, seeds, strict=False):
        recs.append(simulate_free_decay(cfg, mc, "anti-oppositional", task["free_decay_pressure_Pa"], seed=s,
                                        **common)[0])
    f0, f1, df = task["f_Hz"]
    extra = ("pressure_A", "pressure_B") if case.get("pressures") else ()
    for (arr, p), s in zip(sweeps, seeds[len(mcs):], strict=True):
        recs.append(simulate_stepped_sine(cfg, task["sweep_mass_config"], arr, p, seed=s, f_start=f0,
                                          f_stop=f1, f_step=df, extra_channels=extra, **common, **STEPPED)[0])
    for rec in recs:  # as the committed campaigns: float32 samples; the offset as the lab stated it
        rec.sprung_sensor_offset_m = STATED_OFFSET
        for b in (*rec.events, *rec.steps):
            b.acceleration = b.acceleration.astype("float32")
    return [post_process(task, rec, case["post"]) for rec in recs]


def post_process(task: dict, rec, post: list[dict]):
    """The case's channel post-processing: instrument faults, and plug-ins' outside effects."""
    from hiscli.diagnosis.instruments import inject_fault

    for step in post:
        if step["kind"] == "outside":
            fn, kw, _ = _plugin(task, step["plugin"]).OUTSIDE[step["name"]]
            rec = fn(rec, **kw)
        else:
            rec = inject_fault(rec, step["channel"], gain=step.get("gain", 1.0), delay=step.get("delay", 0.0))
    return rec


def power_point(task: dict, case: dict) -> dict:
    """Simulate, diagnose and score one case; errors are results (exit 2: input, exit 1: internal)."""
    from threadpoolctl import threadpool_limits

    from hiscli.output.provenance import jsonable

    w0, c0 = time.perf_counter(), time.process_time()
    out = {"exit_code": 0, "error": ""}
    try:
        with threadpool_limits(1):
            recs = simulate(task, case)
            out["simulate_s"], out["simulate_cpu_s"] = time.perf_counter() - w0, time.process_time() - c0
            out |= _diagnose(task, recs)
    except InputError as exc:
        out |= {"exit_code": 2, "error": f"{exc.where}: {exc.what}"}
    except Exception as exc:  # an internal error on valid data: recorded, the study goes on
        tb = traceback.extract_tb(exc.__traceback__)[-1]
        where = f"{Path(tb.filename).name}:{tb.lineno}"
        out |= {"exit_code": 1, "error": f"{type(exc).__name__}: {exc} ({where})"}
    out["seconds"], out["cpu_s"] = time.perf_counter() - w0, time.process_time() - c0
    out["diagnose_s"] = out["seconds"] - out.get("simulate_s", out["seconds"])
    out["diagnose_cpu_s"] = out["cpu_s"] - out.get("simulate_cpu_s", out["cpu_s"])
    out |= score({**case, **out})
    return jsonable(out)


def _diagnose(task: dict, recs: list) -> dict:
    from hiscli.config.schema import RigConfig
    from hiscli.diagnosis.workflow import run_diagnosis
    from hiscli.io.recording import write_recording

    cfg = RigConfig.model_validate(task["base"])
    with tempfile.TemporaryDirectory(prefix="his-power-") as tmp:
        paths = []
        for i, rec in enumerate(recs):
            paths.append(Path(tmp) / f"{i:02d}_{rec.kind}.h5")
            write_recording(rec, paths[-1])
        d = run_diagnosis(cfg, paths, jobs=1)
    return PowerCase.from_diagnosis(d).dump()


def score(r: dict) -> dict:
    """correct / confidently wrong / a name beyond those expected, by the case's kind (issue 11's targets).

    - single, pairs, damped_mount: the expected effects are the first names; wrong: `named` with none of
      them; third: more names than expected; with `lookalikes` (single) also `told_apart`: the truth
      named first or among the two of an `ambiguous` outcome, and no look-alike named or among them;
    - control: correct when nothing is named (`none`); wrong: any `named`;
    - outside: `partial` or `unexplained` with the right channel and band first in the remainder; wrong:
      a confident `named`;
    - gain, delay: the instrument is the first name, on the faulty channel;
    - recalibration, outside_laws, error_plus_effect: as single and pairs (a recalibration's name holds its
      key; for a single, one of a value the effect adds to is the effect); gas_loss: the circuit's key among
      the names (gas_polytropic may come beside it)."""
    c = PowerCase.model_validate(r)
    if c.exit_code != 0 or c.outcome is None:
        return {"correct": False, "wrong": False, "third": False}
    kind = c.kind or r.get("class", "single")
    named, outcome = list(c.named), c.outcome
    if kind == "single" and c.truth == "none":
        kind = "control"
    if kind == "control":
        return {"correct": outcome != "named" and not named, "wrong": outcome == "named",
                "third": bool(named)}
    if kind == "outside":
        rem = c.remainder
        loc = bool(rem) and [rem[0]["channel"], rem[0]["band"]] == list(c.where or [])
        return {"correct": outcome in ("partial", "unexplained") and loc, "wrong": outcome == "named",
                "third": False}
    if kind in ("gain", "delay"):
        chans = [p.get("channel") for p in c.named_params[:1]]
        ok = named[:1] == list(c.expect or []) and chans == [c.channel]
        return {"correct": ok, "wrong": outcome == "named" and not ok, "third": len(named) > 1}
    exp = list(c.expect or (c.truth or "").split("+"))  # runs before the study carry no `expect`
    named = [n if n in exp or kind != "single" else effect_of(n) for n in named]  # e.g. structural damping
    if kind == "gas_loss":
        ok = set(exp) <= set(named)
        return {"correct": ok, "wrong": outcome == "named" and not ok, "third": len(named) > len(exp)}
    out = {"correct": set(named[:len(exp)]) == set(exp),
           "wrong": outcome == "named" and not set(named) & set(exp), "third": len(named) > len(exp)}
    if r.get("lookalikes"):  # told apart: the truth is named first, or in an ambiguity; no look-alike is
        seen = set(named) | set(c.ambiguous or ())
        out["told_apart"] = (out["correct"] or set(exp) <= set(c.ambiguous or ())) \
            and not seen & set(r["lookalikes"])
    return out


# --- running -----------------------------------------------------------------------------------------------
def run_chunk(task: dict, cases: list[dict]) -> list:
    return [(c["index"], c["key"], power_point(task, c)) for c in cases]


def expected_cost(case: dict) -> float:
    """A campaign's cost in rough units: each hidden effect adds to the simulation and to the diagnosis's
    steps; a post-processed fault or outside effect adds less."""
    return len(case["effects"]) + 0.5 * len(case["post"])


def execute(task: dict, cases: list[dict], engine, store_folder: Path, progress=None) -> list[dict]:
    """Every case's result (cached ones from the store), one case per Dask task; in the cases' order."""
    from hiscli.study.engine import Shared
    from hiscli.study.store import PointStore, code_fingerprint, digest

    common = digest([code_fingerprint(), task])
    for c in cases:
        c["key"] = digest([common, {k: v for k, v in c.items() if k not in ("key", "index")}])
    store = PointStore(store_folder)
    # the dearest first (two hidden effects, then one, then faults, then controls), so that no long
    # campaign starts last while the other workers idle; the results come back in the cases' order
    todo = sorted((c for c in cases if c["key"] not in store), key=expected_cost, reverse=True)
    engine.share("task", task)
    try:
        for tag, res in engine.run(run_chunk, [(i, (Shared("task"), [c])) for i, c in enumerate(todo)]):
            if isinstance(res, Exception):  # a worker lost: the case fails now, and is not cached
                todo[tag]["lost"] = f"{type(res).__name__}: {res}"
                continue
            store.add_many(res)
            if progress is not None:
                progress(todo[tag], res[0][2])
    finally:
        store.close()
    out = []
    for c in cases:
        r = store.results.get(c["key"]) or {"exit_code": 1, "error": c.get("lost", "not run"),
                                            "correct": False, "wrong": False, "third": False}
        out.append({**{k: v for k, v in c.items() if k not in ("key", "lost")}, **r})
    return out


TIMING = ("seconds", "cpu_s", "simulate_s", "simulate_cpu_s", "diagnose_s", "diagnose_cpu_s")


def scored_table(results: list[dict]):
    """The results as a table without the timings (equal on any number of workers)."""
    import json

    import pandas as pd

    rows = [{k: (json.dumps(v, sort_keys=True) if isinstance(v, list | dict) else v)
             for k, v in r.items() if k not in TIMING} for r in results]
    return pd.DataFrame(rows).sort_values("index").reset_index(drop=True)
