"""The integrated half-car model against the paper, analytic limits and second methods."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from hiscli.config import load_config
from hiscli.effects.base import FDElement
from hiscli.effects.top_mount_compliance import Mount
from hiscli.model import halfcar_from_config
from hiscli.units import P_ATM, hz_to_rad, rad_to_hz

BAR = 1e5


@pytest.fixture(scope="module")
def paper_table3(paper_csv):
    return pd.read_csv(paper_csv, comment="#")


def test_table3_modes_match_the_paper(cfg, paper_table3):
    """Acceptance: k_v 2.665e9, 10 bar, anti-oppositional: ω_n within 2 %, ζ within 5 % (relative)."""
    for mc in (1, 2, 3):
        modes = halfcar_from_config(cfg, mc, "anti-oppositional", 10 * BAR).modes()
        for name in ("bounce", "roll"):
            row = paper_table3[(paper_table3.mass_config == mc) & (paper_table3["mode"] == name)].iloc[0]
            m = modes[name]
            assert m.omega_n == pytest.approx(row.omega_n_rad_s, rel=0.02), (mc, name)
            assert m.zeta == pytest.approx(row.zeta, rel=0.05), (mc, name)


def test_rig_of_record_reference_figures(cfg):
    """specs/rig-of-record.md: lumped-line model of record, MC 1–3 and the MC 4 roll frequencies."""
    ref = {1: (7.834, 0.409, 12.47, 0.175), 2: (7.834, 0.409, 14.17, 0.197), 3: (7.834, 0.409, 18.87, 0.252)}
    for mc, (wb, zb, wr, zr) in ref.items():
        m = halfcar_from_config(cfg, mc).modes()
        assert m["bounce"].omega_n == pytest.approx(wb, rel=2e-3)
        assert m["bounce"].zeta == pytest.approx(zb, abs=1e-3)
        assert m["roll"].omega_n == pytest.approx(wr, rel=2e-3)
        assert m["roll"].zeta == pytest.approx(zr, abs=1e-3)
    for p, f in ((15, 2.73), (20, 3.06), (25, 3.30)):
        roll = halfcar_from_config(cfg, 4, "anti-oppositional", p * BAR).modes()["roll"]
        assert roll.frequency_hz == pytest.approx(f, abs=0.01)


def test_mass_config_4_arrangements(cfg):
    ao = [halfcar_from_config(cfg, 4, "anti-oppositional", p * BAR).modes() for p in (15, 20, 25)]
    roll_f = [m["roll"].frequency_hz for m in ao]
    roll_z = [m["roll"].zeta for m in ao]
    assert all(2.5 < f < 3.6 for f in roll_f)
    assert roll_f[0] < roll_f[1] < roll_f[2]
    assert roll_z[0] > roll_z[1] > roll_z[2]
    bare = halfcar_from_config(cfg, 4, "none").modes()
    for p, mao in zip((15, 20, 25), ao, strict=True):
        mas = halfcar_from_config(cfg, 4, "anti-synchronous", p * BAR).modes()
        # anti-synchronous stiffens bounce well above both AO and the bare rig ...
        assert mas["bounce"].frequency_hz > 1.5 * mao["bounce"].frequency_hz
        assert mas["bounce"].frequency_hz > 1.5 * bare["bounce"].frequency_hz
        # ... and leaves roll soft: near the bare rig's roll, far below AO's
        assert mas["roll"].frequency_hz < 1.1 * bare["roll"].frequency_hz
        assert mas["roll"].frequency_hz < 0.6 * mao["roll"].frequency_hz


def test_quasi_static_hydraulic_stiffness(cfg):
    """his-physics.md §2 quasi-static table: k_g = n p_m / V_m per circuit."""
    p = 20 * BAR
    acc = cfg.hydraulics.accumulator
    pm = p + P_ATM
    vm = acc.gas_volume * (acc.precharge + P_ATM) / pm
    kg = acc.polytropic_index * pm / vm
    d, dr = cfg.hydraulics.cylinder.bore, cfg.hydraulics.cylinder.rod
    ap, aa = np.pi * d**2 / 4, np.pi * (d**2 - dr**2) / 4
    b = cfg.mechanics.half_track
    s = np.array([1e-6j])
    roll = np.array([0, 0, 0, 1.0])
    bounce = np.array([0, 0, 1.0, 0])

    def stiffness(arr, v):
        hc = halfcar_from_config(cfg, 4, arr, p)
        K = hc.E.T @ hc.strut_stiffness(s)[0] @ hc.E
        return (v @ K @ v).real

    assert stiffness("anti-oppositional", roll) == pytest.approx(2 * kg * b**2 * (ap + aa) ** 2, rel=1e-6)
    assert stiffness("anti-oppositional", bounce) == pytest.approx(2 * kg * (ap - aa) ** 2, rel=1e-6)
    assert abs(stiffness("anti-synchronous", roll)) < 1e-9 * stiffness("anti-oppositional", roll)
    assert stiffness("anti-synchronous", bounce) == pytest.approx(4 * kg * (ap**2 + aa**2), rel=1e-6)


@pytest.mark.parametrize("arrangement", ["anti-oppositional", "anti-synchronous"])
def test_impedance_is_reciprocal_and_hydraulics_are_passive(cfg, arrangement):
    for model in ("rl", "lumped", "distributed"):
        c = load_config("configs/uts-halfcar.yaml", [f"hydraulics.line_model={model}",
                                                      "hydraulics.cylinder.dead_volume=20 cm^3"])
        hc = halfcar_from_config(c, 4, arrangement, 20 * BAR)
        omega = hz_to_rad(np.logspace(-1, 2, 300))
        Z = hc.hyd.impedance(1j * omega)
        np.testing.assert_allclose(Z, np.swapaxes(Z, 1, 2), rtol=1e-10, atol=1e-6 * np.abs(Z).max())
        Cp = hc.hydraulic_damping(1j * omega)
        herm = (Cp + np.conj(np.swapaxes(Cp, 1, 2))) / 2
        eig = np.linalg.eigvalsh(herm)
        assert eig.min() >= -1e-9 * np.abs(eig).max(), model


def test_without_hydraulics_matches_a_hand_built_4dof_model(cfg):
    hc = halfcar_from_config(cfg, 1, "none")
    m, M, I, b = 49.4, 645.7, 345.6, 0.75
    ksl, ksr, ktl, ktr = 20.6e3, 20.4e3, 182.8e3, 185.6e3
    Mh = np.diag([m, m, M, I])
    Kh = np.array([
        [ksl + ktl, 0, -ksl, -ksl * b],
        [0, ksr + ktr, -ksr, ksr * b],
        [-ksl, -ksr, ksl + ksr, (ksl - ksr) * b],
        [-ksl * b, ksr * b, (ksl - ksr) * b, (ksl + ksr) * b**2],
    ])
    np.testing.assert_allclose(hc.mech.M, Mh)
    np.testing.assert_allclose(hc.mech.K, Kh, rtol=1e-12)
    omega = hz_to_rad(np.linspace(0.2, 20, 100))
    tr = hc.transmissibility(omega)
    B = Kh[None] - omega[:, None, None] ** 2 * Mh
    Y = np.linalg.solve(B[:, 1:, 1:], -B[:, 1:, 0:1])[:, :, 0]
    np.testing.assert_allclose(tr.wheel_right, Y[:, 0], rtol=1e-10)
    np.testing.assert_allclose(tr.roll, Y[:, 2], rtol=1e-10)
    w_hand = np.sort(np.sqrt(np.linalg.eigvals(np.linalg.solve(Mh, Kh)).real))
    w_model = np.sort([mode.omega_n for mode in hc.modes().modes])
    np.testing.assert_allclose(w_model, w_hand, rtol=1e-8)


@pytest.mark.parametrize("arrangement", ["anti-oppositional", "anti-synchronous"])
def test_lumped_and_distributed_lines_agree_below_20_hz(arrangement):
    omega = hz_to_rad(np.linspace(0.25, 20, 80))
    out = {}
    for model in ("lumped", "distributed"):
        c = load_config("configs/uts-halfcar.yaml", [f"hydraulics.line_model={model}"])
        out[model] = halfcar_from_config(c, 4, arrangement, 20 * BAR).transmissibility(omega).magnitudes()
    np.testing.assert_allclose(out["lumped"], out["distributed"], rtol=0.01)


def test_static_limit_of_the_transmissibilities(cfg):
    """With the left wheel lifted by U statically the body pivots about the right strut, leaving every
    spring unstrained: right wheel 0, bounce U/2, roll U/(2b)."""
    b = cfg.mechanics.half_track
    for arr in ("anti-oppositional", "anti-synchronous", "none"):
        tr = halfcar_from_config(cfg, 4, arr, 20 * BAR).transmissibility(np.array([1e-5]))
        assert abs(tr.wheel_right[0]) < 1e-6
        assert tr.bounce[0] == pytest.approx(0.5, abs=1e-6)
        assert tr.roll[0] == pytest.approx(1 / (2 * b), abs=1e-6)


def test_hz_and_rad_s_round_trips_and_peak_location(cfg):
    x = np.array([0.1, 1.0, 20.0])
    np.testing.assert_allclose(rad_to_hz(hz_to_rad(x)), x)
    assert hz_to_rad(1.0) == pytest.approx(2 * np.pi)
    assert rad_to_hz(2 * np.pi) == pytest.approx(1.0)
    # the undamped bare rig with the left wheel held: |T| is infinite at the natural frequencies of
    # the constrained system, computed here by hand in rad/s and converted once to Hz
    hc = halfcar_from_config(cfg, 4, "none")
    K, M = hc.mech.K[1:, 1:], hc.mech.M[1:, 1:]
    f_nat = np.sort(np.sqrt(np.linalg.eigvals(np.linalg.solve(M, K)).real)) / (2 * np.pi)
    for fn in f_nat:
        at = hc.transmissibility(hz_to_rad(np.array([fn, 1.01 * fn]))).magnitudes().max(axis=1)
        assert at[0] > 1e6 * at[1]


def test_stiff_top_mount_reproduces_the_nominal_model(cfg):
    from dataclasses import replace

    hc = halfcar_from_config(cfg, 4, "anti-oppositional", 20 * BAR)
    stiff = replace(hc, elements=(FDElement(strut_mount=Mount(stiffness=1e13).dynamic_stiffness),))
    omega = hz_to_rad(np.linspace(0.5, 20, 50))
    np.testing.assert_allclose(stiff.transmissibility(omega).magnitudes(),
                               hc.transmissibility(omega).magnitudes(), rtol=1e-5)
    # a soft mount in series with the gas spring lowers roll; in series with the valves it cuts
    # their damping of wheel hop
    soft = replace(hc, elements=(FDElement(strut_mount=Mount(stiffness=2e5).dynamic_stiffness),))
    assert soft.modes()["roll"].omega_n < 0.98 * hc.modes()["roll"].omega_n
    assert soft.modes()["wheel_hop_in_phase"].zeta < 0.9 * hc.modes()["wheel_hop_in_phase"].zeta


def test_road_frf_is_consistent_with_the_dynamic_stiffness(cfg):
    hc = halfcar_from_config(cfg, 4, "anti-oppositional", 20 * BAR)
    omega = hz_to_rad(np.array([1.0, 5.0, 12.0]))
    H = hc.road_frf(omega)
    B = hc.dynamic_stiffness(1j * omega)
    F = hc.mech.road_forcing(1j * omega)
    np.testing.assert_allclose(B @ H, F, atol=1e-6 * np.abs(F).max())
    # the ω → 0 limit of a unit bounce road input lifts everything by 1
    H0 = hc.road_frf(np.array([1e-6]))[0]
    np.testing.assert_allclose((H0[:, 0] + H0[:, 1]).real, [1, 1, 1, 0], atol=1e-6)


def test_paper_notation_and_dynamic_stiffness_agree(cfg):
    """B(s) = s²M + s(C + C'(s)) + K with C' = −D1 A Z A D2 (Eq. 3) equals the strut assembly."""
    hc = halfcar_from_config(cfg, 4, "anti-synchronous", 20 * BAR)
    s = 1j * hz_to_rad(np.array([0.7, 3.0, 11.0]))
    m = hc.mech
    B_paper = (s[:, None, None] ** 2 * m.M + s[:, None, None] * (m.C + hc.hydraulic_damping(s)) + m.K)
    np.testing.assert_allclose(hc.dynamic_stiffness(s), B_paper, rtol=1e-10, atol=1e-8)
    np.testing.assert_allclose(hc.D1, -hc.D2.T)


def test_committed_paper_table_is_the_shared_reference(shared):
    from pathlib import Path

    ours = Path(__file__).resolve().parents[1] / "data" / "paper-table3.csv"
    assert ours.read_bytes() == (shared / "reference" / "paper-tables.csv").read_bytes()
