"""`his ride` end to end: outputs with and without HIS, coherence by hand, bad input (exit 2, one line)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from hiscli.model.road import isotropic_coherence

CAR = "configs/vehicles/fullcar-roll-his.yaml"
CARS = [CAR, "configs/vehicles/fullcar-roll-pitch-his.yaml"]
METRICS = ["bounce_acc_weighted", "roll_acc_weighted", "pitch_acc_weighted", "bounce_acc", "roll_acc",
           "pitch_acc", "tyre_load_fl", "tyre_load_fr", "tyre_load_rl", "tyre_load_rr",
           "travel_fl", "travel_fr", "travel_rl", "travel_rr"]


def _ride(run_his, out, *args, car=CAR, points="801", figures=False):
    """`his ride` at 20 m/s; the figures only where a test looks at them (they cost most of a run)."""
    flag = () if figures else ("--no-figures",)
    code, stdout, err = run_his("ride", car, "--speed", "20 m/s", "--points", points, "--out", out, *flag,
                                *args)
    assert code == 0, err
    written = {p.name for p in out.iterdir()}
    assert ({"psd.png", "psd.pdf"} <= written) == figures
    assert {"ride.csv", "ride.md", "psd_his.csv", "psd_conventional.csv", "summary.json"} <= written
    return pd.read_csv(out / "ride.csv").set_index("metric"), stdout


@pytest.mark.parametrize("car", CARS)
def test_ride_prints_and_writes_with_and_without_his(run_his, tmp_path, car):
    out = tmp_path / "r"
    table, stdout = _ride(run_his, out, "--road", "C", car=car, figures=True)
    assert list(table.index) == METRICS
    assert list(table.columns) == ["unit", "weighting", "rms_his", "rms_conventional", "change_pct"]
    assert table.loc["bounce_acc_weighted", "weighting"] == "W_k"
    assert table.loc["roll_acc_weighted", "weighting"] == "W_e"
    for metric in ("bounce_acc_weighted", "roll_acc_weighted", "tyre_load_fl", "travel_rr"):
        assert metric in stdout
    assert (table[["rms_his", "rms_conventional"]] > 0).all().all()
    # the car is left-right symmetric: left and right stations alike, with and without HIS
    for a, b in (("tyre_load_fl", "tyre_load_fr"), ("travel_rl", "travel_rr")):
        assert table.loc[a, "rms_his"] == pytest.approx(table.loc[b, "rms_his"], rel=1e-9)
    # the HIS changes roll: its circuits resist roll, which the incoherent tracks excite
    assert abs(table.loc["roll_acc", "change_pct"]) > 5
    summary = json.loads((out / "summary.json").read_text())
    assert summary["road"]["iso8608_class"] == "C" and summary["road"]["gd_n0_m3"] == pytest.approx(256e-6)
    assert summary["provenance"]["config"]["sha256"] and summary["speed_m_s"] == 20.0
    assert sum(summary["static_tyre_load_N"]) == pytest.approx((1210 + 4 * 45) * 9.80665)
    psd = pd.read_csv(out / "psd_his.csv")
    assert psd.frequency_Hz.iloc[0] == pytest.approx(0.011 * 20)  # ISO 8608's band at 20 m/s
    assert psd.frequency_Hz.iloc[-1] == pytest.approx(2.83 * 20)
    for f in ("ride.md", "psd.png", "psd.pdf", "psd_conventional.csv"):
        assert (out / f).stat().st_size > 0


@pytest.mark.slow
def test_track_coherence_scales_roll_and_bounce_by_hand(run_his, tmp_path):
    """On a left-right symmetric car roll answers only the left−right difference of the tracks and bounce
    and pitch only their sum: with coherence ρ(n) their PSDs are (1 − ρ) and (1 + ρ) times those on
    independent tracks, at every frequency (the delays are alike on both sides)."""
    psds = {}
    for coh in ("independent", "isotropic", "identical"):
        _ride(run_his, tmp_path / coh, "--road", "B", "--coherence", coh)
        psds[coh] = pd.read_csv(tmp_path / coh / "psd_his.csv")
    f = psds["independent"].frequency_Hz.to_numpy()
    rho = isotropic_coherence(f / 20.0, 1.48, 2.0)
    base = psds["independent"]
    for name, factor in (("roll_acc", 1 - rho), ("bounce_acc", 1 + rho), ("pitch_acc_weighted", 1 + rho)):
        assert np.allclose(psds["isotropic"][f"{name}_psd"], factor * base[f"{name}_psd"], rtol=1e-6,
                           atol=1e-12 * base[f"{name}_psd"].max())
    assert psds["identical"].roll_acc_psd.max() < 1e-12 * base.roll_acc_psd.max()
    assert np.allclose(psds["identical"].bounce_acc_psd, 2 * base.bounce_acc_psd, rtol=1e-6)


@pytest.mark.slow
def test_ride_scales_with_road_roughness(run_his, tmp_path):
    """Linear model: RMS ∝ √G_d(n₀); class D is 4× class C's G_d, so twice the RMS; --gd gives the same."""
    c, _ = _ride(run_his, tmp_path / "c", "--road", "C")
    d, _ = _ride(run_his, tmp_path / "d", "--road", "D")
    g, _ = _ride(run_his, tmp_path / "g", "--gd", "1024e-6 m^3")
    assert np.allclose(d.rms_his, 2 * c.rms_his, rtol=1e-9)
    assert np.allclose(g.rms_conventional, d.rms_conventional, rtol=1e-12)


@pytest.mark.parametrize(("args", "where"), [
    (["--road", "Z", "--speed", "20 m/s"], "--road"),
    (["--road", "C", "--speed", "-5 m/s"], "--speed"),
    (["--road", "C", "--speed", "20 Hz"], "--speed"),
    (["--road", "C", "--speed", "fast"], "--speed"),
    (["--speed", "20 m/s"], "--road/--gd"),
    (["--road", "C", "--gd", "1e-4 m^3", "--speed", "20 m/s"], "--road/--gd"),
    (["--gd", "1e-4 m", "--speed", "20 m/s"], "--gd"),
    (["--gd", "-1e-4 m^3", "--speed", "20 m/s"], "--gd"),
    (["--road", "C", "--waviness", "9", "--speed", "20 m/s"], "--waviness"),
])
def test_bad_options_exit_2_one_line(run_his, tmp_path, args, where):
    out = tmp_path / "bad"
    code, _, err = run_his("ride", CAR, *args, "--out", out)
    assert code == 2
    assert err.startswith(f"his: error: {where}:") and err.count("\n") == 1, err
    assert not out.exists()


@pytest.mark.parametrize(("config", "what"), [
    ("configs/uts-halfcar.yaml", "not a vehicle config"),
    ("configs/vehicles/uts-halfcar-topology.yaml", "undamped modes"),  # the rig: no dampers without HIS
])
def test_bad_configs_exit_2_one_line(run_his, tmp_path, config, what):
    code, _, err = run_his("ride", config, "--road", "C", "--speed", "20 m/s", "--out", tmp_path / "x")
    assert code == 2 and what in err and err.count("\n") == 1, err
    assert not (tmp_path / "x").exists()
