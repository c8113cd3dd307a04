"""The effects on the general model (hiscli.model.vehicle_effects): HalfCar is a preset of `Vehicle`, and the
hooks per strut and per circuit, each against a second route built here (the topology config of the rig,
the chamber compressibility, the mechanical matrices, a rigid mount's mass on the body)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from topology_helpers import halfcar_topology

from hiscli.config import load_config
from hiscli.config.topology import load_vehicle_config
from hiscli.effects.base import FDElement
from hiscli.model.build import fd_elements, halfcar_from_config
from hiscli.model.vehicle import vehicle_from_config
from hiscli.model.vehicle_effects import (
    junction_pressures,
    response,
    road_response,
    solve_driven,
    with_elements,
)

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "uts-halfcar.yaml"
ROLL = ROOT / "configs" / "vehicles" / "fullcar-roll-his.yaml"
OMEGA = np.linspace(0.5, 2 * np.pi * 20, 150)
SETUPS = [(mc, arr, p) for mc in (1, 2, 3, 4) for arr in ("anti-oppositional", "anti-synchronous")
          for p in (10e5, 15e5, 20e5, 25e5)]
EFFECTS = {
    "mount": ["effects.top_mount_compliance.stiffness=6e6", "effects.top_mount_compliance.mass=2.0",
              "effects.top_mount_compliance.damping=300"],
    "friction": ["effects.coulomb_friction.force=1.5"],
    "valve": ["effects.valve_nonlinearity.knee_flow=9e-5", "effects.valve_nonlinearity.slope_ratio=0.5"],
    "gas": ["effects.gas_polytropic.n=1.35", "effects.gas_polytropic.thermal_time_constant=0.5"],
    "fluid": ["effects.fluid_compliance.bulk_modulus=0.4e9"],
    "damping": ["effects.structural_damping.suspension=150", "effects.structural_damping.tyre=80"],
    "all": ["effects.top_mount_compliance.stiffness=6e6", "effects.structural_damping.suspension=150",
            "effects.gas_polytropic.n=1.35", "effects.fluid_compliance.bulk_modulus=0.4e9",
            "effects.coulomb_friction.force=1.5", "effects.valve_nonlinearity.knee_flow=9e-5",
            "effects.valve_nonlinearity.slope_ratio=0.5"],
}


def _driven(v, omega=OMEGA):
    """y over v.dof per unit left-wheel displacement, and the map to the compressions."""
    return solve_driven(v, 1j * omega, v.wheel_index("left"))


@pytest.mark.parametrize("mc,arrangement,p", SETUPS)
def test_halfcar_is_a_preset_of_the_general_model(cfg, mc, arrangement, p):
    """HalfCar's transmissibilities, pressures and modes are its Vehicle's, and the Vehicle of the rig's
    topology config (a second route, from the YAML) gives them to 1e-9."""
    hc = halfcar_from_config(cfg, mc, arrangement, p)
    tr = hc.transmissibility(OMEGA)
    for v in (hc.vehicle, halfcar_topology(cfg, mc, arrangement, p)):
        assert v.dof == ("bounce", "roll", "wheel_left", "wheel_right")
        y, P = _driven(v)
        for got, want in ((y[:, 3], tr.wheel_right), (y[:, 0], tr.bounce), (y[:, 1], tr.roll)):
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=0)
        pj = junction_pressures(v, OMEGA, y, P)
        np.testing.assert_allclose(pj["A"], tr.pressure_A, rtol=1e-9, atol=0)
        np.testing.assert_allclose(pj["B"], tr.pressure_B, rtol=1e-9, atol=0)
    ref = hc.modes()
    new = hc.vehicle.modes()
    for m in ref.modes:
        assert abs(new[m.name].s / m.s - 1) < 1e-9, m.name


@pytest.mark.parametrize("effect", sorted(EFFECTS))
def test_the_effects_on_the_topology_vehicle_are_the_halfcars(effect):
    """Every effect's element on the rig's topology Vehicle (`with_elements`, the effects' `vehicle` hooks)
    gives the half-car's linear transmissibilities to 1e-9 and its describing-function response (2.6 mm,
    iterated to 1e-10) to 1e-7, pressures included."""
    cfg = load_config(CONFIG, EFFECTS[effect])
    hc = halfcar_from_config(cfg, 4, "anti-oppositional", 20e5)
    v = with_elements(halfcar_topology(cfg), fd_elements(cfg))
    tr = hc.transmissibility(OMEGA)
    y, P = _driven(v)
    np.testing.assert_allclose(y[:, [3, 0, 1]], tr.series(), rtol=1e-9, atol=0)
    np.testing.assert_allclose(junction_pressures(v, OMEGA, y, P)["A"], tr.pressure_A, rtol=1e-9, atol=0)
    df = hc.response(OMEGA, 2.6e-3, tol=1e-10)
    y, model, info, P = response(v, OMEGA, v.wheel_index("left"), 2.6e-3, tol=1e-10)
    assert np.all(info["converged"]) and np.all(df.info["converged"])
    np.testing.assert_allclose(y[:, [3, 0, 1]], df.transmissibility.series(), rtol=1e-7, atol=0)
    np.testing.assert_allclose(junction_pressures(model, OMEGA, y, P)["B"], df.transmissibility.pressure_B,
                               rtol=1e-7, atol=0)


def test_chamber_admittance_of_a_compliance_is_a_larger_chamber():
    """A chamber admittance Y = s ΔV/β (flow into a compliance beside each chamber) is the chamber's own
    compressibility: the full car with it equals the full car whose chambers are ΔV larger."""
    v = vehicle_from_config(load_vehicle_config(ROLL, ["line_model=lumped", "lumped_segments=2"]))
    dv, beta = 30e-6, v.fluid.bulk_modulus
    big = replace(v, chamber_volume=v.chamber_volume + dv)
    leak = with_elements(v, (FDElement(chamber_admittance=lambda s, car: (s * dv / beta)[:, None, None]
                                       * np.eye(len(car.chambers))),))
    s = 1j * np.linspace(0.5, 300.0, 120)
    want = big.dynamic_stiffness(s)
    np.testing.assert_allclose(leak.dynamic_stiffness(s), want, rtol=1e-10, atol=1e-10 * np.abs(want).max())


def test_strut_damping_is_damping_in_the_springs():
    """`strut_damping` c_i across each strut is the mechanics' C with c_i added to each suspension damper."""
    v = vehicle_from_config(load_vehicle_config(ROLL))
    c = np.array([120.0, 80.0, 310.0, 45.0])
    s = 1j * np.linspace(0.5, 200.0, 60)
    want = replace(v, spring_damping=v.spring_damping + c).dynamic_stiffness(s)
    got = v.dynamic_stiffness(s, np.broadcast_to(c, (s.size, 4)))
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


