"""`his predict` and `his check-config` end to end, and bad configs (exit 2, one line)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from hiscli.model import halfcar_from_config
from hiscli.units import hz_to_rad


@pytest.mark.slow
def test_predict_writes_the_contract(run_his, tmp_path, config_path, cfg):
    out = tmp_path / "p"
    code, stdout, err = run_his("predict", config_path, "--mass-config", "4", "--pressure", "15 bar",
                                "--pressure", "20 bar", "--points", "201", "--out", out)
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    from _results_helpers import load_checked

    from hiscli.model.results import PredictResult

    res = load_checked(out / "summary.json", PredictResult,
                       {"modes": ("name", "omega_n_rad_s", "frequency_Hz", "zeta")})
    assert [m.name for m in res.modes] == [m["name"] for m in summary["modes"]]
    names = {m["name"] for m in summary["modes"]}
    assert {"bounce", "roll"} <= names
    for m in summary["modes"]:
        assert m["frequency_Hz"] == pytest.approx(m["omega_n_rad_s"] / (2 * np.pi))
    assert summary["provenance"]["config"]["sha256"]
    assert len(summary["setups"]) == 2
    df = pd.read_csv(out / "transmissibility.csv")
    assert list(df.columns[:4]) == ["frequency_Hz", "wheel_right", "bounce", "roll"]
    # the CSV's frequency_Hz column is evaluated at ω = 2π f (not at ω = f)
    model = halfcar_from_config(cfg, 4, "anti-oppositional", 15e5)
    row = df.iloc[50]
    tr = model.transmissibility(hz_to_rad(np.array([row.frequency_Hz])))
    assert row.roll == pytest.approx(abs(tr.roll[0]), rel=1e-9)
    for f in ("modes.csv", "modes.md", "transmissibility.png", "transmissibility.pdf",
              "transmissibility_20bar.csv"):
        assert (out / f).stat().st_size > 0
    assert "roll" in stdout
    # an existing folder is not overwritten without --force
    code, _, err = run_his("predict", config_path, "--out", out)
    assert code == 2 and "exists" in err and len(err.strip().splitlines()) == 1
    code, _, _ = run_his("predict", config_path, "--out", out, "--force", "--points", "50")
    assert code == 0


def test_check_config_prints_si(run_his, config_path):
    code, out, _ = run_his("check-config", config_path)
    assert code == 0
    assert "bore: 0.0301" in out
    assert "mean_pressure: 1000000.0" in out


def test_console_script_runs(tmp_path, config_path):
    exe = Path(sys.executable).with_name("his")
    r = subprocess.run([str(exe), "--version"], capture_output=True, text=True)
    assert r.returncode == 0 and "his" in r.stdout


def _run_in_pty(args: list[str]) -> tuple[int, bytes]:
    """Run a command with stdin/stdout/stderr on a pseudo-terminal of no reported size (as in a container)."""
    import os
    import pty

    pid, fd = pty.fork()
    if pid == 0:  # the child
        os.execv(args[0], args)
    out = b""
    while True:
        try:
            chunk = os.read(fd, 4096)
        except OSError:
            break
        if not chunk:
            break
        out += chunk
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status), out


@pytest.mark.slow
def test_progress_bar_on_a_terminal_only(tmp_path, config_path):
    """fit-free draws a bar on a terminal (even one that reports no size) and nothing on a pipe."""
    exe = str(Path(sys.executable).with_name("his"))
    paper = config_path.parents[1] / "data" / "paper-table3.csv"
    code, out = _run_in_pty([exe, "fit-free", str(config_path), str(paper), "--no-figures",
                             "--out", str(tmp_path / "a")])
    assert code == 0, out
    assert b"\rfit-free:   0%|" in out and b"| 0/1 " in out  # later refreshes depend on timing
    r = subprocess.run([exe, "fit-free", str(config_path), str(paper), "--no-figures",
                        "--out", str(tmp_path / "b")], capture_output=True)
    assert r.returncode == 0 and r.stderr == b"", r.stderr


def _mutate(path: Path, old: str, new: str, tmp: Path) -> Path:
    text = path.read_text()
    assert old in text, old
    p = tmp / "bad.yaml"
    p.write_text(text.replace(old, new, 1))
    return p


BAD = [
    ("syntax", "name: UTS", "name: [UTS", "YAML syntax error"),
    ("unknown key", "  half_track: 0.75 m", "  half_track: 0.75 m\n  halftrack: 3",
     "mechanics.halftrack: unknown key"),
    ("missing key", "  half_track: 0.75 m                     # b, c.g. to each strut\n", "",
     "mechanics.half_track: missing"),
    ("wrong dimension", "bore: 30.1 mm", "bore: 30.1 kg", "hydraulics.cylinder.bore"),
    ("zero mass", "sprung_mass: 599.6 kg", "sprung_mass: 0 kg",
     "mass_configs.4.sprung_mass: must be positive"),
    ("negative mass", "unsprung_mass: {left: 51.1 kg", "unsprung_mass: {left: -51.1 kg",
     "mechanics.unsprung_mass.left: must be positive"),
    ("negative length", "hose_1: {type: hose, bore: 12.7 mm, length: 300 mm",
     "hose_1: {type: hose, bore: 12.7 mm, length: -300 mm", "hydraulics.components.hose_1.length"),
    ("zero length", "half_track: 0.75 m", "half_track: 0 m", "mechanics.half_track: must be positive"),
    ("precharge at mean", "precharge: 2 bar", "precharge: 10 bar", "precharge"),
    ("unknown arrangement", "arrangement: anti-oppositional", "arrangement: diagonal",
     "hydraulics.arrangement"),
    ("unknown component", "[cylinder_valve, hose_1]", "[cylinder_valve, hose_9]", "hose_9"),
    ("rod wider than bore", "rod: 10.4 mm", "rod: 40 mm", "hydraulics.cylinder"),
    ("not a number", "tyre_stiffness: {left: 182.8 kN/m", "tyre_stiffness: {left: lots",
     "mechanics.tyre_stiffness.left"),
]


@pytest.mark.parametrize("label,old,new,expect", BAD, ids=[b[0] for b in BAD])
def test_bad_config_exits_2_with_one_line(run_his, tmp_path, config_path, label, old, new, expect):
    bad = _mutate(config_path, old, new, tmp_path)
    before = bad.read_bytes()
    for args in (("check-config", bad), ("predict", bad, "--out", tmp_path / "out")):
        code, out, err = run_his(*args)
        assert code == 2, (label, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1, err
        assert str(bad) in lines[0] and expect in lines[0], lines[0]
        assert "Traceback" not in err
    assert not (tmp_path / "out").exists()
    assert bad.read_bytes() == before


@pytest.mark.parametrize("args,expect", [
    (("--set", "hydraulics.cylinder.bore=3 s"), "hydraulics.cylinder.bore"),
    (("--pressure", "1 bar"), "precharge"),
    (("--pressure", "20 kg"), "--pressure"),
    (("--mass-config", "9"), "--mass-config"),
    (("--arrangement", "diagonal"), "--arrangement"),
    (("--set", "nonsense"), "--set"),
])
def test_bad_options_exit_2_with_one_line(run_his, tmp_path, config_path, args, expect):
    code, _, err = run_his("predict", config_path, *args, "--out", tmp_path / "o")
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and expect in err, err
    assert not (tmp_path / "o").exists()


def test_missing_config_file(run_his, tmp_path):
    code, _, err = run_his("check-config", tmp_path / "nope.yaml")
    assert code == 2 and "no such file" in err
