"""Circuit pressures as outputs: the model's junction pressure per unit drive, the virtual rig's pressure
channels, their stepped-sine transmissibilities, and fit-forced / diagnose using them.  All data here are
synthetic (virtual rig or generated sines)."""

from __future__ import annotations

import numpy as np
import pytest

from hiscli.analysis.frf import FRFData
from hiscli.analysis.stepped_sine import process_stepped_sine
from hiscli.io.types import CHANNELS, Recording, Step
from hiscli.model import halfcar_from_config
from hiscli.model.halfcar import S_CHAMBERS
from hiscli.rig.experiments import EXTRA_NOISE, simulate_stepped_sine

PRESSURES = ("pressure_A", "pressure_B")
# through both body resonances (≈ 1.2–1.8 Hz roll/bounce at 20 bar) and wheel hop (≈ 9–11 Hz)
FREQS = np.array([1.0, 1.5, 2.0, 3.0, 4.5, 7.0, 9.5, 11.0, 14.0])


def test_junction_pressure_is_the_accumulator_law_of_the_net_displaced_volume(cfg):
    """Incompressible (rl) lines: whatever the chambers push out reaches the accumulator, so the junction
    pressure is Z_acc (q_a + q_b), Z_acc = n p_m/(s V_m) (conservation of volume and the linearised gas
    law), though the model walks the valve and line branch from the chamber pressures to get it."""
    m = halfcar_from_config(cfg, 4, "anti-oppositional", 20e5)
    w = 2 * np.pi * np.array([0.3, 1.4, 3.0, 10.0, 19.0])
    res = m.response(w)
    s = 1j * w
    q = m.hyd.areas * (np.einsum("nij,nj->ni", res.P, res.y) @ S_CHAMBERS.T) * s[:, None]
    acc = m.hyd.accumulator
    z_acc = acc.polytropic_index * acc.mean_pressure_abs / (s * acc.mean_volume)
    tr = res.transmissibility
    for c in ("A", "B"):
        a, b = m.hyd.chambers(c)
        np.testing.assert_allclose(getattr(tr, f"pressure_{c}"), z_acc * (q[:, a] + q[:, b]), rtol=1e-9)
    assert abs(tr.pressure_A[2]) > 1e7  # Pa/m at 3 Hz: tens of kPa per mm of drive, a real signal


def _rig_and_model(cfg, arrangement: str, amplitude: float = 3e-4):
    rec, _ = simulate_stepped_sine(cfg, 4, arrangement, 20e5, frequencies_hz=FREQS, amplitude=amplitude,
                                   noise_std=0.0, extra_channels=PRESSURES, fs=500.0)
    return rec, halfcar_from_config(cfg, 4, arrangement, 20e5).transmissibility(2 * np.pi * FREQS)


@pytest.mark.parametrize("arrangement", ["anti-oppositional", "anti-synchronous"])
def test_model_pressure_transmissibility_matches_the_virtual_rig_in_the_linear_limit(cfg, arrangement):
    """Acceptance (issue 25, 5): ±0.3 mm on the nominal rig (gas swing < 1 %, linear valves), every step
    within 1 % of the model's complex T_p in both circuits.  The rig integrates its own chambers and gas law
    (`RigSystem.circuit_pressure`); the analysis takes T_p = −ω² X_p/X_wl from its channels."""
    rec, model = _rig_and_model(cfg, arrangement)
    res = process_stepped_sine(rec)
    assert res.pressure_names == PRESSURES
    np.testing.assert_allclose(res.frequency_hz, FREQS)
    for j, nm in enumerate(PRESSURES):
        rel = np.abs(res.pressure[:, j] / getattr(model, nm) - 1)
        assert rel.max() < 0.01, (nm, rel)
        # the channel holds the gauge pressure with its mean, p_m = 20 bar (+ the gas law's second-order
        # rectification p̂²(n+1)/(4n p_m,abs): 360 Pa at the 42 kPa of the anti-synchronous 3 Hz step)
        np.testing.assert_allclose(res.pressure_mean[:, j], 20e5, rtol=5e-4)
    # σ: the 100 Pa transducer noise, as the fits see it; the errors are within a few σ
    err = np.abs(np.abs(res.pressure) - np.abs(np.column_stack([model.pressure_A, model.pressure_B])))
    assert np.all(err < 5 * res.sigma_pressure + 2e-3 * np.abs(res.pressure))


