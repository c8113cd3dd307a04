"""Robustness of `his`: mutated inputs exit 0 or 2 (never 1), outputs appear whole or not at all (also
when a run is killed or two runs race), inputs are never modified, and YAML tags never construct objects.

Example counts are small so the suite stays quick, and seeded so CI is reproducible; for a longer hunt with
fresh examples set HIS_ROBUSTNESS_SCALE=10 HIS_ROBUSTNESS_RANDOM=1.
Each defect the suite has found is kept as a minimal reproduction (`test_fixed_*`, at the end).  A new
one goes in as a strict xfail marked `KNOWN BUG` until it is fixed.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, Phase, assume, event, given, settings
from hypothesis import strategies as st
from robustness_helpers import (
    CONFIG,
    HIS,
    PAPER_CSV,
    ROOT,
    assert_complete,
    assert_contract,
    del_path,
    fingerprint,
    get_path,
    leftovers,
    run_his,
    set_path,
    tree_paths,
    write_sine_recording,
    write_transmissibility,
)

SCALE = float(os.environ.get("HIS_ROBUSTNESS_SCALE", "1"))
SHRINK = os.environ.get("HIS_ROBUSTNESS_SHRINK", "") not in ("", "0")  # shrinking can take minutes
# the examples are seeded (the same every run, so CI is reproducible); HIS_ROBUSTNESS_RANDOM=1 draws new ones
RANDOM = os.environ.get("HIS_ROBUSTNESS_RANDOM", "") not in ("", "0")


def examples(n: int) -> settings:
    phases = [Phase.explicit, Phase.reuse, Phase.generate, *([Phase.target, Phase.shrink] if SHRINK else [])]
    return settings(max_examples=max(1, round(n * SCALE)), deadline=None, database=None, phases=phases,
                    derandomize=not RANDOM,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                                           HealthCheck.filter_too_much])


def check(run, out: Path | None = None, context: str = "") -> None:
    """The exit contract (and a hypothesis event per exit status, shown with --hypothesis-show-statistics)."""
    event(f"{run.args[0]}: exit {run.code}")
    assert_contract(run, out, context)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict:
    """Small valid inputs, made once: a stepped-sine recording and a transmissibility CSV."""
    d = tmp_path_factory.mktemp("inputs")
    return {"h5": write_sine_recording(d / "sweep.h5"), "tr_csv": write_transmissibility(d / "tr.csv")}


def fresh(tmp_path: Path) -> Path:
    """A new folder per hypothesis example (the function-scoped tmp_path is shared by all of them)."""
    return Path(tempfile.mkdtemp(dir=tmp_path))


# ------------------------------------------------------------------------------ random values
LINE_BREAKS = "\n\r\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029"  # what str.splitlines splits on
NUMBERS = st.one_of(
    st.integers(-(10**12), 10**12),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 0.0, -0.0, 1e-320, 1e308, -1e308, 2**63, 10**300, 10**400, 1e-9, 1e12]),
)
UNITS = ["kg", "mm", "m", "bar", "Pa", "kPa", "GPa", "kN/m", "N*s/m", "cm^3", "m^3", "kg*m^2", "kg/m^3",
         "Pa*s", "kg/s/m^4", "s", "Hz", "degC", "K", "%", "psi", "furlong", "dimensionless", "m^-1", "",
         "kg m", "bar bar", "1/0", "mm)", "(", "kg/0", "m^0.5"]
NUMBER_TEXT = st.one_of(
    st.sampled_from(["0", "-3", "12", "1e9", "nan", "inf", "-inf", "1e400", "-1e400", "0.0", "1e-300",
                     "3.5", "1_000", "1,5", "0x10", "--2", ".", "1e", "1/2", "(2)", "1" + "0" * 400,
                     "9**9**9", "10**400", "2**-2000"]),
    NUMBERS.map(str),
)
UNIT_STRINGS = st.builds(lambda n, u: f"{n} {u}".strip(), NUMBER_TEXT, st.sampled_from(UNITS))
SPECIAL_STRINGS = st.sampled_from(["", " ", "nan", "inf", "-inf", "bar", "12 mm", "3 kg", "none", "null",
                                   "anti-oppositional", "anti-synchronous", "distributed", "hose", "valve",
                                   "pipe", "cylinder_valve", "true", "~", "[1, 2]", "{a: 1}", "1 kg + 1 m"])
LEAVES = st.one_of(NUMBERS, UNIT_STRINGS, SPECIAL_STRINGS, st.text(max_size=10), st.none(), st.booleans())
# keys may hold line breaks: the error message must still be one line
KEY_TEXT = st.text(st.characters(blacklist_categories=["Cs"]), max_size=8) | st.sampled_from(
    [f"k{c}ey" for c in LINE_BREAKS])
VALUES = st.recursive(
    LEAVES,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(KEY_TEXT, inner, max_size=3),
    max_leaves=6,
)
KEYS = st.one_of(st.sampled_from(["halftrack", "Left", "bore ", "type", "5", "valve", "effects", "x"]),
                 KEY_TEXT.filter(bool), st.integers(0, 9))


POWERS = st.integers(-40, 40) | st.sampled_from([-300, -200, 200, 300])


def scaled(value, power: int):
    """A number, or the number of a "<number> <unit>" string, times 10**power (sign and unit kept)."""
    if isinstance(value, bool):
        return value
    number, _, unit = str(value).partition(" ")
    if isinstance(value, int | float):
        number, unit = value, ""
    try:
        x = float(number) * 10.0**power
    except (ValueError, OverflowError):
        return value
    return x if isinstance(value, int | float) else f"{x:.6g} {unit}".strip()


# valid but unusual settings of the enumerated keys, and effects with random strengths
SWITCHES = {
    ("hydraulics", "arrangement"): ["anti-oppositional", "anti-synchronous", "none"],
    ("hydraulics", "line_model"): ["distributed", "linear_friction", "lumped", "rl"],
    ("hydraulics", "lumped_segments"): [1, 2, 7, 64, 65, 0],
    ("hydraulics", "accumulator", "valve"): ["cylinder_valve", "hose_1", None],
    ("hydraulics", "mean_pressure"): ["2 bar", "2.0001 bar", "1000 bar", "1e6 bar", "0 bar", "-5 bar"],
    ("synthetic",): [True, False],
}
EFFECTS = {
    "top_mount_compliance": {"stiffness": "6e6 N/m", "damping": "100 N*s/m", "loss_factor": 0.1},
    "valve_nonlinearity": {"knee_flow": "9e-5 m^3/s", "slope_ratio": 0.5},
    "coulomb_friction": {"force": "1.5 N"},
    "gas_polytropic": {"n": 1.35, "thermal_time_constant": "0.5 s"},
    "fluid_compliance": {"bulk_modulus": "6e8 Pa"},
}


# ------------------------------------------------------------------------------ 1a. configs
def mutate_config(data, cfg: dict) -> None:
    """Apply 1-3 random mutations in place: delete, replace, add an unknown key, rename a reference,
    scale a quantity by a power of ten, switch an enumerated key, add an effect."""
    for _ in range(data.draw(st.integers(1, 3), label="mutations")):
        paths = tree_paths(cfg)
        kind = data.draw(st.sampled_from(["delete", "replace", "unknown_key", "reference", "scale", "switch",
                                          "effect"]), label="kind")
        leaves = [p for p in paths if not isinstance(get_path(cfg, p), dict | list)]
        if kind == "delete" and paths:
            del_path(cfg, data.draw(st.sampled_from(paths), label="delete"))
        elif kind == "scale" and leaves:
            p = data.draw(st.sampled_from(leaves), label="scale")
            set_path(cfg, p, scaled(get_path(cfg, p), data.draw(POWERS, label="power")))
        elif kind == "switch":
            p = data.draw(st.sampled_from(list(SWITCHES)), label="switch")
            if (p[:-1] in paths or len(p) == 1) and isinstance(get_path(cfg, p[:-1]), dict):
                set_path(cfg, p, data.draw(st.sampled_from(SWITCHES[p]), label="to"))
        elif kind == "effect" and isinstance(cfg.get("effects", {}), dict):
            name = data.draw(st.sampled_from(list(EFFECTS)), label="effect")
            params = {k: scaled(v, data.draw(POWERS | st.just(0), label=k)) for k, v in EFFECTS[name].items()}
            cfg.setdefault("effects", {})[name] = params
        elif kind == "replace" and paths:
            set_path(cfg, data.draw(st.sampled_from(paths), label="at"), data.draw(VALUES, label="value"))
        elif kind == "unknown_key":
            maps = [()] + [p for p in paths if isinstance(get_path(cfg, p), dict)]
            node = get_path(cfg, data.draw(st.sampled_from(maps), label="in"))
            key = data.draw(KEYS, label="key")
            if key not in node:
                node[key] = data.draw(VALUES, label="value")
        elif kind == "reference":
            rename_reference(data, cfg, paths)


def rename_reference(data, cfg: dict, paths: list) -> None:
    """Point a circuit branch at another name, rename a component, or change a component's type."""
    comps = get_path(cfg, ("hydraulics", "components")) if ("hydraulics", "components") in paths else None
    names = list(comps) if isinstance(comps, dict) else []
    other = st.sampled_from([*names, "hose_9", "", "CYLINDER_VALVE", "cylinder_valve ", "accumulator"])
    refs = [p for p in paths if "circuits" in p and isinstance(get_path(cfg, p), str)]
    how = data.draw(st.sampled_from(["branch", "component", "type"]), label="reference")
    if how == "branch" and refs:
        set_path(cfg, data.draw(st.sampled_from(refs), label="branch"), data.draw(other | st.text(max_size=6),
                                                                                 label="to"))
    elif how == "component" and names:
        old = data.draw(st.sampled_from(names), label="component")
        new = data.draw(other | KEY_TEXT.filter(bool), label="renamed")
        if new not in comps:
            comps[new] = comps.pop(old)
    elif how == "type" and names:
        comp = comps[data.draw(st.sampled_from(names), label="component")]
        if isinstance(comp, dict):
            comp["type"] = data.draw(st.sampled_from(["valve", "pipe", "hose", "accumulator", "", None]))


