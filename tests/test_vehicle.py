"""The vehicle topology model (hiscli.model.vehicle): the half-car as a special case, statics, limits,
the n-branch junction and the quasi-static stiffness, each against a reference built here by hand."""

from __future__ import annotations

import copy
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
import yaml
from topology_helpers import halfcar_topology

from hiscli.config.topology import load_vehicle_config, validate_vehicle
from hiscli.model.build import halfcar_from_config
from hiscli.model.vehicle import vehicle_from_config
from hiscli.model.vehicle_modes import modal_stiffness

ROOT = Path(__file__).resolve().parents[1]
VEHICLES = ROOT / "configs" / "vehicles"
HALF = VEHICLES / "uts-halfcar-topology.yaml"
ROLL = VEHICLES / "fullcar-roll-his.yaml"
ROLL_PITCH = VEHICLES / "fullcar-roll-pitch-his.yaml"
P_ATM = 101_325.0
G0 = 9.80665


def _data(path: Path) -> dict:
    return yaml.safe_load(path.read_text())


def _vehicle(path: Path, overrides=()):
    return vehicle_from_config(load_vehicle_config(path, overrides))


# --- the half-car rig in the new form ----------------------------------------------------------------
# every setup of the rig of record: mass configs 1–4, both arrangements, 10/15/20/25 bar
SETUPS = [(mc, arr, p) for mc in (1, 2, 3, 4) for arr in ("anti-oppositional", "anti-synchronous")
          for p in (10e5, 15e5, 20e5, 25e5)]


@pytest.mark.parametrize("mc,arrangement,p", SETUPS)
def test_halfcar_in_the_new_form_reproduces_halfcar(cfg, mc, arrangement, p):
    hc = halfcar_from_config(cfg, mc, arrangement, p)
    v = halfcar_topology(cfg, mc, arrangement, p)
    assert v.dof == ("bounce", "roll", "wheel_left", "wheel_right")
    ref, new = hc.modes(), v.modes()
    assert len(new.modes) == 4
    assert sorted(new.names) == sorted(m.name for m in ref.modes)
    for m in ref.modes:
        assert abs(new[m.name].s / m.s - 1) < 1e-9, m.name
        for k, share in m.energy_shares.items():  # the shapes, named by the same kinetic-energy shares
            assert abs(new[m.name].energy_shares[k] - share) < 1e-9, (m.name, k)
    # transmissibilities: the left wheel driven by displacement, the other DOFs solved
    omega = np.linspace(0.5, 2 * np.pi * 20, 400)
    tr = hc.transmissibility(omega)
    B = v.dynamic_stiffness(1j * omega)
    rest = [0, 1, 3]
    y = np.linalg.solve(B[:, rest][:, :, rest], -B[:, rest, 2:3])[:, :, 0]
    for got, want in ((y[:, 2], tr.wheel_right), (y[:, 0], tr.bounce), (y[:, 1], tr.roll)):
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=0)


def test_the_committed_halfcar_topology_is_mass_config_4_at_20_bar(cfg):
    hc = halfcar_from_config(cfg, 4, "anti-oppositional", 20e5)
    v = _vehicle(HALF)
    for m in hc.modes().modes:
        assert abs(v.modes()[m.name].s / m.s - 1) < 1e-9


# --- hand-built quasi-static stiffness -----------------------------------------------------------------
def _hand_stiffness(path: Path, overrides=(), with_his: bool = True, line_compliance: bool = False):
    """K_mech + Σ_circuits g gᵀ / C_total from the config's numbers (y = [z, φ, θ, wheels...])."""
    cfg = load_vehicle_config(path, overrides)
    cg = cfg.body.cg
    names = list(cfg.stations)
    n = 3 + len(names)
    K = np.zeros((n, n))
    rows = {}
    for i, name in enumerate(names):
        st = cfg.stations[name]
        e = np.zeros(n)  # compression = wheel − (z + y φ − x θ)
        e[3 + i], e[0], e[1], e[2] = 1.0, -1.0, -(st.y - cg.y), (st.x - cg.x)
        rows[name] = e
        K += st.spring.stiffness * np.outer(e, e)
        K[3 + i, 3 + i] += st.tyre.stiffness
    if not with_his:
        return K
    beta = cfg.fluid.bulk_modulus
    for c in cfg.circuits.values():
        acc = c.accumulator
        v_m = acc.gas_volume * (acc.precharge + P_ATM) / (c.mean_pressure + P_ATM)
        C_total = v_m / (acc.polytropic_index * (c.mean_pressure + P_ATM))
        g = np.zeros(n)
        for br in c.branches:
            station, role = br.chamber.split(".")
            cyl = cfg.cylinders[cfg.stations[station].strut.cylinder]
            a_bore, a_ann = np.pi * cyl.bore**2 / 4, np.pi * (cyl.bore**2 - cyl.rod**2) / 4
            area = a_bore if role == "bore" else a_ann
            g += (area if role == "bore" else -area) * rows[station]  # bore empties on compression
            C_total += (cyl.dead_volume + area * cyl.stroke / 2) / beta
            if line_compliance:
                for el in br.elements:
                    comp = cfg.components[el]
                    if comp.type != "valve":
                        C_total += np.pi * comp.bore**2 / 4 * comp.length / (comp.bulk_modulus or beta)
        K += np.outer(g, g) / C_total
    return K


