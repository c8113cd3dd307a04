"""One type (FRFData) and one loader (load_frf) for measured transmissibilities, from HDF5 or CSV."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from hiscli.analysis.frf import FRFData, load_frf
from hiscli.analysis.stepped_sine import SteppedSineResult, process_stepped_sine
from hiscli.cli.common import load_forced
from hiscli.errors import InputError
from hiscli.fitting import forced
from hiscli.io.recording import read_recording

ROOT = Path(__file__).resolve().parents[1]
SINE = ROOT / "rig_data" / "nominal" / "stepped-sine_mc4_ao_20bar.h5"
DECAY = ROOT / "rig_data" / "nominal" / "free-decay_mc1_ao_10bar.h5"


@pytest.fixture(scope="module")
def sweep() -> FRFData:
    return load_frf(SINE)


def test_hdf5_and_its_csv_load_to_the_same_frf(sweep, tmp_path):
    """A processed sweep written as a transmissibility CSV reads back, through the same loader, to the same
    |T|, σ and setup (the CSV keeps no phase and no processing)."""
    assert isinstance(sweep.processed, SteppedSineResult) and sweep.complex_values is not None
    rec = read_recording(SINE)
    direct = process_stepped_sine(rec, str(SINE))
    keep = direct.usable & (direct.frequency_hz <= 20.0 + 1e-9)
    assert np.array_equal(sweep.frequency_hz, direct.frequency_hz[keep])
    assert np.array_equal(sweep.complex_values[:, 2], direct.roll[keep])
    sweep.to_csv(tmp_path / "sweep.csv")
    back = load_frf(tmp_path / "sweep.csv")
    assert type(back) is FRFData and back.processed is None and back.complex_values is None
    assert np.allclose(back.magnitude, sweep.magnitude, rtol=1e-12, atol=0)
    assert np.allclose(back.sigma, sweep.sigma, rtol=1e-12, atol=0)
    assert (back.arrangement, back.mass_config, back.mean_pressure_Pa, back.amplitude_m) == (
        sweep.arrangement, sweep.mass_config, sweep.mean_pressure_Pa, pytest.approx(sweep.amplitude_m))
    assert back.sprung_sensor_offset_m is None and sweep.sprung_sensor_offset_m == rec.sprung_sensor_offset_m


def test_fmax_and_refusals(sweep, tmp_path):
    low = load_frf(SINE, fmax_hz=5.0)
    assert low.frequency_hz.max() <= 5.0 and np.array_equal(low.magnitude,
                                                            sweep.magnitude[sweep.frequency_hz <= 5.0])
    with pytest.raises(InputError, match="free-decay recording") as err:
        load_frf(DECAY)
    assert err.value.where == str(DECAY)
    with pytest.raises(InputError, match="usable frequencies"):
        load_frf(SINE, fmax_hz=0.6)
    (tmp_path / "x.txt").write_text("1,2\n")
    with pytest.raises(InputError, match="expected a stepped-sine"):
        load_frf(tmp_path / "x.txt")


def test_one_type_one_loader():
    """The CLI's loader is the library's; the fits' FRFData is the analysis' type, and no module but
    analysis/frf.py reads a transmissibility CSV."""
    assert forced.FRFData is FRFData
    assert load_forced(SINE, 5.0).magnitude.shape == load_frf(SINE, 5.0).magnitude.shape
    hiscli = ROOT / "hiscli"
    readers = [p.relative_to(hiscli).as_posix() for p in hiscli.rglob("*.py")
               if re.search(r"read_transmissibility_csv\(", p.read_text()) and p.name != "csvdata.py"]
    assert readers == ["analysis/frf.py"]
    gone = [p.name for p in hiscli.rglob("*.py") if "TransmissibilityTable" in p.read_text()]
    assert gone == []


def test_model_and_measurement_are_one_frf_type(sweep, cfg):
    """The measured FRFData and the model's Transmissibility are both `hiscli.frf.FRF`s: the same channels,
    table and responses, so a measurement reads a model on its axis (`outputs`) as its own columns."""
    from hiscli.frf import FRF
    from hiscli.model import halfcar_from_config

    tr = halfcar_from_config(cfg, 4, "anti-oppositional", 20e5).transmissibility(sweep.omega)
    assert isinstance(sweep, FRF) and isinstance(tr, FRF) and sweep.as_transmissibility() is sweep
    np.testing.assert_array_equal(sweep.series(), sweep.complex_values)
    np.testing.assert_array_equal(np.abs(sweep.roll), sweep.magnitude[:, 2])
    np.testing.assert_allclose(sweep.frequency_hz, tr.frequency_hz, rtol=1e-15)
    np.testing.assert_array_equal(sweep.outputs(tr), np.abs(np.column_stack([tr.wheel_right, tr.bounce,
                                                                             tr.roll])))
    a, b = sweep.table(), tr.table()
    assert list(a.columns) == list(b.columns)
    np.testing.assert_allclose(a.bounce_phase_deg, np.degrees(np.angle(sweep.complex_values[:, 1])))
    mag = FRFData(sweep.frequency_hz, sweep.magnitude, "anti-oppositional", 4, 2e6)  # a CSV's: |T| only
    np.testing.assert_array_equal(mag.magnitudes(), sweep.magnitude)
    assert mag.pressure_A is None and tr.pressure_A is not None
