"""Two-port elements and circuits, each against an independent reference."""

from __future__ import annotations

import numpy as np
import pytest

from hiscli.model.hydraulics import (
    FluidProps,
    Medium,
    TwoPort,
    bessel_friction_factor,
    circuit_impedance,
    transmission_line,
)

OIL = FluidProps(density=870.0, viscosity=0.028, bulk_modulus=1.5e9)
OMEGA = 2 * np.pi * np.logspace(-1, 2, 200)  # 0.1–100 Hz


def assert_identity(a: TwoPort, b: TwoPort):
    """a ** b is the identity, to rounding relative to the size of each product term."""
    prod = (a ** b).T
    scale = np.abs(b.T) @ np.abs(a.T)
    assert np.all(np.abs(prod - np.eye(2)) <= 1e-10 * scale)


def medium():
    return Medium.on_omega(OIL, OMEGA)


def test_lossless_line_is_unimodular_and_cascades_with_its_inverse_to_identity():
    s = 1j * OMEGA
    c = np.sqrt(OIL.bulk_modulus / OIL.density)
    area = np.pi * 0.00635**2
    line = transmission_line(s * 2.0 / c, np.full_like(s, OIL.density * c / area))
    np.testing.assert_allclose(line.det, 1.0, atol=1e-12)
    assert_identity(line, line.inv)
    assert_identity(line.inv, line)


@pytest.mark.parametrize("model", ["distributed", "linear_friction", "lumped", "rl"])
def test_every_line_model_is_reciprocal(model):
    line = medium().line(0.0127, 0.5, model, bulk_modulus=0.5e9, segments=3)
    np.testing.assert_allclose(line.det, 1.0, atol=1e-9)
    assert_identity(line, line.inv)


def test_dissipative_pipe_tends_to_poiseuille_plus_four_thirds_inertance():
    r = 0.00665
    area = np.pi * r**2
    w = np.array([1e-4, 1e-3])
    n = bessel_friction_factor(1j * w, r, OIL.nu)
    zp = OIL.density * 1j * w / area * n  # series impedance per metre
    poiseuille = 8 * OIL.viscosity / (np.pi * r**4)
    np.testing.assert_allclose(zp.real, poiseuille, rtol=1e-6)
    np.testing.assert_allclose(zp.imag / w, 4.0 / 3.0 * OIL.density / area, rtol=1e-4)
    # the same limit through a whole short pipe's transfer matrix: −T12 = Z' l
    pipe = Medium.on_omega(OIL, w).line(2 * r, 0.5, "distributed")
    np.testing.assert_allclose(-pipe.T[:, 0, 1].real, poiseuille * 0.5, rtol=1e-5)


def test_bessel_friction_factor_is_stable_at_high_womersley_number():
    r = 0.00665
    w = np.logspace(0, 9, 50)  # Womersley number up to ~3e4
    n = bessel_friction_factor(1j * w, r, OIL.nu)
    assert np.all(np.isfinite(n))
    alpha = r * np.sqrt(w / OIL.nu)
    big = alpha > 100
    # boundary-layer asymptote: N ≈ 1 + 2/(κ' ) with |N − 1| ≈ 2/α (inertance → ρ/A)
    np.testing.assert_allclose(np.abs(n[big] - 1.0) * alpha[big], 2.0, rtol=0.05)


def test_valve_and_chamber_elements():
    m = medium()
    v = m.valve(2.665e9)
    np.testing.assert_allclose(v.T[:, 0, 1], -2.665e9)
    ch = m.chamber(1e-4)
    np.testing.assert_allclose(ch.T[:, 1, 0], -1j * OMEGA * 1e-4 / OIL.bulk_modulus)


def test_reversed_element_is_seen_from_the_other_end():
    m = medium()
    chain = m.valve(1e9) ** m.line(0.0127, 0.3, "rl")
    rev = chain.reversed
    # reversing twice gives the element back, and rev(a ** b) == rev(b) ** rev(a)
    np.testing.assert_allclose(rev.reversed.T, chain.T, rtol=1e-12)
    a, b = m.valve(1e9), m.line(0.0127, 0.3, "rl")
    np.testing.assert_allclose((a ** b).reversed.T, (b.reversed ** a.reversed).T, rtol=1e-12)


def test_circuit_impedance_matches_nodal_analysis():
    """Second method: with series branches z_a, z_b and the accumulator Z_acc at the junction,
    p_a = z_a q_a + Z_acc (q_a + q_b), p_b = z_b q_b + Z_acc (q_a + q_b)."""
    m = medium()
    s = m.s
    z_acc = 1.4 * 1.1e6 / (s * 6.6e-5)
    left = m.valve(2.665e9) ** m.line(0.0127, 0.3, "rl")
    right = m.valve(2.0e9) ** m.line(0.0127, 0.5, "rl") ** m.line(0.0133, 0.5, "rl")
    T = left ** m.junction(z_acc) ** right.reversed
    Z = circuit_impedance(T)
    za, zb = -left.T[:, 0, 1], -right.T[:, 0, 1]
    expect = np.empty_like(Z)
    expect[:, 0, 0] = za + z_acc
    expect[:, 1, 1] = zb + z_acc
    expect[:, 0, 1] = expect[:, 1, 0] = z_acc
    np.testing.assert_allclose(Z, expect, rtol=1e-9)


def test_single_accumulator_circuit_gives_rank_one_impedance():
    m = medium()
    z_acc = 1.4 * 1.1e6 / (m.s * 6.6e-5)
    T = TwoPort.identity(m.n) ** m.junction(z_acc)
    Z = circuit_impedance(T)
    np.testing.assert_allclose(Z, z_acc[:, None, None] * np.ones((2, 2)), rtol=1e-12)


@pytest.mark.parametrize("friction", ["bessel", "linear"])
def test_lumped_sections_converge_to_the_distributed_line(friction):
    """Second method: π-sections of the same line tend to the exact cosh/sinh solution."""
    m = Medium.on_omega(OIL, 2 * np.pi * np.linspace(0.5, 20, 40))
    exact = m.line(0.0127, 0.5, "distributed", bulk_modulus=0.5e9, friction=friction)
    one = m.line(0.0127, 0.5, "lumped", bulk_modulus=0.5e9, friction=friction)
    many = m.line(0.0127, 0.5, "lumped", bulk_modulus=0.5e9, segments=16, friction=friction)
    scale = np.abs(exact.T)
    err1 = np.max(np.abs(one.T - exact.T) / scale)
    err16 = np.max(np.abs(many.T - exact.T) / scale)
    assert err1 < 5e-3
    assert err16 < err1 / 100  # second-order convergence in the segment length
