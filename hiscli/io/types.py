"""In-memory rig recordings (specs/recording-format.md, versions 1 and 2), independent of storage.

Accelerations are m/s², up positive, one column per channel.  Accelerometer channel names: `sprung_left`
(at +offset), `sprung_right` (at −offset), `wheel_left`, `wheel_right`.  Version 2 adds extra channels
(`drive` in m, `pressure_A`, `pressure_B`, … gauge Pa, `force_left`, `force_right` in N, others kept and
ignored) in the same array, with their units in `Recording.channel_units`, and broadband `runs`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

SPRUNG = ("sprung_left", "sprung_right")  # the body's accelerometers, at ±offset
WHEELS = ("wheel_left", "wheel_right")  # the unsprung masses' accelerometers
CHANNELS = (*SPRUNG, *WHEELS)  # the four accelerometers, in the recordings' order
MIN_DECAY_S = 0.5  # a free decay shorter than this (after its impulse) is too short to analyse
ACCEL_UNIT = "m/s^2"
EXCITATIONS = ("random", "chirp")


def known_dimension(name: str) -> str | None:
    """The physical dimension a channel name implies (hiscli.units.DIMENSIONS key or "acceleration"),
    or None for a name the format does not know (kept and ignored)."""
    if name in CHANNELS:
        return "acceleration"
    if name == "drive":
        return "length"
    if name.startswith("pressure_") and len(name) > len("pressure_"):
        return "pressure"
    if name in ("force_left", "force_right"):
        return "force"
    return None


SI_UNIT = {"acceleration": ACCEL_UNIT, "length": "m", "pressure": "Pa", "force": "N"}


def default_unit(name: str) -> str:
    """The SI unit of a known channel name; "" (no unit known) for any other name."""
    dim = known_dimension(name)
    return SI_UNIT[dim] if dim is not None else ""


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
class Run:
    """One broadband run (format version 2): a continuous random or chirp drive of the left wheel.

    `acceleration` holds every channel, the `drive` displacement included (despite the dataset's name);
    `band_hz` is the excited band (low, high); `amplitude_m` the RMS (random) or peak (chirp) drive."""

    acceleration: np.ndarray  # (n_samples, n_channels)
    excitation: str  # "random" | "chirp"
    band_hz: tuple[float, float]
    amplitude_m: float
    name: str = ""


class Channels:
    """What a recording of any version answers about its members and channels (its `kind`, `events`,
    `steps`, `runs`, `channels`, `channel_units`; `unit_of(name)` the unit of a channel the file gives
    none for)."""

    @property
    def members(self) -> list:
        """The events, steps or runs, whichever this kind holds."""
        return {"free-decay": self.events, "stepped-sine": self.steps}.get(self.kind, self.runs)

    def channel(self, data: np.ndarray, name: str) -> np.ndarray:
        """The column of `data` (an event's, step's or run's array) for channel `name`."""
        return data[:, self.channels.index(name)]

    def has(self, name: str) -> bool:
        return name in self.channels

    def unit(self, name: str) -> str:
        """The unit string of channel `name` (`unit_of` where the file gives no units)."""
        if self.channel_units is None:
            return self.unit_of(name)
        return self.channel_units[self.channels.index(name)]


@dataclass
class Recording(Channels):
    """A whole recording: root attributes plus its events (free decay), steps (stepped sine) or runs
    (broadband).

    `channel_units` (one pint string per channel) is None for a version-1 recording (every accelerometer
    in m/s²); None with extra channels means each in the SI unit of its name (`default_unit`).
    `read_recording` converts the known channels to SI and sets their units to the SI strings (m/s², m,
    Pa, N); channels of unknown names keep their values and units as stored."""

    kind: str  # "free-decay" | "stepped-sine" | "broadband"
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
    runs: list[Run] = field(default_factory=list)
    channel_units: list[str] | None = None

    unit_of = staticmethod(default_unit)  # a channel's unit when the file gives none

    @property
    def import_warnings(self) -> list[str]:
        """The warnings of the `his import` that made it (root attribute `import_warnings`; [] if none)."""
        return list(self.attrs.get("import_warnings") or [])

    @property
    def extra_channels(self) -> list[str]:
        """Channels beyond the four accelerometers, in file order."""
        return [c for c in self.channels if c not in CHANNELS]

    def bounce_roll(self, data: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bounce acceleration (sl + sr)/2 and roll angular acceleration (sl − sr)/(2·offset)."""
        sl = self.channel(data, "sprung_left")
        sr = self.channel(data, "sprung_right")
        return (sl + sr) / 2.0, (sl - sr) / (2.0 * self.sprung_sensor_offset_m)
