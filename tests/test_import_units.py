"""Units in the import: the spellings files use, errors that name the nearest unit and what a voltage needs,
and the map's unit checked against the unit the file states (TDMS unit_string, UFF ordinate label, MDF
channel unit, CSV header brackets).  Synthetic records; fixtures by each library's own writer."""

from __future__ import annotations

import json

import numpy as np
import pytest
from _import_helpers import FS, NAMES, free_map, pushes

from hiscli.io.daq import read_source
from hiscli.io.importmap import G0, ChannelMap, resolve_unit, unit_factor
from hiscli.units import parse_quantity


@pytest.mark.parametrize(("unit", "dim", "factor"), [
    ("m/s2", "acceleration", 1.0), ("m/s²", "acceleration", 1.0), ("m/s^2", "acceleration", 1.0),
    ("mm/s2", "acceleration", 1e-3), ("m s-2", "acceleration", 1.0), ("g", "acceleration", G0),
    ("bar(g)", "pressure", 1e5), ("barg", "pressure", 1e5), ("bar", "pressure", 1e5),
    ("psig", "pressure", 6894.757293168361), ("µm", "length", 1e-6), ("mV", "voltage", 1e-3),
    ("Volts", "voltage", 1.0), ("Âµm", "length", 1e-6), ("Meter", "length", 1.0)])  # npTDMS's raw1.tdms
def test_the_spellings_files_use(unit, dim, factor):
    assert unit_factor(unit, dim) == pytest.approx(factor, rel=1e-12)


def test_unit_errors_name_the_nearest_unit_and_what_a_voltage_needs():
    with pytest.raises(ValueError, match=r"unit 'G' is not an acceleration .*did you mean 'g'\?"):
        unit_factor("G", "acceleration")
    with pytest.raises(ValueError, match=r"did you mean 'bar'\?"):
        unit_factor("barr", "pressure")
    with pytest.raises(ValueError, match=r"a voltage channel needs a sensitivity .*10.2 mV/\(m/s\^2\)"):
        unit_factor("V", "acceleration")
    with pytest.raises(ValueError, match=r"is not an area"):
        parse_quantity("3 m", "area")
    for unit, dim in (("mm", "acceleration"), ("g", "pressure"), ("V", "length")):
        with pytest.raises(ValueError) as err:
            unit_factor(unit, dim)
        assert " a acceleration" not in str(err.value) and " a inertia" not in str(err.value)


def test_a_map_unit_G_is_one_line_naming_the_key(run_his, tmp_path):
    from _import_helpers import write_csv

    t, chans, _ = pushes(n_push=1)
    write_csv(tmp_path / "r.csv", t, chans)
    m = free_map(tmp_path / "m.yaml", channels={"sprung_left": {"from": NAMES["sprung_left"], "unit": "G"}})
    code, _, err = run_his("import", m, tmp_path / "r.csv", "--out", tmp_path / "o.h5")
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "channels.sprung_left.unit" in err and "did you mean 'g'?" in err


def _tdms(path, t, chans, units):
    from nptdms import ChannelObject, TdmsWriter

    with TdmsWriter(str(path)) as w:
        w.write_segment([ChannelObject("Rig", NAMES[c], x, properties={
            "wf_increment": 1 / FS, "wf_start_offset": 0.0, "unit_string": units.get(c, "m/s^2")})
            for c, x in chans.items()])
    return path


def _map(path, **channels):
    chans = {c: {"from": NAMES[c], **channels.get(c, {"unit": "m/s^2"})} for c in NAMES}
    return free_map(path, source={"format": "tdms", "time_column": None}, channels=chans)