@pytest.mark.parametrize("path", [ROLL, ROLL_PITCH])
def test_static_limit_is_the_hand_built_matrix(path):
    """k_v → 0 and rigid lines: B(s → 0) is K_mech + Σ g gᵀ / C_total; with hoses, their compliance adds."""
    sets = ["line_model=rl", "components.damper_valve.loss_coefficient=0"]
    v = _vehicle(path, sets)
    B0 = v.dynamic_stiffness(np.array([1e-3j]))[0]
    K_hand = _hand_stiffness(path, sets)
    np.testing.assert_allclose(B0.real + 1e-6 * v.M, K_hand, rtol=0, atol=1e-7 * np.abs(K_hand).max())
    # lumped (compressible) hoses add A l / β_hose to each circuit's compliance
    lumped = ["line_model=lumped", "lumped_segments=2"]
    np.testing.assert_allclose(_vehicle(path, lumped).static_stiffness(),
                               _hand_stiffness(path, lumped, line_compliance=True),
                               rtol=0, atol=1e-6 * np.abs(K_hand).max())
    K_conv = _hand_stiffness(path, with_his=False)
    np.testing.assert_allclose(v.conventional().static_stiffness(), K_conv, rtol=0,
                               atol=1e-12 * np.abs(K_conv).max())


def _hand_modal(K: np.ndarray, kt: np.ndarray, e_warp: np.ndarray) -> dict:
    Kb = K[:3, :3] - K[:3, 3:] @ np.linalg.inv(K[3:, 3:]) @ K[3:, :3]
    F0 = np.zeros((K.shape[0], kt.size))
    F0[3 + np.arange(kt.size), np.arange(kt.size)] = kt
    K_road = np.diag(kt) - F0.T @ np.linalg.inv(K) @ F0
    return {"bounce": Kb[0, 0], "roll": Kb[1, 1], "pitch": Kb[2, 2], "warp": e_warp @ K_road @ e_warp}


def test_roll_resistant_his_raises_roll_and_leaves_warp():
    sets = ["line_model=rl"]
    v = _vehicle(ROLL, sets)
    assert v.stations == ("fl", "fr", "rl", "rr")
    e_warp = np.array([1.0, -1.0, -1.0, 1.0])
    his = _hand_modal(_hand_stiffness(ROLL, sets), v.tyre_stiffness, e_warp)
    conv = _hand_modal(_hand_stiffness(ROLL, sets, with_his=False), v.tyre_stiffness, e_warp)
    assert his["roll"] > 1.3 * conv["roll"]
    assert abs(his["warp"] / conv["warp"] - 1) < 0.10
    ms = modal_stiffness(v)
    for k in ("bounce", "roll", "pitch", "warp"):
        assert ms.his[k] == pytest.approx(his[k], rel=1e-6)
        assert ms.conventional[k] == pytest.approx(conv[k], rel=1e-9)
    # a conventional car with equal corners: k_warp = 4 k_s k_t / (k_s + k_t)
    ks, kt = 18e3, 200e3
    assert ms.conventional["warp"] == pytest.approx(4 * ks * kt / (ks + kt), rel=1e-9)


def test_roll_pitch_his_raises_roll_and_pitch_and_leaves_warp():
    ms = modal_stiffness(_vehicle(ROLL_PITCH))
    assert ms.ratio("roll") > 1.2 and ms.ratio("pitch") > 1.2
    assert abs(ms.ratio("warp") - 1) < 0.10 and abs(ms.ratio("bounce") - 1) < 0.10