def test_a_rigid_mount_adds_its_mass_at_the_body_points():
    """A mount far stiffer than anything else carries its hardware mass m with the body above each strut:
    B gains s² m Σ_i P_iᵀ P_i (P_i the body point); a soft one lowers the struts' stiffness."""
    v = vehicle_from_config(load_vehicle_config(ROLL))
    m = 3.0
    rigid = with_elements(v, (FDElement(strut_mount=lambda s: np.full(s.shape, 1e13 + 0j), mount_mass=m),))
    s = 1j * np.linspace(0.5, 200.0, 60)
    want = v.dynamic_stiffness(s) + (s**2)[:, None, None] * (m * v.P.T @ v.P)
    got = rigid.dynamic_stiffness(s)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-6 * np.abs(want).max())
    soft = with_elements(v, (FDElement(strut_mount=lambda s: np.full(s.shape, 1e5 + 0j)),))
    # quasi-static roll stiffness: mounts in series with the struts take some of the HIS's roll stiffness
    K_soft, K = soft.static_stiffness(), v.static_stiffness()
    assert K[1, 1] > K_soft[1, 1] > v.conventional().static_stiffness()[1, 1]


def test_describing_functions_on_a_full_car_converge():
    """The full car on its hooks: valve blow-off and dry friction at every strut, iterated to a fixed point;
    at a tiny drive amplitude the valves' and the gas law's describing functions give the linear response
    (the valves below their knee, the gas swing nil)."""
    full = vehicle_from_config(load_vehicle_config(ROLL))
    w = np.linspace(1.0, 100.0, 40)
    fl = full.wheel_index("fl")
    v = with_elements(full, fd_elements(load_config(CONFIG, EFFECTS["all"])))
    y, _, info, _ = response(v, w, fl, 5e-3)
    assert np.all(info["converged"]) and info["iterations"] > 1
    assert set(info["valve_scale"]) == {c.branch_key(k) for c in v.circuits for k in range(len(c.chambers))}
    assert info["strut_damping"].shape == (w.size, 4) and np.all(info["strut_damping"] > 0)
    lin = solve_driven(replace(v, valve_df=(), strut_df=()), 1j * w, fl)[0]
    assert np.max(np.abs(y - lin)) > 1e-3 * np.abs(lin).max()  # the large drive is nonlinear
    vg_cfg = load_config(CONFIG, EFFECTS["valve"] + ["effects.gas_polytropic.n=1.4"])
    vg = with_elements(full, fd_elements(vg_cfg))
    y0 = response(vg, w, fl, 1e-9, tol=1e-12)[0]
    lin = solve_driven(vg, 1j * w, fl)[0]
    np.testing.assert_allclose(y0, lin, rtol=0, atol=1e-6 * np.abs(lin).max())


