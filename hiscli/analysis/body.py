r"""Body kinematics: bounce, roll and pitch of the rigid body from its vertical motion at the stations.

The body point above station i (x_i forward, y_i left of the c.g.) moves by (`hiscli.model.vehicle`)

    z_b,i = z + y_i φ − x_i θ,      i.e. z_b = A q,  A = [1, y_i, −x_i] (k × 3),  q = [z, φ, θ],

φ > 0 lifting the left side, θ > 0 lowering the front.  From k ≥ 3 stations not on one line, q is the
least-squares solution q = A⁺ z_b (exact for k = 3); without pitch (a roll-plane vehicle, or stations all
at one x) A = [1, y_i] and k ≥ 2 stations at two y.  The map is linear, so it applies alike to
displacements, accelerations (then q holds z̈, φ̈, θ̈) or complex amplitudes, over any leading axes.
`residual` is z_b − A q: zero for a rigid body seen by exact sensors, the body's flexure and the sensors'
noise otherwise.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from hiscli.errors import InputError


@dataclass
class BodyMotion:
    """bounce z (m, or its derivative), roll φ and pitch θ (rad; None without pitch), each shaped like the
    input without its station axis; `residual` shaped like the input."""

    bounce: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray | None
    residual: np.ndarray
    stations: tuple[str, ...]

    def outputs(self) -> dict[str, np.ndarray]:
        """{"bounce", "roll"[, "pitch"]}: the body's coordinates by name."""
        out = {"bounce": self.bounce, "roll": self.roll}
        return out if self.pitch is None else out | {"pitch": self.pitch}


def rigid_body_matrix(stations: Sequence[str], positions: Mapping[str, tuple[float, float]],
                      pitch: bool) -> np.ndarray:
    """A (k, 2 or 3): rows [1, y_i(, −x_i)] of the stations, positions (x, y) relative to the c.g."""
    xy = np.array([positions[s] for s in stations], dtype=float).reshape(-1, 2)
    cols = [np.ones(len(stations)), xy[:, 1]] + ([-xy[:, 0]] if pitch else [])
    return np.column_stack(cols)


def resolves_pitch(stations: Sequence[str], positions: Mapping[str, tuple[float, float]]) -> bool:
    """True if the stations' body points determine pitch as well as bounce and roll (rank 3)."""
    if len(stations) < 3:
        return False
    return bool(np.linalg.matrix_rank(rigid_body_matrix(stations, positions, True)) == 3)


def body_motion(values: np.ndarray, stations: Sequence[str], positions: Mapping[str, tuple[float, float]],
                *, pitch: bool | None = None, where: str = "body channels") -> BodyMotion:
    """Bounce, roll (and pitch) from `values` (..., k), the body's vertical motion at `stations` (last
    axis), by least squares (module docstring).  `pitch` None: pitch where the stations resolve it
    (`resolves_pitch`).  InputError (naming `where`) when the stations cannot give what is asked."""
    stations = tuple(stations)
    missing = [s for s in stations if s not in positions]
    if missing:
        raise InputError(where, f"station {missing[0]} has no position (known: {', '.join(positions)})")
    v = np.asarray(values)
    if v.shape[-1:] != (len(stations),):
        raise ValueError(f"values' last axis ({v.shape}) must hold the {len(stations)} stations")
    if pitch is None:
        pitch = resolves_pitch(stations, positions)
    A = rigid_body_matrix(stations, positions, pitch)
    if np.linalg.matrix_rank(A) < A.shape[1]:
        what = "bounce, roll and pitch" if pitch else "bounce and roll"
        need = ("three stations not on one line" if pitch else "two stations at different y (left and right)")
        raise InputError(where, f"the body channels at {', '.join(stations) or 'no station'} cannot separate "
                                f"{what}: that needs {need}")
    L = np.linalg.pinv(A)  # (p, k): q = L z_b
    q = v @ L.T
    resid = v - q @ A.T
    return BodyMotion(bounce=q[..., 0], roll=q[..., 1], pitch=q[..., 2] if pitch else None, residual=resid,
                      stations=stations)


def recording_body_motion(rec, data: np.ndarray, positions: Mapping[str, tuple[float, float]],
                          *, pitch: bool | None = None, where: str = "") -> BodyMotion:
    """`body_motion` of the `body_<station>` channels of a `VehicleRecording` member's `data` (n, channels):
    accelerations in, z̈, φ̈, θ̈ out."""
    stations = rec.stations_with("body")
    return body_motion(rec.columns(data, "body", stations), stations, positions, pitch=pitch,
                       where=where or rec.source or "body channels")
