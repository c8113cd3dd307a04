"""fit-free for vehicles on synthetic decays made here (not the virtual post rig): a known sum of damped
modes, each with its own ω_n, ζ and body shape (bounce, roll, pitch), projected onto the stations' body
channels a_i = z̈ + y_i φ̈ − x_i θ̈, with white noise.  The fit must recover the modes it was given (the
reference), name them by shape even where the model's frequencies are off, and Theory 1 must return the
k_v that made a set of damping ratios."""

from __future__ import annotations

import numpy as np
import pytest
from vehicle_free_helpers import CONFIG, FS, layout_of, synthetic_events, truth_from

from hiscli.analysis.decay.vehicle import analyse_vehicle_decay, body_map
from hiscli.config.topology import load_vehicle_config
from hiscli.fitting.results import MeasuredMode
from hiscli.fitting.vehicle_free import (
    VehicleModalData,
    measured_modes,
    valve_groups,
    vehicle_theory1,
    weighted_estimate,
    with_setup,
)
from hiscli.model.vehicle import vehicle_from_config


@pytest.fixture(scope="module")
def car():
    cfg = load_vehicle_config(CONFIG)
    v = vehicle_from_config(cfg)
    return cfg, v, v.modes()


def test_body_map_inverts_the_model_body_points(car):
    """P⁺ maps the model's body points (`Vehicle.P`) of a known (z, φ, θ) back to it (four stations)."""
    _, v, modes = car
    q = np.array([0.01, 0.02, -0.03])
    a = v.P[:, :3] @ q
    assert np.allclose(body_map(layout_of(v, modes)) @ a, q, atol=1e-15)


def test_modes_recovered_from_four_station_pushes(car):
    """bounce, roll and pitch ω_n and ζ from one push per station, against the modes the data hold."""
    _, v, modes = car
    truth = truth_from(modes)
    events, channels = synthetic_events(v, truth, noise=0.005, rounds=2)
    res = analyse_vehicle_decay(events, FS, channels, layout_of(v, modes), "synthetic")
    assert res.joint.problem is None
    got = measured_modes(res)
    assert set(got) == {"bounce", "roll", "pitch"}
    for name, m in got.items():
        wn, z, _ = truth[name]
        # within 4 standard errors of the truth (the joint fit's), errors this noise allows on modes damped
        # 34–43 % (measured, seeds 0–2: ω_n SE bounce 0.26–0.32 %, pitch 0.33 %, roll 0.03 %; ζ 0.1–0.9 %)
        assert abs(m.omega_n_rad_s - wn) < 4 * m.omega_n_std, name
        assert abs(m.zeta - z) < 4 * m.zeta_std, name
        assert m.omega_n_std < 0.006 * wn and m.zeta_std < 0.02 * z, name
    # a front push excites bounce far more than pitch (the c.g. near the front axle), a rear push pitch
    amp = {(r.impulse_side, r["mode"]): r.amplitude for _, r in res.table().iterrows()}
    assert amp[("fl", "bounce")] > 3 * amp.get(("fl", "pitch"), 0.0)
    assert amp[("rl", "pitch")] > 3 * amp.get(("rl", "bounce"), 0.0)


def test_events_means_stand_in_where_the_joint_fit_fails(car):
    """Where the joint fit is no result, each mode is the events' inverse-variance weighted mean."""
    _, v, modes = car
    events, channels = synthetic_events(v, truth_from(modes), seed=2)
    res = analyse_vehicle_decay(events, FS, channels, layout_of(v, modes), "synthetic")
    res.joint.problem = "undetermined (as a test)"
    got = measured_modes(res)
    for name, m in got.items():
        fits = [f.modes[name] for f in res.events if name in f.modes]
        w = np.array([1 / f["omega_n_se"] ** 2 for f in fits])
        assert m.omega_n_rad_s == pytest.approx(np.sum(w * [f["omega_n"] for f in fits]) / w.sum(), rel=1e-12)
        # never below the inverse-variance standard error (equal to it when the events agree; 1e-12: rounding)
        assert m.n_events == len(fits) and m.omega_n_std >= (1 - 1e-12) / np.sqrt(w.sum())