@examples(12)
@given(data=st.data())
@pytest.mark.slow
def test_mutated_config_exits_0_or_2(data, tmp_path):
    """check-config and predict on a randomly broken config: exit 0 (folder whole) or 2 (one line)."""
    cfg = yaml.safe_load(CONFIG.read_text(encoding="utf-8"))
    mutate_config(data, cfg)
    d = fresh(tmp_path)
    path = d / "rig.yaml"
    text = yaml.safe_dump(cfg, sort_keys=False, allow_unicode=True)
    path.write_text(text, encoding="utf-8")
    before = fingerprint(path)
    check(run_his("check-config", path, timeout=60), context=text)
    out = d / "out"
    run = run_his("predict", path, "--points", "20", "--mass-config", "4", "--out", out, timeout=60)
    check(run, out, text)
    assert fingerprint(path) == before


# ------------------------------------------------------------------------------ 1b. HDF5 recordings
ROOT_ATTRS = ["format", "format_version", "kind", "arrangement", "dampers_installed", "mass_config",
              "mean_pressure_Pa", "sample_rate_Hz", "channels", "sprung_sensor_offset_m", "rig",
              "description", "synthetic", "created", "software", "unknown_attr"]
STRINGS = st.sampled_from(["his-recording", "stepped-sine", "free-decay", "anti-oppositional", "none",
                           "anti-synchronous", "left", "", "2024-05-01", "yesterday", "sprung_left"])