def test_posts_moving_as_a_drive_pattern():
    """A four-post rig's drive (posts at gains × r): linear, the receptance's columns summed by the gains
    (a second route, `Vehicle.frf`); with valve blow-off and dry friction at every strut the fixed point
    holds (solved once more at its describing functions, y comes back); at a tiny drive the valves' and the
    gas law's describing functions give the linear response."""
    full = vehicle_from_config(load_vehicle_config(ROLL))
    w = np.linspace(1.0, 100.0, 40)
    roll = np.sign(full.y)  # left posts up, right down
    y = road_response(full, w, roll)[0]
    np.testing.assert_allclose(y, full.frf(w) @ roll, rtol=1e-10, atol=1e-14)
    v = with_elements(full, fd_elements(load_config(CONFIG, EFFECTS["all"])))
    y, model, info, _ = road_response(v, w, roll, 5e-3, tol=1e-10)
    assert np.all(info["converged"]) and np.all(info["strut_damping"] > 0)
    B, _ = model.assemble(1j * w, info["strut_damping"])
    f = np.einsum("nds,s->nd", v.road_forcing(1j * w), roll)
    np.testing.assert_allclose(np.linalg.solve(B, f[:, :, None])[:, :, 0], y, rtol=1e-8, atol=1e-12)
    vg_cfg = load_config(CONFIG, EFFECTS["valve"] + ["effects.gas_polytropic.n=1.4"])
    vg = with_elements(full, fd_elements(vg_cfg))
    y0 = road_response(vg, w, roll, 1e-9, tol=1e-12)[0]
    lin = road_response(vg, w, roll)[0]
    np.testing.assert_allclose(y0, lin, rtol=0, atol=1e-6 * np.abs(lin).max())


@pytest.mark.parametrize("effects", [[], EFFECTS["fluid"], EFFECTS["gas"]])
def test_inner_flows_are_the_two_port_cascades(effects):
    """The general model's inner circuit flows (n-branch junction, `circuit_flows`) and chamber impedance
    equal the half-car's two-port cascade T_left · T_junction · rev(T_right) (`HydraulicSystem`, the
    paper's form), valves and gas at describing functions."""
    from hiscli.model.vehicle_effects import chamber_impedance, circuit_flows

    cfg = load_config(CONFIG, effects)
    hc = halfcar_from_config(cfg, 4, "anti-synchronous", 20e5)
    s = 1j * OMEGA
    rng = np.random.default_rng(5)
    scales = {k: 1 + 0.3 * rng.random(s.size) for k in ("A.left", "A.right", "B.left", "B.right")}
    hyd = replace(hc.hyd, valve_scale=scales, gas_scale={"A": 1 + 0.1 * rng.random(s.size)})
    v = replace(hc, hyd=hyd).vehicle
    np.testing.assert_allclose(chamber_impedance(v, s), hyd.impedance(s), rtol=1e-10, atol=0)
    for k, name in enumerate(("A", "B")):
        q = rng.normal(size=(s.size, 2)) + 1j * rng.normal(size=(s.size, 2))
        got, want = circuit_flows(v, s, v.circuits[k], q), hyd.circuit_flows(s, name, q[:, 0], q[:, 1])
        np.testing.assert_allclose(got["valves"], np.column_stack([want["left_valve"], want["right_valve"]]),
                                   rtol=1e-10)
        np.testing.assert_allclose(got["accumulator"], want["accumulator"], rtol=1e-9)
        np.testing.assert_allclose(got["junction_pressure"], want["junction_pressure"], rtol=1e-9)


def test_the_halfcars_chamber_admittance_reaches_its_vehicle(cfg):
    """The half-car's chamber admittance hook (Y(s, system) over chambers 1–4) on its Vehicle: a compliance
    beside each chamber is the half-car with its chambers ΔV larger, transmissibilities and pressures."""
    hc = halfcar_from_config(cfg, 4, "anti-oppositional", 20e5)
    dv, beta = 25e-6, hc.hyd.fluid.bulk_modulus
    el = FDElement(chamber_admittance=lambda s, system: (s * dv / beta)[:, None, None] * np.eye(4))
    leak = replace(hc, elements=(el,)).transmissibility(OMEGA)
    bigger = replace(hc.hyd, chamber_volumes=hc.hyd.chamber_volumes + dv)
    big = replace(hc, hyd=bigger).transmissibility(OMEGA)
    np.testing.assert_allclose(leak.series(), big.series(), rtol=1e-9)
    np.testing.assert_allclose(leak.pressure_A, big.pressure_A, rtol=1e-9)
