"""Acceptance 1: `his simulate --daq FORMAT` then `his import` analyses as the same test simulated straight
to HDF5 (same seed and physics): bounce and roll ω_n within 0.2 %, ζ within 1 %, Theory 2 k_v within
0.5 %.  The DAQ files carry idle time, transitions, DAQ units, offsets, drift and an inverted sensor."""

from __future__ import annotations

import json

import pytest

FORMATS = ["csv", "tdms", "uff", "mdf"]
SUFFIX = {"csv": ".csv", "tdms": ".tdms", "uff": ".uff", "mdf": ".mf4"}
FREE = ["--kind", "free-decay", "--mass-config", "1", "--pressure", "10 bar", "--seed", "3"]
FORCED = ["--kind", "stepped-sine", "--mass-config", "4", "--pressure", "20 bar", "--seed", "5"]


def _his(*args):
    from hiscli.cli.main import main

    code = main([str(a) for a in args])
    assert code == 0, args
    return code


@pytest.fixture(scope="module", autouse=True)
def _one_rig_run_for_every_format():
    """`simulate --daq FMT` runs the same seeded rig for every format (its physics never sees the format):
    the module runs it once per test kind, and each format's file, map and truth are still written by the
    command from a copy of that run."""
    import hiscli.rig.daq as daq

    with pytest.MonkeyPatch.context() as mp:
        for name in ("daq_free_decay", "daq_stepped_sine"):
            mp.setattr(daq, name, _memoised(getattr(daq, name)))
        yield


def _memoised(fn):
    import copy

    runs = {}

    def run(cfg, *args, **kwargs):
        key = (cfg.model_dump_json(), repr(args), repr(sorted(kwargs.items())))
        if key not in runs:
            runs[key] = fn(cfg, *args, **kwargs)
        return copy.deepcopy(runs[key])

    return run


@pytest.fixture(scope="module")
def direct(tmp_path_factory, config_path):
    d = tmp_path_factory.mktemp("direct")
    _his("simulate", config_path, *FREE, "--out", d / "fd.h5")
    _his("fit-free", config_path, d / "fd.h5", "--no-figures", "--out", d / "ff")
    _his("simulate", config_path, *FORCED, "--out", d / "ss.h5")
    _his("fit-forced", config_path, d / "ss.h5", "--no-figures", "--out", d / "fo")
    return (json.loads((d / "ff" / "summary.json").read_text()),
            json.loads((d / "fo" / "summary.json").read_text()))


@pytest.mark.slow
@pytest.mark.parametrize("fmt", FORMATS)
def test_free_decay_round_trip(fmt, direct, tmp_path, config_path):
    src = tmp_path / f"fd{SUFFIX[fmt]}"
    _his("simulate", config_path, *FREE, "--daq", fmt, "--out", src)
    _his("import", tmp_path / "fd.map.yaml", src, "--out", tmp_path / "fd.h5")
    doc = json.loads((tmp_path / "fd.h5.import.json").read_text())
    assert len(doc["events"]) == 8 and (tmp_path / "fd.h5.segmentation.png").stat().st_size > 1000
    _his("fit-free", config_path, tmp_path / "fd.h5", "--no-figures", "--out", tmp_path / "ff")
    got = json.loads((tmp_path / "ff" / "summary.json").read_text())["recordings"][0]["modes"]
    ref = direct[0]["recordings"][0]["modes"]
    for mode in ("bounce", "roll"):
        assert got[mode]["omega_n_rad_s"] == pytest.approx(ref[mode]["omega_n_rad_s"], rel=0.002), mode
        assert got[mode]["zeta"] == pytest.approx(ref[mode]["zeta"], rel=0.01), mode


@pytest.mark.slow
@pytest.mark.parametrize("fmt", FORMATS)
def test_stepped_sine_round_trip(fmt, direct, tmp_path, config_path):
    src = tmp_path / f"ss{SUFFIX[fmt]}"
    _his("simulate", config_path, *FORCED, "--daq", fmt, "--out", src)
    truth = json.loads((tmp_path / "ss.truth.json").read_text())
    _his("import", tmp_path / "ss.map.yaml", src, "--out", tmp_path / "ss.h5")
    doc = json.loads((tmp_path / "ss.h5.import.json").read_text())
    assert len(doc["steps"]) == len(truth["frequencies_Hz"]) == 79
    for st, f in zip(doc["steps"], truth["frequencies_Hz"], strict=True):
        assert st["frequency_Hz"] == pytest.approx(f, rel=1e-3)  # ≤ 0.1 % (the spec)
        assert st["amplitude_m"] == pytest.approx(truth["amplitude_m"], rel=0.01)  # from the LVDT
    _his("fit-forced", config_path, tmp_path / "ss.h5", "--no-figures", "--out", tmp_path / "fo")
    got = json.loads((tmp_path / "fo" / "summary.json").read_text())
    assert got["theory2"]["k_v"] == pytest.approx(direct[1]["theory2"]["k_v"], rel=0.005)
