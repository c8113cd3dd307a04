"""Measured transmissibilities: one type (`FRFData`, the measurement's `hiscli.frf.FRF`, the type the model's
transmissibilities are too) and one loader (`load_frf`) for stepped-sine and broadband HDF5 recordings
(processed here: harmonic fits, or H1 with coherence) and transmissibility CSVs.

Theory 2 (`hiscli.fitting.forced`), the diagnosis and the CLI all read measured transmissibilities
through `load_frf` (or `frf_from_recording` for a recording already read)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hiscli.errors import InputError
from hiscli.frf import CHANNELS, FRF
from hiscli.units import hz_to_rad

if TYPE_CHECKING:
    from hiscli.analysis.broadband import BroadbandResult
    from hiscli.analysis.stepped_sine import SteppedSineResult
    from hiscli.io.csvdata import CSVTable
    from hiscli.io.types import Recording

FRF_KINDS = ("stepped-sine", "broadband")


@dataclass
class FRFData(FRF):
    """Measured transmissibilities of one setup, relative to the driven left wheel: the one type for them,
    whether from a stepped sine, a broadband recording or a CSV (`load_frf`), and an `FRF` like the model's
    (its channels complex where measured, else |T|).  `processed` is the processing result they came from
    (`SteppedSineResult`, `BroadbandResult`; None for a CSV)."""

    frequency_hz: np.ndarray
    magnitude: np.ndarray  # (n, 3): |T| of right wheel, bounce, roll (rad/m)
    arrangement: str
    mass_config: int
    mean_pressure_Pa: float
    sigma: np.ndarray | None = None  # (n, 3) standard deviation of each |T|, if known
    complex_values: np.ndarray | None = None  # (n, 3) complex T, if measured
    amplitude_m: float | None = None
    source: str = ""
    synthetic: bool = False  # from a virtual rig (the recording's or CSV's `synthetic` flag)
    weight: np.ndarray | None = None  # (n, 3) Eq. 8 weights (broadband: from the coherence); None = all 1
    processed: object | None = None  # the processing result it came from (None for a CSV)
    sprung_sensor_offset_m: float | None = None  # of the recording (None for a CSV)
    excluded: list[dict] = field(default_factory=list)  # steps left out: step, frequency_Hz, problem
    import_warnings: list[str] = field(default_factory=list)  # the recording's (`his import`'s warnings)
    pressure_names: tuple[str, ...] = ()  # pressure channels measured (`pressure_A`, `pressure_B`)
    pressure: np.ndarray | None = None  # (n, k) complex pressure transmissibilities, Pa/m
    pressure_sigma: np.ndarray | None = None  # (n, k) standard deviation of each |T_p|
    # the columns of magnitude, sigma and complex_values: the half-car's three, or a vehicle's outputs
    # (bounce, roll[, pitch], wheel_<station>: `analysis.vehicle_sine.vehicle_frf`, against the reference
    # displacement of each frequency's `drive_patterns`; `vehicle_setup` the recording's root, no samples)
    names: tuple[str, ...] = CHANNELS
    covariance: np.ndarray | None = None  # (n, k, k): of one frequency's |T| (a vehicle sweep's), if known
    drive_patterns: list[dict[str, float]] | None = None
    vehicle_setup: object | None = None  # an io.vehicle_format.VehicleRecording

    @property
    def omega(self) -> np.ndarray:
        return hz_to_rad(self.frequency_hz)

    def series(self) -> np.ndarray:
        """(n, 3) T: complex where measured, else |T|."""
        return self.complex_values if self.complex_values is not None else self.magnitude

    @property
    def wheel_right(self) -> np.ndarray:
        return self.series()[:, 0]

    @property
    def bounce(self) -> np.ndarray:
        return self.series()[:, 1]

    @property
    def roll(self) -> np.ndarray:
        return self.series()[:, 2]

    def pressure_of(self, name: str) -> np.ndarray | None:
        if name not in self.pressure_names:
            return None
        return self.pressure[:, self.pressure_names.index(name)]

    def pressure_weights(self, use_phase: bool = False) -> np.ndarray:
        """Eq. 8 weights (n, k) of the pressure terms, so that each pressure term's noise variance is the mean
        noise variance of the |T| terms (Pa/m and m/m have no other common scale): w_p = v̄/v_p, v the
        noise variance of a term, σ² (magnitudes) or 2σ²/|T|² (relative complex residuals, `use_phase`).
        Without σ of the |T|, v̄ = 1."""
        if not self.pressure_names:
            return np.zeros((self.frequency_hz.size, 0))
        if use_phase:
            v = 2.0 * self.pressure_sigma**2 / np.abs(self.pressure) ** 2
            ref = 2.0 * self.sigma**2 / self.magnitude**2 if self.sigma is not None else None
        else:
            v, ref = self.pressure_sigma**2, self.sigma**2 if self.sigma is not None else None
        return (float(np.mean(self.weights() * ref)) if ref is not None else 1.0) / v

    def output_weights(self, use_phase: bool = False) -> np.ndarray | None:
        """Eq. 8 weights of `outputs`' columns (n, 3 + k): `weight` (None: all 1), then the pressures'."""
        if not self.pressure_names:
            return self.weight
        return np.column_stack([self.weights(), self.pressure_weights(use_phase)])

    def outputs(self, tr: FRF | None = None, complex_values: bool = False) -> np.ndarray:
        """(n, 3 + k): T of right wheel, bounce, roll, then each measured pressure's T_p (Pa/m); of the
        measurement, or of another FRF `tr` (the model's) on the same axis.  Magnitudes, or complex."""
        if tr is None:
            T = self.complex_values if complex_values else self.magnitude
            out = T if self.pressure is None else np.column_stack([T, self.pressure])
            return out if complex_values else np.abs(out)
        return tr.responses(self.pressure_names, complex_values)

    def output_sigma(self) -> np.ndarray | None:
        """σ of each of `outputs`' magnitudes (n, 3 + k), or None."""
        if self.sigma is None or not self.pressure_names:
            return self.sigma
        return np.column_stack([self.sigma, self.pressure_sigma])

    def noise_epsilon(self, use_phase: bool = False) -> float | None:
        """E[ε] due to measurement noise alone: (1/n) Σ_i Σ_c w σ² (complex form: w·2σ²/|T|²), over every
        output (`outputs`, the pressures with their weights)."""
        if self.sigma is None:
            return None
        sig, mag = self.output_sigma(), self.outputs()
        w = self.output_weights(use_phase)
        w = np.ones_like(mag) if w is None else w
        terms = 2.0 * sig**2 / mag**2 if use_phase else sig**2
        return float(np.sum(w * terms) / self.frequency_hz.size)

    def weights(self) -> np.ndarray:
        """The Eq. 8 weights (n, 3): `weight`, or all 1."""
        return self.weight if self.weight is not None else np.ones_like(self.magnitude)

    def as_transmissibility(self) -> FRFData:
        """The data themselves: they are an `FRF` as the model's curves are (kept for older callers)."""
        return self

    def label(self) -> str:
        if self.vehicle_setup is not None:
            return f"{self.arrangement}, {self.vehicle_setup.label()}"
        return f"{self.arrangement}, {self.mean_pressure_Pa / 1e5:g} bar"

    @classmethod
    def from_stepped_sine(cls, rec: Recording, result: SteppedSineResult, fmax_hz: float = 20.0,
                          usable_only: bool = True) -> FRFData:
        """From a processed stepped-sine recording (`hiscli.analysis.stepped_sine`), 0 < f ≤ fmax."""
        keep = (result.frequency_hz <= fmax_hz + 1e-9) & (result.usable if usable_only else True)
        T = np.column_stack([result.wheel_right, result.bounce, result.roll])[keep]
        sig = np.column_stack([result.sigma_wheel_right, result.sigma_bounce, result.sigma_roll])[keep]
        amp = result.amplitude_m[keep]
        why = result.step_problems()
        pres = {}
        if result.pressure_names:
            pres = {"pressure_names": result.pressure_names, "pressure": result.pressure[keep],
                    "pressure_sigma": result.sigma_pressure[keep]}
        excluded = [{"step": result.step_names[i], "frequency_Hz": float(result.frequency_hz[i]),
                     "problem": why[i]} for i in range(len(why))
                    if why[i] and result.frequency_hz[i] <= fmax_hz + 1e-9]
        return cls(frequency_hz=result.frequency_hz[keep], magnitude=np.abs(T), arrangement=rec.arrangement,
                   mass_config=rec.mass_config, mean_pressure_Pa=rec.mean_pressure_Pa, sigma=sig,
                   complex_values=T, amplitude_m=float(np.median(amp)) if amp.size else None,
                   source=rec.source, synthetic=bool(rec.attrs.get("synthetic", False)),
                   excluded=excluded if usable_only else [], processed=result,
                   sprung_sensor_offset_m=float(rec.sprung_sensor_offset_m), **pres)

    @classmethod
    def from_broadband(cls, rec: Recording, result: BroadbandResult, fmax_hz: float = 20.0) -> FRFData:
        """From a processed broadband recording (`hiscli.analysis.broadband`, H1), 0 < f ≤ fmax, with the
        coherence-based σ and Eq. 8 weights (`eq8_weights`).  `amplitude_m`: the equivalent sine amplitude
        of the drive (√2·RMS for random, the peak for a chirp), for describing functions."""
        from hiscli.analysis.broadband import eq8_weights

        keep = result.frequency_hz <= fmax_hz + 1e-9
        T = np.column_stack([result.wheel_right, result.bounce, result.roll])[keep]
        sig = result.sigma()[keep]
        return cls(frequency_hz=result.frequency_hz[keep], magnitude=np.abs(T), arrangement=rec.arrangement,
                   mass_config=rec.mass_config, mean_pressure_Pa=rec.mean_pressure_Pa, sigma=sig,
                   complex_values=T, amplitude_m=result.amplitude_m, source=rec.source,
                   synthetic=bool(rec.attrs.get("synthetic", False)),
                   weight=eq8_weights(np.abs(T), sig, result.low_coherence[keep]), processed=result,
                   sprung_sensor_offset_m=float(rec.sprung_sensor_offset_m))

    @classmethod
    def from_table(cls, table: CSVTable, fmax_hz: float = 20.0) -> FRFData:
        """From a transmissibility CSV (`hiscli.io.csvdata.read_transmissibility_csv`)."""
        df = table.data[table.data.frequency_Hz <= fmax_hz + 1e-9]
        m = table.meta
        amp = m.get("amplitude_m")
        if amp is not None:
            try:
                amp = float(amp)
            except (TypeError, ValueError):
                amp = None
            if amp is None or not np.isfinite(amp) or amp <= 0:
                bad = m.get("amplitude_m")
                raise InputError(table.source, f"'# amplitude_m: {bad}' is not a positive length")
        stds = [f"{c}_std" for c in CHANNELS]
        sigma = df[stds].to_numpy(float) if all(c in df for c in stds) else None
        return cls(frequency_hz=df.frequency_Hz.to_numpy(float),
                   magnitude=df[list(CHANNELS)].to_numpy(float), arrangement=str(m["arrangement"]),
                   mass_config=int(m["mass_config"]), mean_pressure_Pa=float(m["mean_pressure_Pa"]),
                   sigma=sigma, amplitude_m=float(amp) if amp is not None else None, source=table.source,
                   synthetic=str(m.get("synthetic", "")).lower() == "true")


    def to_csv(self, path: str | Path) -> None:
        """The inverse of `from_table`: |T|, σ and the setup as a transmissibility CSV (`# key: value`)."""
        from hiscli.io.csvdata import write_transmissibility_csv

        meta = {"arrangement": self.arrangement, "mass_config": self.mass_config,
                "mean_pressure_Pa": self.mean_pressure_Pa, "source": Path(self.source).name,
                **({"amplitude_m": self.amplitude_m} if self.amplitude_m is not None else {}),
                "synthetic": self.synthetic}
        std = ({f"{c}_std": self.sigma[:, j] for j, c in enumerate(CHANNELS)} if self.sigma is not None
               else None)
        write_transmissibility_csv(path, self.frequency_hz, *self.magnitude.T, meta=meta, extra_columns=std)


def unique_labels(data, base=None) -> list[str]:
    """Each data set's label (`base(d)`, default `d.label()`), with its file name added where two share
    it (the path where the names repeat too), so that rows and curves tell files apart."""
    base = base or FRFData.label
    labels = [base(d) for d in data]
    names = [Path(d.source).name for d in data]
    out = []
    for lab, d, name in zip(labels, data, names, strict=True):
        if labels.count(lab) > 1:
            lab = f"{lab} ({name if names.count(name) == 1 else d.source})"
        out.append(lab)
    return out


def frf_from_recording(rec: Recording, where: str, fmax_hz: float = 20.0) -> FRFData:
    """A stepped-sine or broadband recording, processed (`process_stepped_sine`, `process_broadband`)."""
    from hiscli.io.vehicle_format import refuse_vehicle

    refuse_vehicle(rec, where)
    if rec.kind == "broadband":
        from hiscli.analysis.broadband import process_broadband

        data = FRFData.from_broadband(rec, process_broadband(rec, where), fmax_hz)
    elif rec.kind == "stepped-sine":
        from hiscli.analysis.stepped_sine import process_stepped_sine

        data = FRFData.from_stepped_sine(rec, process_stepped_sine(rec, where), fmax_hz)
    else:
        raise InputError(where, f"is a {rec.kind} recording; this command needs stepped-sine or broadband")
    data.import_warnings = rec.import_warnings
    return data


def load_frf(path: str | Path, fmax_hz: float = 20.0, min_frequencies: int = 3) -> FRFData:
    """The measured transmissibilities up to `fmax_hz` of a stepped-sine or broadband .h5 recording or of a
    transmissibility .csv; InputError(path) for any other file or fewer than `min_frequencies` of them."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in (".h5", ".hdf5"):
        from hiscli.io.recording import read_recording

        data = frf_from_recording(read_recording(path), str(path), fmax_hz)
    elif suffix == ".csv":
        from hiscli.io.csvdata import read_transmissibility_csv

        data = FRFData.from_table(read_transmissibility_csv(path), fmax_hz)
    else:
        raise InputError(str(path), "expected a stepped-sine or broadband .h5 recording or a "
                                    "transmissibility .csv")
    if data.frequency_hz.size < min_frequencies:
        raise InputError(str(path), f"only {data.frequency_hz.size} usable frequencies up to {fmax_hz:g} Hz")
    return data