ATTR_VALUES = st.one_of(
    st.integers(-(2**63), 2**63 - 1).map(np.int64),
    st.floats(allow_nan=True, allow_infinity=True).map(np.float64),
    st.floats(width=32).map(np.float32),
    st.sampled_from([np.int8(1), np.uint64(2**64 - 1), np.bool_(True), np.bool_(False), np.int64(0),
                     np.float64(1e300), np.float64(1e-300), np.float64(-1.0), np.complex128(1 + 2j),
                     np.int64(2), np.int64(4), np.float64(1e5), np.float64(2e6), np.float64(500.0),
                     np.float64(0.45)]),
    STRINGS,
    st.text(max_size=12).filter(lambda s: "\0" not in s),
    st.binary(min_size=1, max_size=12),
    st.lists(st.integers(-5, 5), max_size=4).map(lambda v: np.array(v, dtype=np.int64)),
    st.lists(st.floats(), min_size=1, max_size=2).map(np.array),
    st.lists(st.sampled_from(["sprung_left", "sprung_right", "wheel_left", "wheel_right", "bogus", ""]),
             max_size=5).map(lambda v: np.array(v, dtype=h5py.string_dtype())),
    st.just(h5py.Empty("f8")),
)


# plausible-but-extreme values of the numeric root attributes
SEMANTIC = {
    "mean_pressure_Pa": [0.0, 1e5, 2e5, 2.0001e5, 3e5, 2e6, 2.5e6, 1e7, 1e9, 1e12, 1e300, 5e-324],
    "sample_rate_Hz": [1.0, 18.1, 19.0, 20.0, 50.0, 400.0, 1e6, 1e300, 5e-324],
    "sprung_sensor_offset_m": [1e-300, 1e-6, 0.01, 10.0, 1e6, 1e300],
    "mass_config": [np.int64(v) for v in (1, 2, 3, 5, 0, -1, 2**62)],
    "arrangement": ["anti-synchronous", "none"],
    "dampers_installed": [np.bool_(False), np.int64(1), np.int64(2)],
    "channels": [np.array(c, dtype=h5py.string_dtype()) for c in (
        ["wheel_right", "wheel_left", "sprung_right", "sprung_left"],
        [b"sprung_left", b"sprung_right", b"wheel_left", b"wheel_right"],
        ["sprung_left", "sprung_right", "wheel_left"],
        ["sprung_left", "sprung_right", "wheel_left", "wheel_left"])],
}
STEP_VALUES = {
    "frequency_Hz": [1e-6, 0.01, 0.5, 1.0, 20.0, 20.01, 99.0, 99.999, 100.0, 1e300],
    "amplitude_m": [1e-300, 1e-9, 1e-3, 1.0, 1e6, 1e300],
}


def new_dataset(data, good: np.ndarray) -> np.ndarray | h5py.Empty:
    """A replacement for one `acceleration` dataset: wrong shape, dtype or values (or a valid variant)."""
    n, c = good.shape
    how = data.draw(st.sampled_from(["truncate", "columns", "1d", "3d", "empty", "scalar", "dtype", "nan",
                                     "inf", "zeros", "constant", "float32", "noise", "transpose", "scale",
                                     "channel_scale", "none"]),
                    label="dataset")
    if how == "truncate":
        return good[: data.draw(st.integers(0, n - 1), label="rows")]
    if how == "columns":
        return np.zeros((n, data.draw(st.sampled_from([0, 1, 3, 5, 8]), label="columns")))
    if how == "1d":
        return good[:, 0]
    if how == "3d":
        return good[:, :, None]
    if how == "empty":
        return h5py.Empty("f8")
    if how == "scalar":
        return np.float64(1.0)
    if how == "dtype":
        dtype = data.draw(st.sampled_from(["i4", "i8", "f2", "c8", "u1", "?", "S8"]), label="dtype")
        return good.astype(dtype)
    if how in ("nan", "inf"):
        bad = good.copy()
        i, j = data.draw(st.integers(0, n - 1), label="row"), data.draw(st.integers(0, c - 1), label="col")
        bad[i, j] = np.nan if how == "nan" else -np.inf
        return bad
    if how == "zeros":
        return np.zeros_like(good)
    if how == "constant":
        return np.full_like(good, data.draw(st.floats(-1e6, 1e6), label="value"))
    if how == "float32":
        return good.astype("f4")
    if how == "noise":
        return np.random.default_rng(data.draw(st.integers(0, 9))).normal(size=good.shape)
    if how == "transpose":
        return good.T.copy()
    if how == "scale":
        return good * 10.0 ** data.draw(POWERS, label="power")
    if how == "channel_scale":
        bad = good.copy()
        bad[:, data.draw(st.integers(0, c - 1), label="channel")] *= 10.0 ** data.draw(POWERS, label="power")
        return bad
    return good


