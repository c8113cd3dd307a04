"""Acceptance 6 of issue 25: no internal error on any of its cases.  Each bad case the issue lists is run
through `his import` (and fit-free where the issue saw the fault there): the exit status is 0 (read, with a
warning where one is due) or 2 with one line on stderr naming the file, key or channel, never 1 (an internal
error) and never a traceback.  Fixtures: the synthetic pushes and steps of tests/_import_helpers.py written
by pandas, npTDMS, pyuff and asammdf (the reader libraries' own writers)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import yaml
from _import_helpers import FS, NAMES, forced_map, free_map, pushes, steps, write_csv, write_forced_csv

PREAMBLE = "Messprogramm;Prüfstand HIS\nDatum;24.12.2026\nKanäle;4\n"


def _pushes_csv(d, t_offset=0.0, pressure=None, **edit):
    """Three pushes; `edit`: rig channel -> fn(x, t, times); `pressure`: a pressure_A column (Pa) of that
    mean plus 100 Pa of noise."""
    t, chans, times = pushes(n_push=3)
    for rig, fn in edit.items():
        chans[rig] = fn(chans[rig], t, times)
    if pressure is not None:
        chans["pressure_A"] = pressure + 100.0 * np.random.default_rng(2).standard_normal(t.size)
    write_csv(d / "rec.csv", t + t_offset, chans)
    return d / "rec.csv", times


def _map(d, fn=None, **extra):
    m = free_map(d / "map.yaml", **extra)
    if fn is not None:
        doc = yaml.safe_load(m.read_text())
        fn(doc)
        m.write_text(yaml.safe_dump(doc, allow_unicode=True))
    return m


def _german(d, t_label="Zeit [ms]", **keys):
    """A German export (preamble, semicolons, decimal commas, Latin-1, ms) and a map with only `keys`."""
    t, chans, _ = pushes(n_push=2)
    cols = {t_label: t * 1e3, **{f"{NAMES[c]} [m/s²]": x for c, x in chans.items()}}
    with open(d / "de.csv", "w", encoding="latin-1", newline="") as fh:
        fh.write(PREAMBLE)
        pd.DataFrame(cols).to_csv(fh, sep=";", decimal=",", index=False, float_format="%.10g")

    def edit(doc):
        doc["source"] = {"format": "csv", "time_column": t_label, **keys}
        doc["channels"] = {rig: {"from": NAMES[rig]} for rig in NAMES}

    return [["import", _map(d, edit), d / "de.csv", "--out", d / "o.h5"]]


def _flip(doc):
    doc["channels"]["sprung_right"]["scale"] = -1


def _unit(u, rig="sprung_left"):
    def edit(doc):
        doc["channels"][rig]["unit"] = u
    return edit


def _dropout(x, t, times):
    x = x.copy()
    i = int((times[1] + 0.4) * FS)
    x[i:i + 25] = np.nan
    return x


def _case_uff(d, ids, nodes, n_declared=None):
    import pyuff

    from hiscli.rig.daq import UFF58_HEADER

    t = np.arange(200) / 100.0
    sets = [pyuff.prepare_58(func_type=1, id1=i, rsp_node=n, rsp_dir=3, ref_node=0, ref_dir=0, data=np.sin(t),
                             x=t, abscissa_spacing=1, abscissa_min=0.0, abscissa_inc=0.01,
                             ordinate_axis_units_lab="m/s2", ord_data_type=4, binary=0, **UFF58_HEADER)
            for i, n in zip(ids, nodes, strict=True)]
    p = d / "a.uff"
    pyuff.UFF(str(p)).write_sets(sets, mode="overwrite")
    if n_declared:
        p.write_text(p.read_text().replace("       200         1", f"{n_declared:>10d}         1"))
    return p


def _mdf(d, names):
    from asammdf import MDF, Signal

    t = np.arange(100) / 10.0
    mdf = MDF(version="4.10")
    for n in names:
        mdf.append([Signal(np.sin(t), t, name=n, unit="m/s2")])
    mdf.cut(start=0.05, stop=5.03).save(d / "a.mf4", overwrite=True)
    return d / "a.mf4"


def _tdms_duplicate(d):
    from nptdms import ChannelObject, TdmsWriter

    t, chans, _ = pushes(n_push=2)
    with TdmsWriter(str(d / "a.tdms")) as w:
        w.write_segment([ChannelObject(g, NAMES[c], x, properties={"wf_increment": 1 / FS})
                         for g in ("Front", "Rear") for c, x in chans.items()])
    m = _map(d, lambda doc: doc.update(source={"format": "tdms"}))
    return [["import", m, d / "a.tdms", "--out", d / "o.h5"]]


def _steps_csv(d, back_to_back=False, drive=True):
    pieces, plateaus = steps([2.0, 3.0, 4.0])
    if back_to_back:  # the dwells alone, appended
        pieces = [(t[int(a * FS):int(b * FS)], {k: v[int(a * FS):int(b * FS)] for k, v in ch.items()})
                  for (t, ch), (a, b) in zip(pieces, plateaus, strict=True)]
    t = np.arange(sum(len(p[0]) for p in pieces)) / FS
    ch = {k: np.concatenate([p[1][k] for p in pieces]) for k in pieces[0][1]}
    write_forced_csv(d / "ss.csv", t, ch)
    m = forced_map(d / "ss.yaml")
    if not drive:
        doc = yaml.safe_load(m.read_text())
        del doc["channels"]["drive"]
        doc["setup"]["amplitude"] = "2.6 mm"
        m.write_text(yaml.safe_dump(doc))
    return m, d / "ss.csv"


def _noise_steps(d):
    t = np.arange(int(20 * FS)) / FS
    rng = np.random.default_rng(1)
    write_forced_csv(d / "n.csv", t, {k: 0.02 * rng.standard_normal(t.size) for k in [*NAMES, "drive"]})
    m = forced_map(d / "n.yaml", setup={"steps": [{"frequency": "2 Hz", "start": "2 s", "end": "12 s"}]})
    return [["import", m, d / "n.csv", "--out", d / "o.h5"]]


def _free(d, fn=None, t_offset=0.0, extra=(), **edit):
    src, _ = _pushes_csv(d, t_offset, **edit)
    return [["import", _map(d, fn), src, "--out", d / "o.h5", *extra]]


def _pressure(d, mean_pa, absolute=False):
    """The map's 10 bar against a pressure_A of `mean_pa` (absolute: 1 atm more, and the map says so)."""
    src, _ = _pushes_csv(d, pressure=mean_pa + (101325.0 if absolute else 0.0))

    def edit(doc):
        doc["channels"]["pressure_A"] = {"from": "pressure_A", "unit": "Pa", **({"absolute": True}
                                                                                 if absolute else {})}
    return [["import", _map(d, edit), src, "--out", d / "o.h5"]]