# --- conservation and limits ----------------------------------------------------------------------------
@pytest.mark.parametrize("path", [ROLL, ROLL_PITCH, HALF])
def test_dynamic_stiffness_is_symmetric(path):
    v = _vehicle(path)
    B = v.dynamic_stiffness(1j * np.linspace(0.1, 200.0, 300))
    assert np.abs(B - np.swapaxes(B, 1, 2)).max() < 1e-10 * np.abs(B).max()


@pytest.mark.parametrize("path", [ROLL, ROLL_PITCH])
def test_the_network_is_passive(path):
    """The mean power the circuits absorb, ½ ω² vᴴ herm(C'(jω)) v, is never negative (passive network)."""
    v = _vehicle(path)
    Cp = v.hydraulic_damping(1j * np.linspace(0.5, 300.0, 200))
    herm = 0.5 * (Cp + np.conj(np.swapaxes(Cp, 1, 2)))
    assert np.linalg.eigvalsh(herm).min() > -1e-9 * np.abs(Cp).max()


@pytest.mark.parametrize("path", [ROLL, ROLL_PITCH, HALF])
def test_conventional_undamped_modes_are_the_eigenvalues_of_M_K(path):
    v = _vehicle(path).conventional()
    n = len(v.stations)
    v = replace(v, spring_damping=np.zeros(n), tyre_damping=np.zeros(n))
    modes = v.modes()
    want = np.sqrt(scipy.linalg.eigh(v.K, v.M, eigvals_only=True))
    got = np.sort([m.omega_n for m in modes.modes])
    np.testing.assert_allclose(got, want, rtol=1e-9)
    assert max(abs(m.zeta) for m in modes.modes) < 1e-9


@pytest.mark.parametrize("path", [ROLL, ROLL_PITCH])
def test_full_cars_have_body_warp_and_four_wheel_hop_modes(path):
    for car in (_vehicle(path), _vehicle(path).conventional()):
        modes = car.modes()
        assert sorted(modes.names) == sorted(["bounce", "roll", "pitch", "warp", "wheel_hop_bounce",
                                              "wheel_hop_roll", "wheel_hop_pitch"])
        assert [m.kind for m in modes.modes].count("wheel hop") == 4
        # warp: the wheels' +,−,−,+ pattern dominates its shape, with little body motion
        w = modes["warp"].shape
        assert modes["warp"].energy_shares["warp"] > 0.5
        assert np.abs(w[3:] @ np.array([1, -1, -1, 1])) > 2 * np.abs(w[3:] @ np.ones(4))


def test_static_tyre_loads_balance_the_weight():
    v = _vehicle(ROLL)
    W = v.static_tyre_load
    total = v.body_mass + v.unsprung_mass.sum()
    assert W.sum() == pytest.approx(total * G0, rel=1e-12)
    # moments about the c.g.: the tyre loads balance the unsprung weights (the body's acts at the c.g.)
    assert W @ v.x == pytest.approx(G0 * v.unsprung_mass @ v.x, abs=1e-8 * W.sum())
    assert W @ v.y == pytest.approx(G0 * v.unsprung_mass @ v.y, abs=1e-8 * W.sum())
    assert W[0] > W[2]  # the c.g. is nearer the front axle (1.13 m against 1.47 m)


@pytest.mark.parametrize("path", [ROLL, ROLL_PITCH])
def test_receptance_static_limit_is_rigid_body_motion(path):
    """A road that rises, rolls or pitches slowly carries the whole car with it."""
    v = _vehicle(path)
    H = v.frf(np.array([1e-4]))[0].real
    np.testing.assert_allclose(H @ np.ones(4), [1, 0, 0, 1, 1, 1, 1], atol=1e-6)
    np.testing.assert_allclose(H @ v.y, np.concatenate([[0, 1, 0], v.y]), atol=1e-6)
    np.testing.assert_allclose(H @ -v.x, np.concatenate([[0, 0, 1], -v.x]), atol=1e-6)
    assert v.body_point("fl") @ np.array([0.1, 0.02, 0.01, 0, 0, 0, 0]) == pytest.approx(
        0.1 + 0.74 * 0.02 - 1.13 * 0.01)


