"""Energy balance of the virtual four-post rig (hiscli.rig.post): over a driven run from rest, the work the
posts do equals the energy dissipated (dampers, friction, valves with their nonlinear excess, lines,
accumulator valve) plus the change of stored energy (kinetic, line oil, springs, tyres, chamber
compressibility, polytropic gas).  The budget (`hiscli.rig.post.energy`) is written from the physical
setup, not from the assembled equations, so a wrong sign or missing term breaks the balance."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import simpson

from hiscli.config.topology import load_vehicle_config
from hiscli.rig.experiments import ramped_sine_drive
from hiscli.rig.integrate import rk4
from hiscli.rig.post.energy import power, stored_energy
from hiscli.rig.post.equations import build_post_system, with_drive
from hiscli.rig.post.setup import resolve_post_setup

VEHICLES = Path(__file__).resolve().parents[1] / "configs" / "vehicles"
EFFECTS = {"coulomb_friction": {"force": "40 N"},
           "valve_nonlinearity": {"knee_flow": "2e-5 m^3/s", "slope_ratio": 0.4},
           "gas_polytropic": {"n": 1.3}}


MOUNT = {"top_mount_compliance": {"stiffness": "1e6 N/m", "damping": "200 N*s/m", "loss_factor": 0.05,
                                  "mass": "1.5 kg"}}


# compressible chambers (states p, Q per branch), and incompressible ones (no dead volume: added mass);
# the full car's accumulators behind a damper valve (k_v,acc); top mounts (a node per strut), without the
# friction there: its slope F/v_ε on a 1.5 kg node (5e4 /s) would want a far shorter RK4 step
@pytest.mark.parametrize("name, sets, effects", [
    ("fullcar-roll-his", ["circuits.left_bore.accumulator.valve=damper_valve"], EFFECTS),
    ("uts-halfcar-topology", [], EFFECTS),
    ("fullcar-roll-pitch-his", [], {**EFFECTS, "coulomb_friction": None, **MOUNT}),
    ("fullcar-roll-his", [], {**EFFECTS, "fluid_compliance": {"bulk_modulus": "6e8 Pa"}}),  # T-sections
])
def test_energy_balance(name, sets, effects):
    cfg = load_vehicle_config(VEHICLES / f"{name}.yaml", sets)
    setup = resolve_post_setup(cfg, effects=effects)
    g = np.array([1.0, 0.3, -0.5, 0.0][: len(setup.stations)])  # an uneven pattern: every DOF moves
    system = with_drive(build_post_system(setup, mount_loss_omega=2 * np.pi * 3.0), g)
    X, f, dt, T = 8e-3, 2.7, 4e-4, 1.2  # 8 mm: the valves well past their knee, the gas law nonlinear
    u3 = ramped_sine_drive(X, np.array([2 * np.pi * f]), np.array([1.5 / f]))

    def u(t):
        a = u3(t)
        return np.concatenate([a, a[:, :2]], axis=1)

    _, xs = rk4(system.make_rhs(drive=u), np.zeros((1, system.n_states)), dt, int(round(T / dt)),
                observe=lambda t, x, dx: np.concatenate([x[0], u(t)[0, :2]]))
    x, r = xs[:, :-2], xs[:, -2:]
    xi, xi_dot = r[:, :1] * g, r[:, 1:2] * g
    E = stored_energy(system, x, xi)
    P_in, D = power(system, x, xi, xi_dot)
    W, lost = simpson(P_in, dx=dt), simpson(D, dx=dt)
    assert W > 1.0 and E.max() > 0.05 * W  # a run that stores and spends energy
    print(name, f"W = {W:.4g} J, residual {(W - lost - (E[-1] - E[0])) / W:.1e}")
    assert abs(W - lost - (E[-1] - E[0])) < 1e-6 * W