def test_an_accumulator_valve_enters_the_junction_pressure_alike_in_model_and_rig(cfg):
    """With a damper valve at the accumulator (k_v,acc = 2.665e9) the junction pressure is p_gas + k_v,acc ṅ:
    it moves 15–110 % from the valveless rig's, and model and rig still agree within 1 %."""
    valved = cfg.model_copy(deep=True)
    valved.hydraulics.accumulator.valve = "cylinder_valve"
    f = np.array([1.5, 3.0, 7.0, 11.0])
    rec, _ = simulate_stepped_sine(valved, 4, "anti-oppositional", 20e5, frequencies_hz=f, amplitude=3e-4,
                                   noise_std=0.0, extra_channels=PRESSURES, fs=500.0)
    res = process_stepped_sine(rec)
    model = halfcar_from_config(valved, 4, "anti-oppositional", 20e5).transmissibility(2 * np.pi * f)
    plain = halfcar_from_config(cfg, 4, "anti-oppositional", 20e5).transmissibility(2 * np.pi * f)
    for j, nm in enumerate(PRESSURES):
        assert np.abs(res.pressure[:, j] / getattr(model, nm) - 1).max() < 0.01
        assert np.abs(getattr(model, nm) / getattr(plain, nm) - 1).min() > 0.1


def test_pressure_sigma_matches_the_scatter_of_repeated_noisy_steps():
    """σ_|T_p| from one harmonic fit against the spread of T_p over 300 noise draws (a second method)."""
    fs, f, n = 200.0, 3.0, 1200
    t = np.arange(n) / fs
    w = 2 * np.pi * f
    x_wl, p_amp, sig_p, sig_a = 2.0, 4e3, 150.0, 0.05
    rng = np.random.default_rng(5)
    est, sig = [], []
    for _ in range(300):
        acc = np.column_stack([0.5 * np.sin(w * t), 0.4 * np.sin(w * t), x_wl * np.sin(w * t),
                               0.1 * np.sin(w * t)]) + sig_a * rng.standard_normal((n, 4))
        p = 20e5 + p_amp * np.sin(w * t + 0.7) + sig_p * rng.standard_normal(n)
        data = np.column_stack([acc, p])
        rec = Recording(kind="stepped-sine", arrangement="anti-oppositional", dampers_installed=True,
                        mass_config=4, mean_pressure_Pa=20e5, sample_rate_Hz=fs,
                        channels=[*CHANNELS, "pressure_A"], channel_units=["m/s^2"] * 4 + ["Pa"],
                        sprung_sensor_offset_m=0.6,
                        steps=[Step(acceleration=data, frequency_hz=f, amplitude_m=x_wl / w**2, name="000")])
        r = process_stepped_sine(rec)
        est.append(abs(r.pressure[0, 0]))
        sig.append(r.sigma_pressure[0, 0])
    assert abs(np.mean(est) / (w**2 * p_amp / x_wl) - 1) < 2e-3
    assert np.std(est) == pytest.approx(np.mean(sig), rel=0.12)


def test_frf_outputs_and_weights_hold_the_pressures_and_leave_other_data_alone(cfg):
    rec, _ = _rig_and_model(cfg, "anti-oppositional")
    rec.steps = rec.steps[:4]
    res = process_stepped_sine(rec)
    d = FRFData.from_stepped_sine(rec, res)
    assert d.outputs().shape == (4, 5) and d.output_sigma().shape == (4, 5)
    w = d.output_weights()
    np.testing.assert_array_equal(w[:, :3], 1.0)
    # a pressure term's weighted noise variance is the mean |T| term's
    np.testing.assert_allclose(w[:, 3:] * d.pressure_sigma**2, np.mean(d.sigma**2))
    bare = FRFData.from_stepped_sine(rec, res)
    bare.pressure_names, bare.pressure, bare.pressure_sigma = (), None, None
    np.testing.assert_array_equal(bare.outputs(), bare.magnitude)
    assert bare.output_weights() is None and bare.output_sigma() is bare.sigma
    assert EXTRA_NOISE["pressure_A"] == 100.0