def mutate_recording(data, f: h5py.File) -> None:
    """One random defect (or harmless change) in an open stepped-sine recording."""
    members = sorted(f["steps"].keys())
    kind = data.draw(st.sampled_from(["del_root", "set_root", "step_attr", "dataset", "rename", "structure"]),
                     label="kind")
    try:
        if kind == "del_root":
            name = data.draw(st.sampled_from(ROOT_ATTRS[:-1]), label="delete")
            del f.attrs[name]
        elif kind == "set_root":
            name = data.draw(st.sampled_from(ROOT_ATTRS), label="attr")
            f.attrs[name] = data.draw(ATTR_VALUES | st.sampled_from(SEMANTIC.get(name, ["x"])), label="value")
        elif kind == "step_attr":
            g = f["steps"][data.draw(st.sampled_from(members), label="step")]
            name = data.draw(st.sampled_from(["frequency_Hz", "amplitude_m", "unknown"]), label="attr")
            if data.draw(st.booleans(), label="delete"):
                if name in g.attrs:
                    del g.attrs[name]
            else:
                g.attrs[name] = data.draw(ATTR_VALUES | st.sampled_from(STEP_VALUES.get(name, [0.5])))
        elif kind == "dataset":
            g = f["steps"][data.draw(st.sampled_from(members), label="step")]
            new = new_dataset(data, g["acceleration"][()])
            del g["acceleration"]
            g.create_dataset("acceleration", data=new)
        elif kind == "rename":
            old = data.draw(st.sampled_from(members), label="member")
            new = data.draw(st.sampled_from(["abc", "3", "0003", "-1", "1e3", "003 ", "٣", "10", "008", "x",
                                             "99999999999"]), label="renamed")
            assume(new not in members)
            f["steps"].move(old, new)
        else:
            structure(data, f, members)
    except (TypeError, ValueError, OSError, KeyError):
        assume(False)  # h5py cannot store that value: not a file anyone can make


def structure(data, f: h5py.File, members: list[str]) -> None:
    how = data.draw(st.sampled_from(["del_steps", "steps_dataset", "empty_steps", "del_member", "copy_member",
                                     "member_dataset", "dangling", "external", "accel_group", "events"]),
                    label="structure")
    m = data.draw(st.sampled_from(members), label="member")
    if how == "del_steps":
        del f["steps"]
    elif how == "steps_dataset":
        del f["steps"]
        f["steps"] = np.zeros(3)
    elif how == "empty_steps":
        for name in members:
            del f["steps"][name]
    elif how == "del_member":
        del f["steps"][m]
    elif how == "copy_member":
        f.copy(f["steps"][m], "steps/042")
    elif how == "member_dataset":
        del f["steps"][m]
        f["steps"][m] = np.zeros((400, 4))
    elif how == "dangling":
        del f["steps"][m]
        f["steps"][m] = h5py.SoftLink("/nowhere")
    elif how == "external":
        del f["steps"][m]["acceleration"]
        f["steps"][m]["acceleration"] = h5py.ExternalLink("missing.h5", "/data")
    elif how == "accel_group":
        del f["steps"][m]["acceleration"]
        f["steps"][m].create_group("acceleration")
    else:
        f["events"] = f["steps"]  # a hard link: a stepped-sine file with an /events group too


@examples(12)
@given(data=st.data())
@pytest.mark.slow
def test_mutated_recording_exits_0_or_2(data, inputs, tmp_path):
    """fit-forced on a randomly broken stepped-sine HDF5 file: exit 0 (folder whole) or 2 (one line)."""
    d = fresh(tmp_path)
    rec = d / "sweep.h5"
    shutil.copyfile(inputs["h5"], rec)
    with h5py.File(rec, "r+") as f:
        mutate_recording(data, f)
    before = fingerprint(rec)
    out = d / "out"
    check(run_his("fit-forced", CONFIG, rec, "--out", out, timeout=60), out)
    assert fingerprint(rec) == before


# ------------------------------------------------------------------------------ 1c. CSVs
GARBAGE = st.one_of(st.sampled_from(["", "nan", "inf", "-1", "0", "1e400", "abc", '"', "1,2", "#", "bounce",
                                     "roll", "  ", "NaN", "-0", "1e-400", "5"]),
                    st.text(st.characters(blacklist_categories=["Cs", "Zl", "Zp", "Cc"]), max_size=6))