def test_naming_by_shape_not_frequency(car):
    """With the data's bounce 15 % above the model's and its pitch 10 % below (their order swapped), the
    poles are still named by their shapes."""
    _, v, modes = car
    truth = truth_from(modes, {"bounce": 1.15, "pitch": 0.9})
    assert truth["bounce"][0] > truth["pitch"][0] and modes["bounce"].omega_n < modes["pitch"].omega_n
    events, channels = synthetic_events(v, truth, seed=1, noise=0.005, rounds=2)
    got = measured_modes(analyse_vehicle_decay(events, FS, channels, layout_of(v, modes), "synthetic"))
    for name in ("bounce", "pitch"):
        assert abs(got[name].omega_n_rad_s - truth[name][0]) < 4 * got[name].omega_n_std, name
        assert got[name].omega_n_rad_s == pytest.approx(truth[name][0], rel=0.015), name


def test_weighted_estimate_birge():
    """The weighted mean's error: 1/√Σw for consistent data, widened by √(χ²/(n−1)) for scattered data."""
    m, se = weighted_estimate([1.0, 1.0], [0.1, 0.1])
    assert (m, se) == pytest.approx((1.0, 0.1 / np.sqrt(2)))
    m, se = weighted_estimate([0.0, 2.0], [0.1, 0.1])  # χ² = 200 on 1 dof
    assert (m, se) == pytest.approx((1.0, np.sqrt(200.0 / 200.0)))


def test_theory1_recovers_the_valve_that_made_the_damping(car):
    """ζ of bounce, roll and pitch made by the model with k_v = 2.2e9 (the config says 3e9), given 1 %
    standard errors: the one-group least squares over the three modes returns 2.2e9 inside its interval."""
    cfg, _, _ = car
    assert valve_groups(cfg) == ["damper_valve"]
    true_kv = 2.2e9
    pressures = [float(c.mean_pressure) for c in cfg.circuits.values()]
    made = vehicle_from_config(with_setup(cfg, {"damper_valve": true_kv})).modes()
    modes = {n: MeasuredMode(omega_n_rad_s=made[n].omega_n, zeta=made[n].zeta, omega_n_std=0.01,
                             zeta_std=0.01 * made[n].zeta) for n in ("bounce", "roll", "pitch")}
    t1 = vehicle_theory1(cfg, [VehicleModalData("synthetic", pressures, modes)])
    rep = t1.report
    assert len(t1.used) == 3 and rep.dof == 2
    assert rep.params["damper_valve"] == pytest.approx(true_kv, rel=1e-3)
    lo, hi = rep.ci95()["damper_valve"]
    assert lo < true_kv < hi and (hi - lo) / true_kv < 0.2
    assert t1.verdict() == "ok"
    # the config's own k_v gives ζ that differ from the data by more than their errors
    nominal = {r["mode"]: r for r in t1.rows}
    assert all(abs(r["zeta_model"] - r["zeta_measured"]) > 3 * r["zeta_se"] for r in nominal.values())


def test_theory1_two_valve_groups(tmp_path):
    """Front and rear valves as two groups (2e9 and 4.5e9 made the data, 1 % errors on ζ): both come
    back, each inside its interval, from the three body modes."""
    import yaml

    data = yaml.safe_load(open(CONFIG, encoding="utf-8"))
    data["components"]["rear_valve"] = {"type": "valve", "loss_coefficient": "3e9 kg/s/m^4"}
    for c in data["circuits"].values():
        for br in c["branches"]:
            if br["chamber"].startswith("r"):
                br["elements"] = ["rear_valve" if e == "damper_valve" else e for e in br["elements"]]
    (tmp_path / "two.yaml").write_text(yaml.safe_dump(data), encoding="utf-8")
    cfg = load_vehicle_config(tmp_path / "two.yaml")
    assert valve_groups(cfg) == ["damper_valve", "rear_valve"]
    truth = {"damper_valve": 2e9, "rear_valve": 4.5e9}
    made = vehicle_from_config(with_setup(cfg, truth)).modes()
    modes = {n: MeasuredMode(omega_n_rad_s=made[n].omega_n, zeta=made[n].zeta, omega_n_std=0.01,
                             zeta_std=0.01 * made[n].zeta) for n in ("bounce", "roll", "pitch")}
    pressures = [float(c.mean_pressure) for c in cfg.circuits.values()]
    rep = vehicle_theory1(cfg, [VehicleModalData("synthetic", pressures, modes)]).report
    for g, kv in truth.items():
        lo, hi = rep.ci95()[g]
        assert rep.params[g] == pytest.approx(kv, rel=1e-3) and lo < kv < hi, g
