"""CSV dialects (delimiter, decimal comma, encoding, preamble, time unit), rates by the median step, names
that match two channels, truncated records and quiet reader libraries (specs/daq-import.md, "Files as labs
really write them").  Fixtures by pandas, npTDMS, pyuff and asammdf; the records are synthetic."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import yaml
from _import_helpers import FS, NAMES, free_map, pushes, write_csv

from hiscli.io.daq import SourceOptions, read_source

GERMAN = {"format": "csv", "delimiter": ";", "decimal": ",", "encoding": "latin-1", "skip_rows": 3,
          "time_column": "Zeit [ms]"}
PREAMBLE = ["Messprogramm;Prüfstand HIS;Versuch 7", "Datum;24.12.2026", "Kanäle;4"]


def write_german(path, t, chans, preamble=PREAMBLE, t_label="Zeit [ms]", t_factor=1e3):
    """A German export: a preamble, semicolons, decimal commas, Latin-1, time in ms, m/s² in the header."""
    cols = {t_label: t * t_factor, **{f"{NAMES[c]} [m/s²]": x for c, x in chans.items()}}
    with open(path, "w", encoding="latin-1", newline="") as fh:
        fh.writelines(line + "\n" for line in preamble)
        pd.DataFrame(cols).to_csv(fh, sep=";", decimal=",", index=False, float_format="%.10g")
    return path


def german_map(path, source=None, **extra):
    m = free_map(path, **extra)
    doc = yaml.safe_load(m.read_text())
    doc["source"] = dict(GERMAN if source is None else source)
    doc["channels"] = {rig: {"from": NAMES[rig]} for rig in NAMES}  # no unit: the file's m/s² is used
    m.write_text(yaml.safe_dump(doc, allow_unicode=True))
    return m


@pytest.fixture
def record(tmp_path):
    t, chans, times = pushes()
    return tmp_path, t, chans, times


def _one_error(run_his, args, *words):
    code, out, err = run_his(*args)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("his: error: "), err
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


def test_a_german_export_reads_as_the_plain_csv(run_his, record):
    d, t, chans, times = record
    write_csv(d / "plain.csv", t, chans)
    write_german(d / "de.csv", t, chans)
    src = read_source(d / "de.csv", SourceOptions(**{k: v for k, v in GERMAN.items() if k != "format"}))
    ch = src.get("AI0 body L", "test")  # the header's name without its [unit]
    assert ch.name == "AI0 body L [m/s²]" and ch.unit == "m/s²"
    assert ch.rate_hz == pytest.approx(FS, rel=1e-9) and ch.t0_s == 0.0  # ms -> s from the header
    np.testing.assert_allclose(ch.values, chans["sprung_left"], rtol=1e-9, atol=1e-12)
    code, _, err = run_his("import", free_map(d / "plain.yaml", source={"time_column": "Time [s]"}),
                           d / "plain.csv", "--out", d / "plain.h5")
    assert code == 0, err
    code, _, err = run_his("import", german_map(d / "de.yaml"), d / "de.csv", "--out", d / "de.h5")
    assert code == 0, err
    a = json.loads((d / "plain.h5.import.json").read_text())["events"]
    b = json.loads((d / "de.h5.import.json").read_text())["events"]
    assert [e["start_s"] for e in b] == pytest.approx([e["start_s"] for e in a], abs=1e-9)
    from hiscli.io.recording import read_recording

    ra, rb = read_recording(d / "plain.h5"), read_recording(d / "de.h5")
    for ea, eb in zip(ra.events, rb.events, strict=True):
        np.testing.assert_allclose(eb.acceleration, ea.acceleration, rtol=1e-8, atol=1e-10)


def test_latin1_without_the_encoding_key_names_the_byte_and_the_key(run_his, record):
    d, t, chans, _ = record
    src = write_german(d / "de.csv", t, chans)
    m = german_map(d / "m.yaml", source={k: v for k, v in GERMAN.items() if k != "encoding"})
    offset = src.read_bytes().index("ü".encode("latin-1"))  # in "Prüfstand", line 1
    line = _one_error(run_his, ["import", m, src, "--out", d / "o.h5"], "de.csv", "byte 0xfc",
                      f"offset {offset}", "source.encoding", "latin-1")
    assert "line 1" in line and not list(d.glob("o.h5*"))


def test_a_preamble_without_skip_rows_asks_for_skip_rows(run_his, record):
    d, t, chans, _ = record
    src = write_german(d / "de.csv", t, chans)
    m = german_map(d / "m.yaml", source={k: v for k, v in GERMAN.items() if k != "skip_rows"})
    _one_error(run_his, ["import", m, src, "--out", d / "o.h5"], "de.csv", "preamble", "source.skip_rows: 3")
    # skip_rows too small: pandas' tokenizer fails (a data row has more fields than the row taken as the
    # header); its raw error never comes alone
    m2 = german_map(d / "m2.yaml", source={**GERMAN, "skip_rows": 1})
    line = _one_error(run_his, ["import", m2, src, "--out", d / "o.h5"], "de.csv", "cannot read as CSV",
                      "a preamble before the header row? set source.skip_rows: 3")
    assert "(line 4 has 5 fields, the header row (line 2) 2)" in line and "tokenizing" not in line
    # a preamble line with the data's number of fields passes for the header: the time column is found
    write_german(d / "odd.csv", t, chans, preamble=["Kanal;1;2;3;4"])
    m3 = german_map(d / "m3.yaml", source={k: v for k, v in GERMAN.items() if k != "skip_rows"})
    _one_error(run_his, ["import", m3, d / "odd.csv", "--out", d / "o.h5"], "odd.csv: source.time_column",
               "'Zeit [ms]' is not a column", "line 2: set source.skip_rows: 1")


def test_decimal_commas_without_the_decimal_key_say_so(run_his, record):
    d, t, chans, _ = record
    src = write_german(d / "de.csv", t, chans)
    m = german_map(d / "m.yaml", source={k: v for k, v in GERMAN.items() if k != "decimal"})
    _one_error(run_his, ["import", m, src, "--out", d / "o.h5"], "de.csv: AI0 body L [m/s²]", "not a number",
               'source.decimal: ","')


@pytest.mark.parametrize("sep", [",", ";", "\t"])
def test_the_delimiter_is_sniffed(tmp_path, sep):
    t, chans, _ = pushes(n_push=1)
    p = tmp_path / "x.csv"
    pd.DataFrame({"Time [s]": t, **{NAMES[c]: x for c, x in chans.items()}}).to_csv(p, sep=sep, index=False)
    src = read_source(p, SourceOptions(time_column="Time [s]"))
    assert set(src.channels) == set(NAMES.values())
    np.testing.assert_allclose(src.channels["AI1 body R"].values, chans["sprung_right"], rtol=1e-12)


def test_time_in_ms(run_his, record):
    d, t, chans, _ = record
    # the header states [ms]: read as ms; the header states nothing: time_unit says it
    write_german(d / "ms.csv", t, chans, t_label="Zeit", preamble=[])
    src = {**GERMAN, "time_column": "Zeit", "skip_rows": 0}
    _one_error(run_his, ["import", german_map(d / "m.yaml", source=src), d / "ms.csv", "--out", d / "o.h5"],
               "ms.csv", "sample rate 0.5 Hz", "source.time_unit: ms")
    m2 = german_map(d / "m2.yaml", source={**src, "time_unit": "ms"})
    code, _, err = run_his("import", m2, d / "ms.csv", "--out", d / "o.h5")
    assert code == 0, err
    from hiscli.io.recording import read_recording

    assert read_recording(d / "o.h5").sample_rate_Hz == pytest.approx(FS, rel=1e-9)


def test_the_rate_is_the_median_step_on_a_cut_mdf(tmp_path):
    from asammdf import MDF, Signal

    t = np.arange(100) / 10.0
    mdf = MDF(version="4.10")
    mdf.append([Signal(np.sin(t), t, name="acc", unit="m/s2")])
    cut = mdf.cut(start=0.05, stop=5.03)  # asammdf keeps samples at 0.05 and 5.03: short end steps
    cut.save(tmp_path / "cut.mf4", overwrite=True)
    src = read_source(tmp_path / "cut.mf4")
    ts = MDF(str(tmp_path / "cut.mf4")).get("acc").timestamps
    assert (len(ts) - 1) / (ts[-1] - ts[0]) == pytest.approx(10.24, abs=0.01)  # the old (n-1)/span
    assert src.channels["acc"].rate_hz == pytest.approx(10.0, rel=1e-9)
    ((name, _, msg),) = src.warnings
    assert name == "acc" and "not uniform within 0.1%" in msg and "t = 0.05 s" in msg


def test_a_jittery_time_column_is_a_warning_naming_where(run_his, record):
    d, t, chans, _ = record
    t = t + 100.0  # the file's own clock: messages add its start
    tj = t.copy()
    tj[5000] += 0.2 / FS  # one stamp 20 % late: not a gap (> 50 %), not uniform
    write_csv(d / "j.csv", tj, chans)
    code, _, err = run_his("import", free_map(d / "m.yaml"), d / "j.csv", "--out", d / "o.h5")
    assert code == 0, err
    assert "his: warning: " in err and "not uniform within 0.1%" in err and "t = 109.998 s" in err
    doc = json.loads((d / "o.h5.import.json").read_text())
    (w,) = [c for c in doc["checks"] if c["check"] == "source"]
    assert w["severity"] == "warning" and doc["events"][0]["start_s"] > 100


def test_error_times_are_in_the_files_own_time(run_his, record):
    d, t, chans, times = record
    x = chans["wheel_left"].copy()
    i = int((times[1] + 0.4) * FS)
    x[i:i + 25] = np.nan
    write_csv(d / "nan.csv", t + 1000.0, {**chans, "wheel_left": x})
    _one_error(run_his, ["import", free_map(d / "m.yaml"), d / "nan.csv", "--out", d / "o.h5"],
               "25 NaN", f"t = {1000 + times[1] + 0.4:.3f} s", "inside event 001 (1010.")


def test_warning_lines_and_the_import_json_keep_one_clock(run_his, record):
    """A dropout in idle time of a file whose clock starts at 1000 s: the stderr line, the check in
    .import.json and the events all in the file's own time."""
    d, t, chans, times = record
    x = chans["wheel_right"].copy()
    x[int(1.0 * FS):int(1.0 * FS) + 5] = np.nan  # before the first push's pre-trigger
    write_csv(d / "idle.csv", t + 1000.0, {**chans, "wheel_right": x})
    code, _, err = run_his("import", free_map(d / "m.yaml"), d / "idle.csv", "--out", d / "o.h5")
    assert code == 0, err
    assert "wheel_right: 5 NaN sample(s) at t = 1001.000 s" in err
    doc = json.loads((d / "o.h5.import.json").read_text())
    (nan,) = [c for c in doc["checks"] if c["check"] == "nan"]
    assert nan["t_s"] == pytest.approx(1001.0)
    starts = [e["start_s"] + e["impulse_time_s"] for e in doc["events"]]
    assert starts == pytest.approx([1000.0 + tp + 0.12 for tp in times], abs=0.02)  # the first peaks