def mutate_csv(data, text: str) -> str:
    """1-2 random text mutations of a CSV: drop a column, garbage cells, duplicate/shuffle/cut/drop lines."""
    lines = text.splitlines()
    for _ in range(data.draw(st.integers(1, 2), label="mutations")):
        if not lines:
            break
        body = [i for i, ln in enumerate(lines) if not ln.startswith("#")]
        i = data.draw(st.sampled_from(body or list(range(len(lines)))), label="line")
        how = data.draw(st.sampled_from(["drop_column", "garbage", "duplicate", "shuffle", "truncate",
                                         "delete", "meta", "delimiter", "blank", "extra_field", "scale"]),
                        label="kind")
        if how == "drop_column" and body:
            j = data.draw(st.integers(0, 7), label="column")
            for k in body:
                cells = lines[k].split(",")
                lines[k] = ",".join(cells[:j] + cells[j + 1:])
        elif how == "garbage":
            cells = lines[i].split(",")
            cells[data.draw(st.integers(0, len(cells) - 1), label="cell")] = data.draw(GARBAGE, label="value")
            lines[i] = ",".join(cells)
        elif how == "duplicate":
            lines.insert(i, lines[i])
        elif how == "shuffle":
            lines = data.draw(st.permutations(lines), label="order")
        elif how == "truncate":
            lines[i] = lines[i][: data.draw(st.integers(0, max(0, len(lines[i]) - 1)), label="cut")]
            if data.draw(st.booleans(), label="drop_rest"):
                lines = lines[: i + 1]
        elif how == "delete":
            del lines[i]
        elif how == "meta":
            metas = [k for k, ln in enumerate(lines) if ln.startswith("#")]
            if metas:
                k = data.draw(st.sampled_from(metas), label="meta")
                key = lines[k].split(":")[0]
                lines[k] = data.draw(st.sampled_from([key + ": " + v for v in ("", "nan", "-1", "none", "7",
                                                                                 "1e300", "abc", "0", "2.5")]
                                                     + ["", "# x", lines[k] + " extra"]), label="meta_line")
        elif how == "delimiter":
            lines[i] = lines[i].replace(",", data.draw(st.sampled_from([";", "\t", ", ", ",,"])))
        elif how == "scale":
            cells = lines[i].split(",")
            j = data.draw(st.integers(0, len(cells) - 1), label="cell")
            cells[j] = str(scaled(cells[j], data.draw(POWERS, label="power")))
            lines[i] = ",".join(cells)
        elif how == "blank":
            lines.insert(i, data.draw(st.sampled_from(["", " ", ",,,", "#late comment"]), label="blank"))
        else:
            lines[i] += "," + data.draw(GARBAGE, label="value")
    return "\n".join(lines) + "\n"


@examples(8)
@given(data=st.data())
@pytest.mark.slow
def test_mutated_modal_csv_exits_0_or_2(data, tmp_path):
    """fit-free on a randomly broken modal CSV (the paper's Table 3)."""
    d = fresh(tmp_path)
    path = d / "modes.csv"
    path.write_text(mutate_csv(data, PAPER_CSV.read_text(encoding="utf-8")), encoding="utf-8")
    out = d / "out"
    run = run_his("fit-free", CONFIG, path, "--out", out, timeout=60)
    check(run, out, path.read_text(encoding="utf-8"))


@examples(8)
@given(data=st.data())
@pytest.mark.slow
def test_mutated_transmissibility_csv_exits_0_or_2(data, inputs, tmp_path):
    """fit-forced on a randomly broken transmissibility CSV."""
    d = fresh(tmp_path)
    path = d / "tr.csv"
    path.write_text(mutate_csv(data, inputs["tr_csv"].read_text(encoding="utf-8")), encoding="utf-8")
    out = d / "out"
    run = run_his("fit-forced", CONFIG, path, "--out", out, timeout=60)
    check(run, out, path.read_text(encoding="utf-8"))