def test_four_branch_junction_against_the_lumped_network():
    """Rigid lines, no chamber volume: every chamber sees the junction pressure plus its own branch's drop,
    Z_kl = Z_a + δ_kl (R_k + s L_k)."""
    sets = ["line_model=rl", "cylinders.strut.dead_volume=0", "cylinders.strut.stroke=0"]
    cfg = load_vehicle_config(ROLL, sets)
    v = vehicle_from_config(cfg)
    s = 1j * np.array([0.3, 7.0, 60.0, 400.0])
    c = cfg.circuits["left_bore"]
    acc = c.accumulator
    v_m = acc.gas_volume * (acc.precharge + P_ATM) / (c.mean_pressure + P_ATM)
    Za = acc.polytropic_index * (c.mean_pressure + P_ATM) / (s * v_m)
    mu, rho = cfg.fluid.viscosity, cfg.fluid.density
    z = []
    for br in c.branches:
        R = L = 0.0
        for el in br.elements:
            comp = cfg.components[el]
            if comp.type == "valve":
                R += comp.loss_coefficient
            else:
                R += 128 * mu * comp.length / (np.pi * comp.bore**4)
                L += rho * comp.length / (np.pi * comp.bore**2 / 4)
        z.append(R + s * L)
    want = Za[:, None, None] * np.ones((4, 4)) + np.stack([np.diag(zz) for zz in np.array(z).T])
    got = v.circuit_impedance(s, v.circuits[0])
    np.testing.assert_allclose(got, want, rtol=1e-12)
    lumped = v.lumped_circuits()[0]
    assert [b.resistance for b in lumped.branches] == pytest.approx([zz[0].real for zz in z], rel=1e-12)


def test_conventional_has_no_coupling_and_the_same_masses():
    v = _vehicle(ROLL)
    conv = v.conventional()
    assert not conv.with_his and v.with_his
    np.testing.assert_array_equal(conv.M, v.M)
    s = 1j * np.array([3.0, 30.0])
    np.testing.assert_allclose(conv.dynamic_stiffness(s), -np.abs(s[:, None, None]) ** 2 * v.M
                               + s[:, None, None] * v.C + v.K, rtol=1e-14)


def test_vehicle_without_pitch_inertia_has_no_pitch_dof():
    data = copy.deepcopy(_data(ROLL))
    del data["body"]["pitch_inertia"]
    v = vehicle_from_config(validate_vehicle(data, "test"))
    assert v.dof == ("bounce", "roll", "wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr")
    assert v.receptance(np.array([5j])).shape == (1, 6, 4)


def test_two_branch_junction_equals_the_cascade_with_compressible_lines():
    """With lumped (compressible, Bessel-friction) lines and chamber volumes, the n-branch junction formula
    for two branches equals Z = −(1/T21)[[T22, 1], [det, T11]] of the cascade T_1 · T_junction · rev(T_2)."""
    from hiscli.model.hydraulics import Medium, circuit_impedance

    v = _vehicle(ROLL_PITCH, ["line_model=lumped", "lumped_segments=3"])
    c = v.circuits[0]  # fl.bore → valve, front hose; rr.annulus → valve, rear hose
    s = 1j * np.array([0.5, 9.0, 70.0, 300.0, 900.0])
    med = Medium(v.fluid, s)

    def branch(ch, specs):
        out = med.chamber(float(v.chamber_volume[ch]))
        for sp in specs:
            el = (med.valve(sp.loss_coefficient) if hasattr(sp, "loss_coefficient")
                  else med.line(sp.bore, sp.length, "lumped", sp.bulk_modulus, 3))
            out = out ** el
        return out

    acc = c.accumulator
    Za = acc.polytropic_index * acc.mean_pressure_abs / (s * acc.mean_volume)
    left, right = branch(c.chambers[0], c.branches[0]), branch(c.chambers[1], c.branches[1])
    T = left ** med.junction(Za) ** right.reversed
    np.testing.assert_allclose(v.circuit_impedance(s, c), circuit_impedance(T), rtol=1e-10)


def test_modes_agree_across_line_models():
    """A second method for the lines: 4 lumped π-sections and the exact distributed line (both with Bessel
    friction) give the same modes well below the lines' quarter-wave frequency c/4l ≈ 80 Hz."""
    lumped = _vehicle(ROLL, ["line_model=lumped", "lumped_segments=4"]).modes()
    exact = _vehicle(ROLL, ["line_model=distributed"]).modes()
    assert lumped.names == exact.names
    for a, b in zip(lumped.modes, exact.modes, strict=True):
        assert abs(a.s / b.s - 1) < 1e-4, a.name