def _uff58(**kw):
    import pyuff

    from hiscli.rig.daq import UFF58_HEADER

    t = np.arange(kw.pop("n", 200)) / 100.0
    base = dict(func_type=1, ref_node=0, ref_dir=0, data=np.sin(t), x=t, abscissa_spacing=1, abscissa_min=0.0,
                abscissa_inc=0.01, ordinate_axis_units_lab="m/s2", ord_data_type=4, binary=0, **UFF58_HEADER)
    return pyuff.prepare_58(**{**base, **kw})


def test_a_truncated_uff_record_is_a_warning(run_his, tmp_path):
    import pyuff

    p = tmp_path / "t.uff"
    pyuff.UFF(str(p)).write_sets([_uff58(id1="acc", rsp_node=11, rsp_dir=3, n=42)], mode="overwrite")
    text = p.read_text()
    assert text.count("        42         1") == 1
    p.write_text(text.replace("        42         1", "   2500000         1"))  # the header declares 2.5 M
    src = read_source(p)
    assert len(src.channels["acc"].values) == 42
    ((name, t, msg),) = src.warnings
    assert name == "acc" and "declares 2500000 points but it holds 42" in msg and t == pytest.approx(0.42)
    code, out, err = run_his("import", "--list", p)  # --list says so too
    assert code == 0 and out.count("\n") == 1 and err == f"his: warning: {p}: acc: {msg}\n"


