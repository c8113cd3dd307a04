r"""The one FRF type: transmissibilities relative to the driven left wheel over ω, of the model or measured.

As python-control's `FRD` serves a model's response and a measured one alike, an `FRF` is frequencies and
the responses at them, whichever made them:

- the model's (`hiscli.model.Transmissibility`): complex T of right wheel, bounce and roll, the circuits'
  junction pressures (Pa/m, computed when first asked for), the model's label and iteration info;
- a measurement's (`hiscli.analysis.frf.FRFData`): |T|, complex T where the phase was measured, σ, the
  Eq. 8 weights and the setup it was measured on.

Everything that reads an FRF (residual maps, Eq. 8, the figures, tables) reads it through this interface:
`omega` (rad/s), `frequency_hz`, the channels `wheel_right`, `bounce`, `roll` (complex, or |T| where only
magnitudes were measured), `pressure_A`, `pressure_B` (Pa/m or None), `magnitudes()`, `table()`, `plot()`.
It sits below the model and the analysis (both import it; it imports neither).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from collections.abc import Sequence

    import pandas as pd
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

CHANNELS = ("wheel_right", "bounce", "roll")  # the transmissibilities' outputs, against the driven left wheel
PRESSURES = ("pressure_A", "pressure_B")  # each circuit's junction pressure per unit left-wheel displacement


class FRF:
    """Transmissibilities over ω (see the module docstring).  A subclass holds `omega` (rad/s) and
    `frequency_hz`, the channels `wheel_right`, `bounce`, `roll` (n,), and gives `pressure_of(name)` where
    it has pressures; everything else is written here once."""

    CHANNELS = CHANNELS
    PRESSURES = PRESSURES

    omega: np.ndarray
    frequency_hz: np.ndarray
    wheel_right: np.ndarray
    bounce: np.ndarray
    roll: np.ndarray

    def pressure_of(self, name: str) -> np.ndarray | None:
        """The pressure transmissibility `name` of `PRESSURES` (Pa/m, complex), or None."""
        return None

    @property
    def pressure_A(self) -> np.ndarray | None:
        """Circuit A's junction pressure per unit left-wheel displacement (Pa/m, complex), or None."""
        return self.pressure_of("pressure_A")

    @property
    def pressure_B(self) -> np.ndarray | None:
        return self.pressure_of("pressure_B")

    def series(self) -> np.ndarray:
        """(n, 3) T of right wheel, bounce, roll (complex; |T| where only magnitudes are known)."""
        return np.column_stack([self.wheel_right, self.bounce, self.roll])

    def magnitudes(self) -> np.ndarray:
        """(n, 3) |T| for right wheel, bounce, roll."""
        return np.abs(self.series())

    def responses(self, pressures: Sequence[str] = (), complex_values: bool = False) -> np.ndarray:
        """(n, 3 + k): T of right wheel, bounce, roll, then each of `pressures`; magnitudes, or complex."""
        T = self.series()
        if pressures:
            T = np.column_stack([T, *(self.pressure_of(p) for p in pressures)])
        return T if complex_values else np.abs(T)

    def table(self) -> pd.DataFrame:
        """A DataFrame with the contract's columns (magnitudes) plus phases in degrees."""
        import pandas as pd

        T = self.series()
        df = pd.DataFrame({"frequency_Hz": self.frequency_hz})
        for j, ch in enumerate(self.CHANNELS):
            df[ch] = np.abs(T[:, j])
        for j, ch in enumerate(self.CHANNELS):
            df[f"{ch}_phase_deg"] = np.degrees(np.angle(T[:, j]))
        return df

    def plot(self, axes: Sequence[Axes] | np.ndarray | None = None, **kw: Any) -> Figure:
        from hiscli.results import plot

        return plot(self, axes=axes, **kw)