def _mass7(d, config_path):
    src, _ = _pushes_csv(d)
    m = _map(d, lambda doc: doc["setup"].update(mass_config=7))
    return [["import", m, src, "--out", d / "o.h5"],
            ["fit-free", config_path, d / "o.h5", "--no-figures", "--out", d / "ff"]]


def _exclude(d):
    src, times = _pushes_csv(d, wheel_left=_dropout)
    m = _map(d, lambda doc: doc.update(exclude=[{"event": "001", "reason": "dropout"}]))
    return [["import", m, src, "--out", d / "o.h5"]]


CASES = {  # name: (make(d, config_path) -> commands, the exit status the last one must give)
    "mdf cut file, rate by the median step": (lambda d, c: [["import", "--list", _mdf(d, ["acc"])]], 0),
    "mdf duplicate names": (lambda d, c: [["import", "--list", _mdf(d, ["acc", "acc"])]], 0),
    "tdms duplicate names mapped": (lambda d, c: _tdms_duplicate(d), 2),
    "uff node:direction shared": (lambda d, c: [["import", "--list", _case_uff(d, ["a", "b"], [11, 11])]], 0),
    "uff header declares 2.5 M points": (
        lambda d, c: [["import", "--list", _case_uff(d, ["a"], [11], 2_500_000)]], 0),
    "m/s2 as the map's unit": (lambda d, c: _free(d, _unit("m/s2")), 0),
    "the map's unit another dimension": (lambda d, c: _free(d, _unit("bar")), 2),
    "G as a unit": (lambda d, c: _free(d, _unit("G")), 2),
    "V without a sensitivity": (lambda d, c: _free(d, _unit("V")), 2),
    "given steps on pure noise": (lambda d, c: _noise_steps(d), 2),
    "a dropout, file time 1000 s": (lambda d, c: _free(d, t_offset=1000.0, wheel_left=_dropout), 2),
    "the dropout's push excluded": (lambda d, c: _exclude(d), 0),
    "back-to-back steps with drive": (
        lambda d, c: [["import", *_steps_csv(d, True), "--out", d / "o.h5"]], 0),
    "back-to-back steps without drive": (
        lambda d, c: [["import", *_steps_csv(d, True, False), "--out", d / "o.h5"]], 0),
    "german export, every key": (lambda d, c: _german(d, delimiter=";", decimal=",", encoding="latin-1",
                                                      skip_rows=3, time_unit="ms"), 0),
    "german export, no encoding": (lambda d, c: _german(d, delimiter=";", decimal=",", skip_rows=3,
                                                        time_unit="ms"), 2),
    "german export, no skip_rows": (lambda d, c: _german(d, delimiter=";", decimal=",", encoding="latin-1",
                                                         time_unit="ms"), 2),
    "german export, no decimal": (lambda d, c: _german(d, delimiter=";", encoding="latin-1", skip_rows=3,
                                                       time_unit="ms"), 2),
    "german export, time in ms unstated": (
        lambda d, c: _german(d, "Zeit", delimiter=";", decimal=",", encoding="latin-1", skip_rows=3), 2),
    "german export, time column named without its [ms]": (
        lambda d, c: _german(d, delimiter=";", decimal=",", encoding="latin-1", skip_rows=3,
                             time_column="Zeit"), 0),
    "a flipped sensor": (lambda d, c: _free(d, _flip), 2),
    "a flipped sensor, polarity warn": (
        lambda d, c: _free(d, lambda doc: (_flip(doc), doc.update(checks={"polarity": "warn"}))), 0),
    "a pressure 40 % off its mean": (lambda d, c: _pressure(d, 6e5), 2),
    "an absolute pressure, 15 % off": (lambda d, c: _pressure(d, 1.15e6, absolute=True), 0),
    "mass config 7 with --config": (lambda d, c: _free(d, lambda doc: doc["setup"].update(mass_config=7),
                                                       extra=("--config", c)), 2),
    "mass config 7, then fit-free": (_mass7, 2),
}


