"""Input/output: rig recordings (HDF5, specs/recording-format.md) and processed-data CSVs.

The Python API for writing a recording from your own script::

    from hiscli.io import Recording, Step, write_recording
    write_recording(Recording(kind="stepped-sine", ..., steps=[Step(acc, 2.0, 2.6e-3)]), "rec.h5")

A vehicle on a post rig (format version 3) is a `VehicleRecording` of `VehicleEvent`s, `VehicleStep`s or
`VehicleRun`s (io/vehicle_format.py), read and written by the same two functions.  See
docs/recording-format.md.
"""

from hiscli.io.recording import read_recording, version_of, write_recording
from hiscli.io.types import CHANNELS, EXCITATIONS, Event, Recording, Run, Step
from hiscli.io.vehicle_format import (
    VehicleEvent,
    VehicleRecording,
    VehicleRun,
    VehicleStep,
    drive_pattern,
    station_positions,
)

__all__ = ["CHANNELS", "EXCITATIONS", "Event", "Recording", "Run", "Step", "VehicleEvent", "VehicleRecording",
           "VehicleRun", "VehicleStep", "drive_pattern", "read_recording", "station_positions", "version_of",
           "write_recording"]