def test_names_that_match_two_channels_are_refused_and_long_names_work(tmp_path):
    import pyuff
    from asammdf import MDF, Signal
    from nptdms import ChannelObject, TdmsWriter

    from hiscli.errors import InputError

    x = np.sin(np.arange(500) / 50.0)
    with TdmsWriter(str(tmp_path / "a.tdms")) as w:
        w.write_segment([ChannelObject(g, "acc", x * k, properties={"wf_increment": 0.002})
                         for k, g in ((1, "Front"), (2, "Rear"))] +
                        [ChannelObject("Rear", "lvdt", x, properties={"wf_increment": 0.002})])
    pyuff.UFF(str(tmp_path / "a.uff")).write_sets(
        [_uff58(id1="body L", rsp_node=11, rsp_dir=3), _uff58(id1="body R", rsp_node=11, rsp_dir=3)],
        mode="overwrite")
    mdf = MDF(version="4.10")
    t = np.arange(500) / 500.0
    mdf.append([Signal(x, t, name="acc", unit="g")])
    mdf.append([Signal(2 * x, t, name="acc", unit="g"), Signal(x, t, name="speed", unit="m/s")])
    mdf.save(tmp_path / "a.mf4", overwrite=True)
    cases = [("a.tdms", "acc", ["Front/acc", "Rear/acc"], "Rear/acc", "lvdt"),
             ("a.uff", "11:+3", ["body L", "body R"], "body R", "body L"),
             ("a.mf4", "acc", ["0/acc", "1/acc"], "1/acc", "speed")]
    for file, ambiguous, both, long, unique in cases:
        src = read_source(tmp_path / file)
        with pytest.raises(InputError) as err:
            src.get(ambiguous, "channels.sprung_left.from")
        assert all(repr(b) in str(err.value) for b in both), str(err.value)
        assert "channels.sprung_left.from" in str(err.value)
        got = src.get(long, "test").values
        np.testing.assert_allclose(got, 2 * x if file != "a.uff" else np.sin(np.arange(200) / 100.0))
        assert src.get(unique, "test").name.endswith(unique)  # Rear/lvdt