def test_the_maps_unit_is_checked_against_the_files(run_his, tmp_path):
    t, chans, _ = pushes()
    src = _tdms(tmp_path / "r.tdms", t, {**chans, "sprung_left": chans["sprung_left"] / G0},
                {"sprung_left": "g", "wheel_right": "mm"})
    # another dimension: an error naming the map key, both units and the channel
    code, _, err = run_his("import", _map(tmp_path / "a.yaml"), src, "--out", tmp_path / "a.h5")
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "channels.wheel_right.unit" in err and "the map says 'm/s^2'" in err and "'mm' (a length)" in err
    # the same dimension is converted from the file's unit (with a warning); no map unit: the file's
    m = _map(tmp_path / "b.yaml", sprung_left={"unit": "m/s^2"}, sprung_right={},
             wheel_right={"unit": "mm/s^2"})
    src2 = _tdms(tmp_path / "r2.tdms", t, {**chans, "sprung_left": chans["sprung_left"] / G0,
                                            "sprung_right": chans["sprung_right"] / G0},
                 {"sprung_left": "g", "sprung_right": "g"})
    code, _, err = run_his("import", m, src2, "--out", tmp_path / "b.h5")
    assert code == 0, err
    assert "the map says unit 'm/s^2' but" in err and "AI0 body L is in 'g': read in 'g'" in err
    assert "wheel_right" in err and "read in 'm/s^2'" in err
    from hiscli.io.recording import read_recording

    rec = read_recording(tmp_path / "b.h5")
    doc = json.loads((tmp_path / "b.h5.import.json").read_text())
    ev, info = rec.events[0], doc["events"][0]
    i0 = int(round(info["start_s"] * FS))
    for c in ("sprung_left", "sprung_right", "wheel_right"):  # in m/s² as written (g0 exact), up to
        got = rec.channel(ev.acceleration, c)                  # the offset and drift removed (a line)
        si = chans[c][i0:i0 + len(got)]
        n = np.arange(len(got))
        diff = got - si
        resid = diff - np.polyval(np.polyfit(n, diff, 1), n)
        assert np.max(np.abs(resid)) < 1e-9 * np.max(np.abs(si)), c  # 1e-3 (mm/s² read as m/s²) fails


def test_a_volt_channel_without_a_sensitivity(run_his, tmp_path):
    t, chans, _ = pushes(n_push=1)
    src = _tdms(tmp_path / "r.tdms", t, chans, {"sprung_right": "V"})
    m = _map(tmp_path / "m.yaml", sprung_right={})
    code, _, err = run_his("import", m, src, "--out", tmp_path / "o.h5")
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "channels.sprung_right.unit" in err and "is in 'V' (a voltage)" in err
    assert "needs a sensitivity (channels.sprung_right.sensitivity" in err


def test_every_reader_states_its_unit_and_the_check_uses_it(tmp_path):
    """UFF ordinate label, MDF channel unit, TDMS unit_string, CSV header: `mm/s2` read as 1e-3 m/s²."""
    import pandas as pd
    import pyuff
    from asammdf import MDF, Signal

    from hiscli.rig.daq import UFF58_HEADER

    t = np.arange(100) / 100.0
    x = np.sin(t)
    pyuff.UFF(str(tmp_path / "a.uff")).write_sets([pyuff.prepare_58(
        func_type=1, id1="acc", rsp_node=1, rsp_dir=3, ref_node=0, ref_dir=0, data=x, x=t, abscissa_spacing=1,
        abscissa_min=0.0, abscissa_inc=0.01, ordinate_axis_units_lab="mm/s2", ord_data_type=4, binary=0,
        **UFF58_HEADER)], mode="overwrite")
    mdf = MDF(version="4.10")
    mdf.append([Signal(x, t, name="acc", unit="mm/s2")])
    mdf.save(tmp_path / "a.mf4", overwrite=True)
    _tdms(tmp_path / "a.tdms", t, {"sprung_left": x}, {"sprung_left": "mm/s2"})
    pd.DataFrame({"Time [s]": t, "acc [mm/s2]": x}).to_csv(tmp_path / "a.csv", index=False)
    from hiscli.io.daq import SourceOptions

    for file, name in (("a.uff", "acc"), ("a.mf4", "acc"), ("a.tdms", NAMES["sprung_left"]),
                       ("a.csv", "acc")):
        ch = read_source(tmp_path / file, SourceOptions(time_column="Time [s]")).get(name, "test")
        assert ch.unit == "mm/s2", file
        fac, si, note = resolve_unit("sprung_left", ChannelMap(**{"from": name}), ch.unit, file)
        assert (fac, si, note) == (pytest.approx(1e-3, rel=1e-12), "m/s^2", None), file
        with pytest.raises(ValueError, match="'mm/s2' \\(an acceleration\\)"):
            resolve_unit("drive", ChannelMap(**{"from": name, "unit": "mm"}), ch.unit, file)
