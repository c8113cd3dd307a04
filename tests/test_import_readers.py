"""Readers: fixtures written by each library's own writer; `his import --list`; units in the map."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hiscli.io.daq import read_source
from hiscli.io.importmap import G0, ChannelMap, channel_factor, unit_factor

FS = 1000.0
N = 2000


def _signals():
    t = np.arange(N) / FS
    return t, {"acc": np.sin(2 * np.pi * 3 * t), "lvdt": 2.0 * np.cos(2 * np.pi * 3 * t)}


def test_csv_reader_by_pandas_to_csv(tmp_path):
    t, s = _signals()
    p = tmp_path / "a.csv"
    pd.DataFrame({"Time [s]": t, "acc [g]": s["acc"], "lvdt [mm]": s["lvdt"]}).to_csv(p, index=False)
    from hiscli.io.daq import SourceOptions

    src = read_source(p, SourceOptions(time_column="Time [s]"))
    ch = src.channels["acc [g]"]
    assert ch.unit == "g" and ch.rate_hz == pytest.approx(FS, rel=1e-9)
    np.testing.assert_allclose(ch.values, s["acc"], rtol=1e-12)
    assert "Time [s]" not in src.channels


def test_tdms_reader_by_tdmswriter(tmp_path):
    from nptdms import ChannelObject, TdmsWriter

    t, s = _signals()
    p = tmp_path / "a.tdms"
    with TdmsWriter(str(p)) as w:
        w.write_segment([ChannelObject("Rig", "acc", s["acc"], properties={"wf_increment": 1 / FS,
                                                                           "unit_string": "g"}),
                         ChannelObject("Rig", "lvdt", s["lvdt"], properties={"wf_increment": 1 / FS,
                                                                             "unit_string": "mm"})])
    src = read_source(p)
    assert set(src.channels) == {"acc", "lvdt"}  # one group: bare channel names
    assert src.channels["lvdt"].unit == "mm" and src.channels["lvdt"].rate_hz == pytest.approx(FS)
    np.testing.assert_array_equal(src.channels["acc"].values, s["acc"])


def test_uff58_reader_by_pyuff(tmp_path):
    import pyuff

    from hiscli.rig.daq import UFF58_HEADER  # zeros for the header fields the writer requires

    t, s = _signals()
    p = tmp_path / "a.uff"
    sets = [pyuff.prepare_58(func_type=1, id1="acc", rsp_node=11, rsp_dir=3, ref_node=0, ref_dir=0,
                             data=s["acc"], x=t, abscissa_spacing=1, abscissa_min=0.0, abscissa_inc=1 / FS,
                             ordinate_axis_units_lab="g", ord_data_type=4, binary=0, **UFF58_HEADER),
            pyuff.prepare_58(func_type=1, id1="", rsp_node=12, rsp_dir=-3, ref_node=0, ref_dir=0,
                             data=s["lvdt"], x=t, abscissa_spacing=1, abscissa_min=0.0, abscissa_inc=1 / FS,
                             ordinate_axis_units_lab="mm", ord_data_type=4, binary=0, **UFF58_HEADER)]
    pyuff.UFF(str(p)).write_sets(sets, mode="overwrite")
    src = read_source(p)
    assert src.channels["acc"].rate_hz == pytest.approx(FS, rel=1e-5)
    np.testing.assert_allclose(src.channels["acc"].values, s["acc"], atol=1e-10)
    # named by node:direction when id1 is empty, and the id1 channel also by its node:direction
    assert src.get("12:-3", "test").unit == "mm"
    assert src.get("11:+3", "test").name == "acc"


def test_mdf_reader_by_mdf_append(tmp_path):
    from asammdf import MDF, Signal

    t, s = _signals()
    p = tmp_path / "a.mf4"
    mdf = MDF(version="4.10")
    mdf.append([Signal(s["acc"], t, name="acc", unit="g"), Signal(s["lvdt"], t, name="lvdt", unit="mm")])
    mdf.save(str(p), overwrite=True)
    mdf.close()
    src = read_source(p)
    assert src.channels["acc"].unit == "g" and src.channels["acc"].rate_hz == pytest.approx(FS, rel=1e-9)
    np.testing.assert_array_equal(src.channels["lvdt"].values, s["lvdt"])


def test_list_shows_channels_units_and_rates(run_his, tmp_path):
    from nptdms import ChannelObject, TdmsWriter

    t, s = _signals()
    p = tmp_path / "a.tdms"
    with TdmsWriter(str(p)) as w:
        w.write_segment([ChannelObject("Rig", "acc", s["acc"], properties={"wf_increment": 1 / FS,
                                                                           "unit_string": "g"}),
                         ChannelObject("Rig", "lvdt", s["lvdt"][::10], properties={"wf_increment": 10 / FS,
                                                                                   "unit_string": "mm"})])
    q = tmp_path / "b.csv"
    pd.DataFrame({"Time [s]": t, "AI0 [V]": s["acc"]}).to_csv(q, index=False)
    code, out, err = run_his("import", "--list", p, q)
    assert code == 0, err
    lines = out.strip().splitlines()
    assert len(lines) == 4  # one a line: acc, lvdt, Time, AI0
    acc = next(x for x in lines if "\tacc\t" in x)
    assert "\tg\t" in acc and "1000 Hz" in acc and "2000 samples" in acc
    lvdt = next(x for x in lines if "lvdt" in x)
    assert "\tmm\t" in lvdt and "100 Hz" in lvdt


def test_g_is_standard_gravity_on_accelerations_only():
    assert unit_factor("g", "acceleration") == 9.80665 == G0
    assert unit_factor("mg", "acceleration") == pytest.approx(9.80665e-3, rel=1e-12)
    f, unit = channel_factor("sprung_left", ChannelMap(**{"from": "x", "unit": "g"}))
    assert f == 9.80665 and unit == "m/s^2"
    with pytest.raises(ValueError, match="only for acceleration"):
        channel_factor("drive", ChannelMap(**{"from": "x", "unit": "g"}))


def test_sensitivity_divides_a_voltage_and_scale_multiplies():
    f, _ = channel_factor("wheel_right", ChannelMap(**{"from": "x", "unit": "mV", "scale": -1,
                                                        "sensitivity": "10.2 mV/(m/s^2)"}))
    assert f == pytest.approx(-1.0 / 10.2, rel=1e-12)  # 1 mV read -> -0.098 m/s²
    f, _ = channel_factor("sprung_left", ChannelMap(**{"from": "x", "unit": "V", "sensitivity": "100 mV/g"}))
    assert f == pytest.approx(9.80665 / 0.1, rel=1e-12)
    f, unit = channel_factor("drive", ChannelMap(**{"from": "x", "unit": "mm"}))
    assert f == pytest.approx(1e-3) and unit == "m"
