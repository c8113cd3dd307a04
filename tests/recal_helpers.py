"""Campaigns with a wrong config value (acceptance 4 of issue 24), for the tests and the report's numbers.

The truth is the rig of record with `--set` overrides; the virtual rig simulates rig_data/'s programme (3 free
decays, mass configs 1-3; 6 stepped sines, mass config 4) with it, and the diagnosis is given the nominal
config.  Every recording is synthetic.
"""

from __future__ import annotations

import json
import zlib
from pathlib import Path

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "uts-halfcar.yaml"

# key family -> (the truth's --set overrides, the key to be named, its true value in SI)
CASES = {
    "sprung_mass": (["mass_configs.4.sprung_mass=611.6 kg"], "mass_configs.4.sprung_mass", 611.6),
    "roll_inertia": (["mass_configs.4.roll_inertia=277 kg*m^2"], "mass_configs.4.roll_inertia", 277.0),
    "suspension_stiffness": (["mechanics.suspension_stiffness.right=21.6 kN/m"],
                             "mechanics.suspension_stiffness.right", 21600.0),
    "tyre_stiffness": (["mechanics.tyre_stiffness.right=196.7 kN/m"], "mechanics.tyre_stiffness.right",
                       196700.0),
    "suspension_damping": (["mechanics.suspension_damping.right=1 kN*s/m"],
                           "mechanics.suspension_damping.right", 1000.0),
    "tyre_damping": (["mechanics.tyre_damping.right=1 kN*s/m"], "mechanics.tyre_damping.right", 1000.0),
    "gas_volume": (["hydraulics.circuits.B.accumulator.gas_volume=168.7 cm^3"],
                   "hydraulics.circuits.B.accumulator.gas_volume", 168.7e-6),
}
OFFSET_TRUE, OFFSET_STATED = 0.63, 0.6  # m: the sprung accelerometers sit 3 cm further out than stated
# Hz between the sweeps' steps (rig_data/'s 0.25): at 1 Hz every family is named and recovered as at 0.25 Hz
# (to 0.02-0.1 %, within 0.36-0.94 standard errors, gas one circuit still `partial`, 3.8 off; a spring 12 %
# stiff named on its range's edge) for ~20 % less CPU a campaign, but the right spring's value is 0.23 % off
# (limit 0.2 %): its campaign keeps rig_data's steps
F_STEP = 1.0
F_STEP_KEPT = {"suspension_stiffness": 0.25}


def make_campaign(out: Path, sets: list[str], seed: int, offset: float = OFFSET_STATED,
                  f_step: float = F_STEP) -> list[Path]:
    """rig_data/'s programme on the truth config (`sets` on the rig of record), its sweeps' steps `f_step`
    apart; the recordings state the offset 0.6 m whatever the true `offset`."""
    from hiscli.config import load_config
    from hiscli.io.recording import write_recording
    from hiscli.rig.campaign import FS, NOISE, STEPPED
    from hiscli.rig.experiments import simulate_free_decay, simulate_stepped_sine

    cfg = load_config(CONFIG, sets)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    base = zlib.crc32(json.dumps([sets, seed]).encode()) % 100_000
    for i, mc in enumerate((1, 2, 3)):
        rec, _ = simulate_free_decay(cfg, mc, "anti-oppositional", 10e5, seed=base + i, fs=FS,
                                     noise_std=NOISE, sprung_sensor_offset_m=offset)
        paths.append(_write(rec, out / f"free-decay_mc{mc}.h5", write_recording))
    for j, arr in enumerate(("anti-oppositional", "anti-synchronous")):
        for k, bar in enumerate((15, 20, 25)):
            rec, _ = simulate_stepped_sine(cfg, 4, arr, bar * 1e5, seed=base + 10 + 3 * j + k, fs=FS,
                                           noise_std=NOISE, sprung_sensor_offset_m=offset, f_step=f_step,
                                           **STEPPED)
            paths.append(_write(rec, out / f"stepped-sine_mc4_{arr[5:9]}_{bar}bar.h5", write_recording))
    return paths


def _write(rec, path: Path, write) -> Path:
    rec.sprung_sensor_offset_m = OFFSET_STATED  # what the lab's tape measure said
    write(rec, path)
    return path


def diagnose(paths: list[Path], out: Path, work: list | None = None) -> dict:
    """`his diagnose` of the campaign with the nominal rig of record; its summary.  `work`: a list to which
    the command's `Diagnosis` (its result's `.work`) is appended."""
    import pytest

    import hiscli.api
    from hiscli.api.diagnosis import diagnose as api_diagnose
    from hiscli.cli.main import main

    def kept(*args, **kwargs):
        result = api_diagnose(*args, **kwargs)
        work.append(result.work)
        return result

    with pytest.MonkeyPatch.context() as mp:
        if work is not None:  # the command looks `diagnose` up in hiscli.api when it runs
            mp.setattr(hiscli.api, "diagnose", kept, raising=False)
        assert main(["diagnose", str(CONFIG), *map(str, paths), "--no-figures", "--out", str(out)]) == 0
    return json.loads((out / "summary.json").read_text())
