"""`his predict`'s result: the model's modes (ω_n, ζ) per setup pressure, as summary.json holds them."""

from __future__ import annotations

from typing import Literal

import pandas as pd

from hiscli.results import Record, Result


class ModeSummary(Record):
    """One mode of the model: s = −ζω_n ± jω_n√(1−ζ²)."""

    name: str = "?"
    omega_n_rad_s: float | None = None
    frequency_Hz: float | None = None
    zeta: float | None = None

    @classmethod
    def from_mode(cls, m) -> ModeSummary:
        """From a `hiscli.model.modes.Mode`."""
        return cls(name=m.name, omega_n_rad_s=m.omega_n, frequency_Hz=m.frequency_hz, zeta=m.zeta,
                   s_real=float(m.s.real), s_imag=float(m.s.imag))


class PredictSetup(Record):
    """The setup of a prediction: mass config, arrangement, the mean pressures (gauge, Pa)."""

    mass_config: int | str | None = None
    arrangement: str | None = None
    mean_pressures_Pa: list[float] = []


class PressureModes(Record):
    """The modes at one mean pressure (and the CSV of its transmissibilities)."""

    mean_pressure_Pa: float | None = None
    modes: list[ModeSummary] = []
    transmissibility_csv: str | None = None


class ComparedConfig(Record):
    """`his predict A.yaml B.yaml`: one config's setup and modes."""

    file: str | None = None
    label: str | None = None
    mass_config: int | str | None = None
    arrangement: str | None = None
    mean_pressures_Pa: list[float] = []
    setups: list[PressureModes] = []


class StiffnessRow(Record):
    """One body mode's quasi-static stiffness, conventional and with the HIS."""

    mode: str = "?"
    unit: str | None = None
    conventional: float | None = None
    with_his: float | None = None
    ratio: float | None = None


class VehicleSummary(Record):
    """`his predict` on a vehicle topology config: one car's modes with the HIS and without, its
    quasi-static modal stiffness table and static tyre loads."""

    file: str | None = None
    label: str | None = None
    name: str | None = None
    dof: list[str] = []
    modes: list[ModeSummary] = []
    modes_conventional: list[ModeSummary] = []
    modal_stiffness: list[StiffnessRow] = []
    static_tyre_load_N: dict[str, float] = {}
    config_si: dict | None = None


class PredictResult(Result):
    command: Literal["predict"] = "predict"
    kind: str | None = None  # "vehicle" for a vehicle topology config (then `vehicles` holds the cars)
    vehicles: list[VehicleSummary] = []
    setup: PredictSetup = PredictSetup()
    modes: list[ModeSummary] = []  # the first pressure's (the contract's `modes`)
    measured_modes: list[dict] | None = None
    setups: list[PressureModes] = []
    uncertainty: list[dict] | None = None
    configs: list[ComparedConfig] | None = None  # several configs compared

    def by_pressure(self) -> list[tuple[float | None, list[ModeSummary]]]:
        """(pressure, modes) per setup pressure; the top-level modes where no setup lists any."""
        out = [(st.mean_pressure_Pa, st.modes) for st in self.setups if st.modes]
        ps = self.setup.mean_pressures_Pa
        return out or [(ps[0] if ps else None, self.modes)]

    def table(self) -> pd.DataFrame:
        """One row per (pressure, mode): ω_n (rad/s), f (Hz), ζ."""
        return pd.DataFrame([{"mean_pressure_bar": None if p is None else p / 1e5, "mode": m.name,
                              "omega_n_rad_s": m.omega_n_rad_s, "frequency_Hz": m.frequency_Hz,
                              "zeta": m.zeta} for p, ms in self.by_pressure() for m in ms],
                            columns=["mean_pressure_bar", "mode", "omega_n_rad_s", "frequency_Hz", "zeta"])


class RideRow(Record):
    """One RMS metric of `his ride`, with the HIS and on the conventional car."""

    metric: str = "?"
    unit: str | None = None
    weighting: str | None = None
    rms_his: float | None = None
    rms_conventional: float | None = None
    change_pct: float | None = None


class RoadSummary(Record):
    label: str | None = None


class RideResult(Result):
    """`his ride`: the RMS values with the HIS and without on one road at one speed."""

    command: Literal["ride"] = "ride"
    road: RoadSummary | None = None
    speed_m_s: float | None = None
    band_Hz: list[float] = []
    weightings: dict[str, str] = {}
    stations: list[str] = []
    static_tyre_load_N: list[float] = []
    rms: list[RideRow] = []

    def table(self) -> pd.DataFrame:
        return pd.DataFrame([r.dump() for r in self.rms])