def test_nothing_pyuff_prints_reaches_stdout(run_his, tmp_path):
    """pyuff prints debug dumps reading a group dataset (2467); `his import --list` prints its lines only."""
    import pyuff

    groups = {"group_number": 1, "group_name": "sensors", "entity_type_code": np.array([8, 8]),
              "entity_tag": np.array([11, 12]), "entity_node_leaf_id": np.array([2, 2]),
              "entity_component_id": np.array([0, 0]),
              **{f"active_{k}_no_for_group": 0 for k in ("constraint_set", "restraint_set", "load_set",
                                                         "dof_set", "temperature_set", "contact_set")}}
    p = tmp_path / "g.uff"
    sets = [{"type": 2467, "groups": [groups]}, _uff58(id1="acc", rsp_node=11, rsp_dir=3)]
    pyuff.UFF(str(p)).write_sets(sets, mode="overwrite")
    code, out, err = run_his("import", "--list", p)
    assert code == 0, err
    assert out == f"{p}\tacc\tm/s2\t100 Hz\t200 samples\n" and err == ""
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        pyuff.UFF(str(p)).read_sets()
    assert len(buf.getvalue()) > 100  # the dump that `his` keeps out of its output
    # and a whole import of such a file prints its one summary line
    t, chans, times = pushes()
    rec = tmp_path / "rec.uff"
    sets = [{"type": 2467, "groups": [groups]}] + [
        _uff58(id1=NAMES[c], rsp_node=k + 1, rsp_dir=3, data=x, x=t, abscissa_inc=1 / FS, n=t.size)
        for k, (c, x) in enumerate(chans.items())]
    pyuff.UFF(str(rec)).write_sets(sets, mode="overwrite")
    m = free_map(tmp_path / "m.yaml", source={"format": "uff", "time_column": None})
    code, out, err = run_his("import", m, rec, "--out", tmp_path / "o.h5")
    assert code == 0, err
    assert out == f"his import: 1 source(s), {len(times)} events, 0 warning(s) -> {tmp_path / 'o.h5'}\n"
    assert "his: warning" not in err and all(ln.startswith("his: info: ") for ln in err.splitlines())


def test_a_truncated_tdms_warns_through_his_only(run_his, tmp_path):
    """npTDMS logs a cut-off last segment through its own handlers; `his` turns it into its warnings."""
    from nptdms import ChannelObject, TdmsWriter

    p = tmp_path / "full.tdms"
    with TdmsWriter(str(p)) as w:
        w.write_segment([ChannelObject("Rig", "acc", np.arange(1000.0), properties={"wf_increment": 0.002})])
    cut = tmp_path / "cut.tdms"
    cut.write_bytes(p.read_bytes()[:-1203])  # 150 samples and a few bytes short
    code, out, err = run_his("import", "--list", cut)
    assert code == 0 and out == f"{cut}\tacc\t-\t500 Hz\t849 samples\n", (out, err)
    lines = err.strip().splitlines()
    assert lines and all(ln.startswith(f"his: warning: {cut}: the tdms reader says: ") for ln in lines), err
    assert any("less data than expected" in ln for ln in lines)