def _without_pressures(rec: Recording) -> Recording:
    """The same recording with its pressure channels left out (a version-1 file's four accelerometers)."""
    import copy

    keep = [i for i, c in enumerate(rec.channels) if c not in PRESSURES]
    out = copy.copy(rec)
    out.channels, out.channel_units = [rec.channels[i] for i in keep], None
    out.steps = [copy.copy(st) for st in rec.steps]
    for st in out.steps:
        st.acceleration = st.acceleration[:, keep]
    return out


@pytest.mark.slow  # ~15 s: one power-study campaign, simulated and diagnosed twice
def test_a_weak_top_mount_the_accelerations_miss_is_named_with_the_pressures(tmp_path):
    """Acceptance (issue 25, 6), one campaign of the power study's programme (3 free decays, 6 sweeps):
    a top mount of 7.3e7 N/m (1.5 σ of |T|).  With the circuit pressures as further outputs the mount is
    named, and not the fluid compliance that softens the same hydraulic path.  From the accelerations alone
    the held-out gap stayed below the practical threshold (`none`) while a uniform floor of 5e-4 of |T| put
    the noise at χ²/n 0.66; with σ at the noise (`diagnosis.data`) they name the mount too."""
    from pathlib import Path

    from hiscli.config.schema import RigConfig
    from hiscli.diagnosis.workflow import run_diagnosis
    from hiscli.io.recording import write_recording
    from hiscli.study import power

    root = Path(__file__).resolve().parents[1]
    _, task = power.load_power_study(root / "benchmarks" / "diagnose_power.yaml")
    case = {"effects": {"top_mount_compliance": {"stiffness": 7.32e7}}, "post": [], "pressures": True,
            "seed": power.case_seed(777, "top_mount_complianceweak", 0)}
    recs = power.simulate(task, case)
    cfg = RigConfig.model_validate(task["base"])
    out = {}
    for label, rs in (("accelerations", [_without_pressures(r) for r in recs]), ("pressures", recs)):
        paths = []
        for i, rec in enumerate(rs):
            paths.append(tmp_path / f"{label}_{i:02d}_{rec.kind}.h5")
            write_recording(rec, paths[-1])
        out[label] = run_diagnosis(cfg, paths, jobs=1)
    for d in (out["accelerations"], out["pressures"]):
        assert d.outcome == "named" and d.named_effects[:1] == ["top_mount_compliance"], (d.outcome, d.named)
    d = out["pressures"]
    assert d.data.frf[0].pressure_names == PRESSURES


def test_fit_forced_with_pressures_recovers_the_rigs_valve_and_narrows_its_interval(cfg):
    """Theory 2 (describing functions in) on a virtual-rig sweep with pressure channels: k_v within 0.3 % of
    the rig's (the config's 2.665e9 kg/s/m⁴) and an interval no wider than from the accelerations alone;
    the same recording without its pressures gives the fit of the accelerations alone."""
    from hiscli.fitting.forced import fit_theory2

    rec, _ = simulate_stepped_sine(cfg, 4, "anti-oppositional", 20e5, seed=4, fs=200.0,
                                   frequencies_hz=np.arange(1.0, 15.1, 1.0), extra_channels=PRESSURES)
    both = FRFData.from_stepped_sine(rec, process_stepped_sine(rec))
    bare = FRFData.from_stepped_sine(rec, process_stepped_sine(_without_pressures(rec)))
    assert both.pressure_names == PRESSURES and not bare.pressure_names
    kv = 2.665e9
    f_p, f_a = (fit_theory2(cfg, [d], describing=True) for d in (both, bare))
    assert abs(f_p.k_v / kv - 1) < 3e-3
    assert f_p.ci[0] < kv < f_p.ci[1] or abs(f_p.k_v / kv - 1) < 1e-3
    assert f_p.ci[1] - f_p.ci[0] <= f_a.ci[1] - f_a.ci[0]
    # the pressures' weights make their noise part of ε the |T| terms' mean, per pressure column
    assert f_p.noise_epsilon == pytest.approx(bare.noise_epsilon() * 5 / 3, rel=1e-9)