WORDS = {  # what the one line of each refusal names
    "tdms duplicate names mapped": "('Front/AI0 body L', 'Rear/AI0 body L')",
    "the map's unit another dimension": "channels.sprung_left.unit: unit 'bar' is not an acceleration",
    "G as a unit": "did you mean 'g'?",
    "V without a sensitivity": "a voltage channel needs a sensitivity",
    "given steps on pure noise": "setup.steps.0: 2–12 s holds no steady sine",
    "a dropout, file time 1000 s": "wheel_left: 25 NaN sample(s) at t = 1011.400 s",
    "german export, no encoding": "set source.encoding",
    "german export, no skip_rows": "set source.skip_rows: 3",
    "german export, no decimal": 'set source.decimal: ","',
    "german export, time in ms unstated": "source.time_unit: ms",
    "a flipped sensor": "sprung_right: polarity disagrees",
    "a pressure 40 % off its mean": "pressure_A: mean 6 bar (gauge) is -40 % off",
    "mass config 7 with --config": "setup.mass_config: mass config 7 is not in the config",
    "mass config 7, then fit-free": "o.h5: mass_config: mass config 7 is not in the config",
}


@pytest.mark.parametrize("case", list(CASES))
def test_no_internal_error(run_his, tmp_path, config_path, case):
    make, expected = CASES[case]
    cmds = make(tmp_path, config_path)
    for cmd in cmds[:-1]:
        code, _, err = run_his(*cmd)
        assert code == 0, (cmd, err)
    code, _, err = run_his(*cmds[-1])
    assert "Traceback" not in err and "internal error" not in err.lower(), err
    assert code == expected, (case, code, err)
    if code == 2:
        (line,) = err.strip().splitlines()
        assert line.startswith("his: error: "), line
        assert WORDS[case] in line, (WORDS[case], line)
