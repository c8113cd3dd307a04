"""In-memory rig recordings (specs/recording-format.md), independent of how they are stored.

Accelerations are m/s², up positive, one column per channel.  Channel names: `sprung_left`
(at +offset), `sprung_right` (at −offset), `wheel_left`, `wheel_right`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

CHANNELS = ("sprung_left", "sprung_right", "wheel_left", "wheel_right")


@dataclass
class Event:
    """One free-decay impulse: pre-trigger samples, the impulse and the decay back to rest."""

    acceleration: np.ndarray  # (n_samples, n_channels)
    impulse_side: str  # "left" | "right"
    impulse_time_s: float | None = None
    name: str = ""


@dataclass
class Step:
    """One stepped-sine step, recorded in steady state at one excitation frequency."""

    acceleration: np.ndarray  # (n_samples, n_channels)
    frequency_hz: float
    amplitude_m: float
    name: str = ""


@dataclass
class Recording:
    """A whole recording: root attributes plus its events (free decay) or steps (stepped sine)."""

    kind: str  # "free-decay" | "stepped-sine"
    arrangement: str  # "anti-oppositional" | "anti-synchronous" | "none"
    dampers_installed: bool
    mass_config: int
    mean_pressure_Pa: float
    sample_rate_Hz: float
    channels: list[str]
    sprung_sensor_offset_m: float
    events: list[Event] = field(default_factory=list)
    steps: list[Step] = field(default_factory=list)
    attrs: dict = field(default_factory=dict)  # optional and unknown root attributes, kept as read
    source: str = ""  # the file it was read from, for messages

    def channel(self, data: np.ndarray, name: str) -> np.ndarray:
        """The column of `data` (an event's or step's acceleration) for channel `name`."""
        return data[:, self.channels.index(name)]

    def has(self, name: str) -> bool:
        return name in self.channels

    def bounce_roll(self, data: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bounce acceleration (sl + sr)/2 and roll angular acceleration (sl − sr)/(2·offset)."""
        sl = self.channel(data, "sprung_left")
        sr = self.channel(data, "sprung_right")
        return (sl + sr) / 2.0, (sl - sr) / (2.0 * self.sprung_sensor_offset_m)
