"""Input/output: rig recordings (HDF5, specs/recording-format.md) and processed-data CSVs.

The Python API for writing a recording from your own script::

    from hiscli.io import Recording, Step, write_recording
    write_recording(Recording(kind="stepped-sine", ..., steps=[Step(acc, 2.0, 2.6e-3)]), "rec.h5")

See docs/recording-format.md.
"""

from hiscli.io.recording import read_recording, version_of, write_recording
from hiscli.io.types import CHANNELS, EXCITATIONS, Event, Recording, Run, Step

__all__ = ["CHANNELS", "EXCITATIONS", "Event", "Recording", "Run", "Step", "read_recording", "version_of",
           "write_recording"]