# ------------------------------------------------------------------------------ 2. killed runs
def start(*args) -> subprocess.Popen:
    """`his ARGS` in its own session, SIGINT at its default (a background shell may ignore it)."""
    return subprocess.Popen([str(HIS), *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def wait_for_temp(proc: subprocess.Popen, out: Path, timeout: float = 90.0) -> Path:
    """Poll until the run's hidden temp folder next to `out` holds its first file."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for tmp in out.parent.glob(f".{out.name}.tmp-*"):
            if any(tmp.iterdir()):
                return tmp
        assert proc.poll() is None, f"finished before it was killed: {proc.communicate()}"
        time.sleep(0.005)
    proc.kill()
    raise AssertionError("no temp folder appeared")


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM, signal.SIGINT], ids=["KILL", "TERM", "INT"])
@pytest.mark.slow
def test_killed_run_leaves_no_partial_folder(sig, tmp_path):
    """Killed while writing: the folder does not exist; the next run completes it."""
    out = tmp_path / "pred"
    proc = start("predict", CONFIG, "--points", "200000", "--out", out)
    wait_for_temp(proc, out)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert not out.exists(), err
    if sig == signal.SIGINT:  # KeyboardInterrupt: the run cleans up and exits 130
        assert proc.returncode == 130 and "Traceback" not in err, err
        assert not leftovers(out)
    else:  # no handler runs: a hidden temp folder may stay, never `out`
        assert proc.returncode == -sig
        assert all(p.name.startswith(".pred.tmp-") for p in leftovers(out))
    run = run_his("predict", CONFIG, "--points", "20", "--out", out)
    assert run.code == 0, run.describe()
    assert_complete(out, "predict")


# ------------------------------------------------------------------------------ 3. racing runs
@pytest.mark.slow
def test_two_runs_racing_into_one_folder(tmp_path):
    """Started together with one --out: one wins whole, the other exits 2 naming the folder."""
    out = tmp_path / "race"
    pressures = ("15 bar", "25 bar")
    procs = [start("predict", CONFIG, "--points", "4000", "--pressure", p, "--out", out) for p in pressures]
    outputs = [p.communicate(timeout=120) for p in procs]
    results = [(p.returncode, o, e) for p, (o, e) in zip(procs, outputs, strict=True)]
    codes = sorted(r[0] for r in results)
    assert codes == [0, 2], results
    winner = next(i for i, r in enumerate(results) if r[0] == 0)
    loser_err = results[1 - winner][2].strip().splitlines()
    assert len(loser_err) == 1 and str(out) in loser_err[0], loser_err
    summary = assert_complete(out, "predict")
    assert summary["setup"]["mean_pressures_Pa"] == [float(pressures[winner].split()[0]) * 1e5]
    assert pressures[winner] in summary["provenance"]["command_line"]
    assert not leftovers(out)


@pytest.mark.slow
def test_two_forced_runs_racing_onto_an_existing_folder(tmp_path):
    """Both with --force onto an existing folder: each exits 0 or 2 with one line, and the folder is one
    run's whole output, with nothing left beside it."""
    out = tmp_path / "race"
    assert run_his("predict", CONFIG, "--points", "20", "--out", out).code == 0
    procs = [start("predict", CONFIG, "--points", "4000", "--pressure", p, "--out", out, "--force")
             for p in ("15 bar", "25 bar")]
    for p in procs:
        _, err = p.communicate(timeout=120)
        assert p.returncode in (0, 2) and "Traceback" not in err, err
        assert p.returncode == 0 or len(err.strip().splitlines()) == 1, err
    assert 0 in [p.returncode for p in procs]
    summary = assert_complete(out, "predict")
    assert summary["setup"]["mean_pressures_Pa"] in ([15e5], [25e5])
    assert not leftovers(out)


def test_forced_commit_when_another_run_moves_the_old_folder_first(tmp_path, monkeypatch):
    """The window between `exists` and moving the old folder aside: another --force run moved it first.
    This run then takes the vacant slot (it used to fail with FileNotFoundError, exit 1)."""
    import hiscli.output.folders as output

    out = tmp_path / "res"
    out.mkdir()
    (out / "old.txt").write_text("old")
    real = os.rename

    def rename(src, dst):
        if Path(src) == out and ".old-" in str(dst):
            real(out, tmp_path / ".res.old-other")  # the other run got there first
        return real(src, dst)

    monkeypatch.setattr(output.os, "rename", rename)
    with output.atomic_output(out, force=True) as tmp:
        (tmp / "new.txt").write_text("new")
    assert sorted(p.name for p in out.iterdir()) == ["new.txt"]


# ------------------------------------------------------------------------------ 4. inputs untouched
@pytest.mark.slow
def test_inputs_are_never_modified(inputs, tmp_path):
    """sha256 and mtime of every input, before and after each command that reads it."""
    d = tmp_path / "in"
    d.mkdir()
    config = Path(shutil.copy(CONFIG, d / "rig.yaml"))
    modal = Path(shutil.copy(PAPER_CSV, d / "modes.csv"))
    h5 = Path(shutil.copy(inputs["h5"], d / "sweep.h5"))
    tr = Path(shutil.copy(inputs["tr_csv"], d / "tr.csv"))
    res = tmp_path / "results"
    runs = [
        (("check-config", config, "--set", "hydraulics.mean_pressure=20 bar"), [config]),
        (("predict", config, "--points", "20", "--measured-modes", modal, "--out", res / "predict"),
         [config, modal]),
        (("fit-free", config, modal, "--out", res / "fit-free"), [config, modal]),
        (("fit-forced", config, h5, tr, "--out", res / "fit-forced"), [config, h5, tr]),
        (("simulate", config, "--kind", "free-decay", "--mass-config", "1", "--sample-rate", "200",
          "--out", tmp_path / "sim" / "decay.h5"), [config]),
    ]
    for args, read in runs:
        before = fingerprint(*read)
        run = run_his(*args)
        assert run.code == 0, run.describe()
        assert fingerprint(*read) == before, args[0]
    assert (tmp_path / "sim" / "decay.h5").is_file()
    before = fingerprint(res)
    run = run_his("report", res, "--out", tmp_path / "report")
    assert run.code == 0, run.describe()
    assert fingerprint(res) == before
    assert_complete(tmp_path / "report", "report")


# ------------------------------------------------------------------------------ 5. YAML safety
PAYLOADS = {
    "apply": 'name: !!python/object/apply:os.system ["touch {m}"]\n',
    "name": "name: !!python/name:os.system\n",
    "new": 'name: !!python/object/new:subprocess.check_call [["touch", "{m}"]]\n',
    "top level": '!!python/object/apply:os.system ["touch {m}"]\n',
    "nested": "hydraulics:\n  fluid:\n    density: !!python/object/apply:os.system ['touch {m}']\n",
    "module": "effects: !!python/module:os\n",
}


@pytest.mark.parametrize("payload", list(PAYLOADS), ids=list(PAYLOADS))
def test_python_tags_are_refused(payload, tmp_path):
    """A config with python/* tags exits 2 with one line, and nothing is executed."""
    marker = tmp_path / "pwned_marker"
    base = CONFIG.read_text(encoding="utf-8")
    tagged = PAYLOADS[payload].format(m=marker)
    if payload != "top level":
        tagged = base.replace("name: UTS half-car rig (Smith & Zhang)\n", "") + tagged
    path = tmp_path / "evil.yaml"
    path.write_text(tagged, encoding="utf-8")
    for args in (("check-config", path), ("predict", path, "--points", "20", "--out", tmp_path / "out")):
        run = run_his(*args)
        assert run.code == 2, run.describe()
        assert_contract(run, tmp_path / "out" if args[0] == "predict" else None)
        assert str(path) in run.err
    assert not marker.exists()


def test_python_tag_in_set_override_is_not_executed(tmp_path):
    """--set values are read as YAML too: a tag there is never constructed."""
    marker = tmp_path / "pwned_marker"
    run = run_his("check-config", CONFIG, "--set", f'name=!!python/object/apply:os.system ["touch {marker}"]')
    assert_contract(run)
    assert not marker.exists()


def test_yaml_alias_bomb_and_cycle_are_refused_quickly(tmp_path):
    """Billion laughs and a self-referencing alias: exit 2 in well under a minute, no hang."""
    lol = ["lol: &a0 [x, x, x, x, x, x, x, x, x]"] + [f"l{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]"
                                                      for i in range(1, 9)]
    bomb = "\n".join(["laughs:", *("  " + s for s in lol)]) + "\n"
    cycle = "effects: &e {loop: *e}\n"
    base = CONFIG.read_text(encoding="utf-8").replace("effects: {}\n", "")
    for name, extra in (("bomb", bomb), ("cycle", cycle)):
        path = tmp_path / f"{name}.yaml"
        path.write_text(base + extra, encoding="utf-8")
        t0 = time.monotonic()
        run = run_his("check-config", path)
        assert run.code == 2, run.describe()
        assert_contract(run)
        assert time.monotonic() - t0 < 30, name


# ------------------------------------------------------------------------------ defects found, fixed
# Each test below is a minimal reproduction of a defect this suite found, asserting the contract (exit 2,
# one line on stderr naming the input, no output folder).  A new defect goes in here as a strict xfail,
# `pytest.mark.xfail(strict=True, reason="KNOWN BUG: ...")`, until it is fixed.
def config_with(tmp_path: Path, old: str, new: str) -> Path:
    text = CONFIG.read_text(encoding="utf-8")
    assert old in text, old
    path = tmp_path / "rig.yaml"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


@pytest.mark.parametrize("value", ["9" * 400, "10**400 kg", "1" + "0" * 400 + " kg"],
                         ids=["plain integer", "power", "long integer"])
def test_fixed_number_beyond_float_range_in_config(value, tmp_path):
    path = config_with(tmp_path, "sprung_mass: 599.6 kg", f"sprung_mass: {value}")
    assert_contract(run_his("check-config", path))


OPTION_OVERFLOWS = [("--pressure", "10**400 bar"), ("--set", "hydraulics.mean_pressure=10**400 Pa")]


@pytest.mark.parametrize("args", OPTION_OVERFLOWS, ids=["--pressure", "--set"])
def test_fixed_number_beyond_float_range_in_options(args, tmp_path):
    out = tmp_path / "out"
    assert_contract(run_his("predict", CONFIG, *args, "--points", "20", "--out", out), out)


def test_fixed_exponent_tower_hangs(tmp_path):
    path = config_with(tmp_path, "sprung_mass: 599.6 kg", "sprung_mass: 9**9**9 kg")
    assert_contract(run_his("check-config", path, timeout=3))


@pytest.mark.parametrize("old,new", [
    ("half_track: 0.75 m", "half_track: 7.5e8 m"),
    ("sprung_mass: 599.6 kg", "sprung_mass: 6e-18 kg"),
    ("bore: 30.1 mm", "bore: 301 m"),
    ("hose_1: {type: hose, bore: 12.7 mm", "hose_1: {type: hose, bore: 1.27e-299 mm"),
    ("hose_1: {type: hose, bore: 12.7 mm", "hose_1: {type: hose, bore: 1.27e151 mm"),
    ("mean_pressure: 10 bar", "mean_pressure: 1e13 bar"),
], ids=["half_track 7.5e8 m", "sprung_mass 6e-18 kg", "cylinder bore 301 m", "hose bore 1e-299 mm",
        "hose bore 1e151 mm", "mean_pressure 1e13 bar"])
def test_fixed_extreme_config_values_exit_2(old, new, tmp_path):
    out, path = tmp_path / "out", config_with(tmp_path, old, new)
    assert_contract(run_his("predict", path, "--points", "20", "--mass-config", "4", "--out", out), out)


@pytest.mark.parametrize("old,new,key", [
    ("suspension_stiffness: {left: 20.6 kN/m", "suspension_stiffness: {left: 2.06e61 kN/m",
     "mechanics.suspension_stiffness.left"),
    ("density: 870 kg/m^3", "density: 8.7e22 kg/m^3", "hydraulics.fluid.density"),
    ("viscosity: 0.028 Pa*s", "viscosity: 2.8e58 Pa*s", "hydraulics.fluid.viscosity"),
], ids=["stiffness 2e64 N/m", "density 8.7e22", "viscosity 2.8e58"])
def test_fixed_unbounded_config_values_exit_2(old, new, key, tmp_path):
    """These made the model fail (LinAlgError, exit 1); now a plausible range names the key."""
    out, path = tmp_path / "out", config_with(tmp_path, old, new)
    run = run_his("predict", path, "--points", "20", "--mass-config", "4", "--out", out)
    assert_contract(run, out)
    assert run.code == 2 and key in run.err and "plausible range" in run.err, run.describe()


@pytest.mark.parametrize("old,new", [
    ("loss_coefficient: 2.665e9 kg/s/m^4", "loss_coefficient: 2.665e29 kg/s/m^4"),
    ("gas_volume: 241 cm^3", "gas_volume: 2.41e-18 cm^3"),
], ids=["k_v 2.7e29", "gas volume 2.4e-24 m^3"])
def test_fixed_config_values_without_modes_exit_2(old, new, tmp_path):
    out, path = tmp_path / "out", config_with(tmp_path, old, new)
    assert_contract(run_his("predict", path, "--points", "20", "--mass-config", "4", "--out", out), out)


@pytest.mark.parametrize("pressure", [1e15, 1e300])
def test_fixed_recording_with_huge_mean_pressure(pressure, inputs, tmp_path):
    """This made fit-forced fail (LinAlgError, exit 1); now the reader bounds the pressure."""
    rec = Path(shutil.copyfile(inputs["h5"], tmp_path / "sweep.h5"))
    with h5py.File(rec, "r+") as f:
        f.attrs["mean_pressure_Pa"] = np.float64(pressure)
    out = tmp_path / "out"
    run = run_his("fit-forced", CONFIG, rec, "--out", out)
    assert_contract(run, out)
    assert run.code == 2 and "sweep.h5" in run.err and "mean_pressure_Pa" in run.err, run.describe()


def test_recording_below_the_precharge_names_the_recording(inputs, tmp_path):
    rec = Path(shutil.copyfile(inputs["h5"], tmp_path / "sweep.h5"))
    with h5py.File(rec, "r+") as f:
        f.attrs["mean_pressure_Pa"] = np.float64(1e4)  # 0.1 bar gauge, below the 2 bar precharge
    for cmd in ("fit-forced", "diagnose"):
        out = tmp_path / cmd
        run = run_his(cmd, CONFIG, rec, "--out", out)
        assert_contract(run, out)
        assert run.code == 2 and "sweep.h5" in run.err and "precharge" in run.err, run.describe()


@pytest.mark.parametrize("value", ["", "abc"], ids=["empty", "text"])
def test_fixed_transmissibility_amplitude_not_a_number(value, inputs, tmp_path):
    text = inputs["tr_csv"].read_text(encoding="utf-8")
    assert "# amplitude_m: 0.0026\n" in text
    path = tmp_path / "tr.csv"
    path.write_text(text.replace("# amplitude_m: 0.0026\n", f"# amplitude_m: {value}\n"), encoding="utf-8")
    out = tmp_path / "out"
    assert_contract(run_his("fit-forced", CONFIG, path, "--out", out), out)


@pytest.mark.slow
def test_fixed_decay_below_the_precharge_names_the_recording(tmp_path):
    """fit-free blamed `--pressure` (an option nobody gave) for a decay recorded below the precharge."""
    decay = ROOT / "rig_data" / "nominal" / "free-decay_mc1_ao_10bar.h5"
    rec = Path(shutil.copyfile(decay, tmp_path / "d.h5"))
    with h5py.File(rec, "r+") as f:
        f.attrs["mean_pressure_Pa"] = np.float64(1e4)
    out = tmp_path / "out"
    run = run_his("fit-free", CONFIG, rec, "--out", out)
    assert_contract(run, out)
    assert run.code == 2 and "d.h5: mean pressure 0.1 bar" in run.err, run.describe()


def test_fixed_transmissibility_magnitude_that_overflows_eq8(inputs, tmp_path):
    """|T| = 7.6e299 made Eq. 8 overflow and the profile root search fail (exit 1)."""
    lines = inputs["tr_csv"].read_text(encoding="utf-8").splitlines()
    row = next(i for i, line in enumerate(lines) if line.startswith("1.0,"))
    lines[row] = lines[row].rsplit(",", 1)[0] + ",7.62748e+299"
    path = tmp_path / "tr.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    out = tmp_path / "out"
    run = run_his("fit-forced", CONFIG, path, "--out", out)
    assert_contract(run, out)
    assert run.code == 2 and "implausible" in run.err, run.describe()


@pytest.mark.parametrize("sep", ["\x1c", "\u2028", "\x85"], ids=["x1c", "u2028", "x85"])
def test_fixed_key_with_a_unicode_line_separator(sep, tmp_path):
    """str.splitlines splits on these too; they used to break the one error line in two."""
    path = config_with(tmp_path, "effects: {}", f'effects: {{}}\n"k{sep}ey": 1')
    run = run_his("check-config", path)
    assert_contract(run)
    assert run.code == 2, run.describe()


def test_fixed_modal_csv_mass_config_beyond_int64(tmp_path):
    text = PAPER_CSV.read_text(encoding="utf-8")
    assert "\n3,bounce," in text
    path = tmp_path / "modes.csv"
    path.write_text(text.replace("\n3,bounce,", "\n3e+34,bounce,"), encoding="utf-8")
    out = tmp_path / "out"
    assert_contract(run_his("fit-free", CONFIG, path, "--out", out), out)


def test_fixed_key_with_line_break(tmp_path):
    path = config_with(tmp_path, "effects: {}", 'effects: {}\n"bad\\nkey": 1')
    run = run_his("check-config", path)
    assert run.code == 2
    assert len(run.err.strip().splitlines()) == 1, run.err


def test_fixed_warnings_join_the_error_line(inputs, tmp_path):
    """Numerical RuntimeWarnings (huge accelerations) went onto stderr beside the error line."""
    rec = Path(shutil.copyfile(inputs["h5"], tmp_path / "sweep.h5"))
    with h5py.File(rec, "r+") as f:
        for g in f["steps"].values():
            g["acceleration"][...] = g["acceleration"][()] * 1e300
    run = run_his("fit-forced", CONFIG, rec, "--out", tmp_path / "out")
    assert run.code == 2
    assert len(run.err.strip().splitlines()) == 1, run.err


def test_fixed_ctrl_c_exit_status(monkeypatch):
    import hiscli.cli.check_config

    def interrupt(cfg):
        raise KeyboardInterrupt

    monkeypatch.setattr(hiscli.cli.check_config, "config_to_si_dict", interrupt)
    run = run_his("check-config", CONFIG)
    assert run.code == 130 and run.err.strip() == "his: interrupted", run.describe()
