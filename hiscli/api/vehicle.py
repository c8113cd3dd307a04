"""`predict` on vehicle topology configs: modes and quasi-static modal stiffness, with and without the HIS,
and the body's responses to road bounce, roll and pitch (called by `hiscli.api.predict`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from hiscli.config.topology import load_vehicle_config, refuse_effects, vehicle_config_to_si_dict
from hiscli.errors import InputError
from hiscli.model.results import ComparedConfig, ModeSummary, PredictResult, VehicleSummary
from hiscli.model.vehicle import Vehicle, vehicle_from_config
from hiscli.model.vehicle_modes import ModalStiffness, VehicleModes, modal_stiffness
from hiscli.output.provenance import provenance
from hiscli.output.tables import write_table
from hiscli.units import hz_to_rad

HALF_CAR_ONLY = ("--mass-config", "--arrangement", "--pressure", "--measured-modes", "--uncertainty")


@dataclass
class VehiclePrediction:
    label: str
    source: str
    vehicle: Vehicle
    modes: VehicleModes
    modes_conventional: VehicleModes
    stiffness: ModalStiffness

    def modes_table(self) -> pd.DataFrame:
        """Long form: one row per (HIS or conventional, mode)."""
        parts = []
        for his, m in (("with HIS", self.modes), ("conventional", self.modes_conventional)):
            t = m.table()
            t.insert(0, "suspension", his)
            t.insert(0, "config", self.label)
            parts.append(t)
        return pd.concat(parts, ignore_index=True)


def predict_vehicle(cfg, label: str, source: str) -> VehiclePrediction:
    v = vehicle_from_config(cfg)
    return VehiclePrediction(label, source, v, v.modes(), v.conventional().modes(), modal_stiffness(v))


ORDER = ("bounce", "roll", "pitch", "warp", "wheel_hop_bounce", "wheel_hop_roll", "wheel_hop_pitch",
         "wheel_hop_in_phase", "wheel_hop_out_of_phase")


def side_by_side(preds: list[VehiclePrediction]) -> pd.DataFrame:
    """Mode frequency (Hz) and ζ per config, with the HIS and conventional, one row per mode name."""
    out = None
    for pr in preds:
        for tag, m in (("HIS", pr.modes), ("conv.", pr.modes_conventional)):
            t = m.table()[["mode", "frequency_Hz", "zeta"]].rename(
                columns={"frequency_Hz": f"{pr.label} {tag} f_Hz", "zeta": f"{pr.label} {tag} zeta"})
            t = t.drop_duplicates("mode")
            out = t if out is None else out.merge(t, on="mode", how="outer", sort=False)
    rank = {n: i for i, n in enumerate(ORDER)}
    return out.sort_values("mode", key=lambda c: c.map(lambda n: rank.get(n, len(rank))),
                           kind="stable").reset_index(drop=True)


def compact(wide: pd.DataFrame) -> pd.DataFrame:
    """The side-by-side table with one text cell `f Hz (ζ)` per config and suspension, for printing."""
    out = pd.DataFrame({"mode": wide["mode"]})
    for col in wide.columns:
        if col.endswith(" f_Hz"):
            head = col[: -len(" f_Hz")]
            z = wide[f"{head} zeta"]
            out[head] = [("" if np.isnan(f) else f"{f:.2f} ({max(zz, 0.0):.2f})")
                         for f, zz in zip(wide[col], z, strict=True)]
    return out


def stiffness_side_by_side(preds: list[VehiclePrediction]) -> pd.DataFrame:
    parts = []
    for pr in preds:
        t = pr.stiffness.table()
        t.insert(0, "config", pr.label)
        parts.append(t)
    return pd.concat(parts, ignore_index=True)


def body_responses(v: Vehicle, omega: np.ndarray) -> dict[str, np.ndarray]:
    """Complex body responses to road bounce u (z/u), road roll angle α (φ/α, u_i = y_i α) and road pitch
    angle β (θ/β, u_i = −x_i β), over ω."""
    H = v.frf(omega)
    out = {"bounce": H[:, 0, :] @ np.ones(len(v.stations)), "roll": H[:, 1, :] @ v.y}
    if v.has_pitch:
        out["pitch"] = H[:, 2, :] @ (-v.x)
    return out


def frf_table(preds: list[VehiclePrediction], f_hz: np.ndarray) -> pd.DataFrame:
    df = pd.DataFrame({"frequency_Hz": f_hz})
    for pr in preds:
        for tag, car in (("his", pr.vehicle), ("conventional", pr.vehicle.conventional())):
            for k, h in body_responses(car, hz_to_rad(f_hz)).items():
                df[f"{pr.label}: {k} ({tag})"] = np.abs(h)
    return df


def plot_body_frf(preds: list[VehiclePrediction], f_hz: np.ndarray):
    import matplotlib

    from hiscli.output.style import STYLE, subplots

    with matplotlib.rc_context(STYLE):
        return _plot_body_frf(preds, f_hz, subplots)


def _plot_body_frf(preds: list[VehiclePrediction], f_hz: np.ndarray, subplots):

    panels = ("bounce", "roll", "pitch")
    units = {"bounce": "|z / u|  (–)", "roll": "|φ / α|  (–)", "pitch": "|θ / β|  (–)"}
    fig, axes = subplots(3, 1, figsize=(6.0, 7.5), sharex=True, constrained_layout=True)
    for i, pr in enumerate(preds):
        for tag, car, ls in (("HIS", pr.vehicle, "-"), ("conventional", pr.vehicle.conventional(), "--")):
            resp = body_responses(car, hz_to_rad(f_hz))
            for ax, k in zip(axes, panels, strict=True):
                if k in resp:
                    ax.plot(f_hz, np.abs(resp[k]), ls=ls, color=f"C{i}", label=f"{pr.label} ({tag})")
    for ax, k in zip(axes, panels, strict=True):
        ax.set_title(f"Body {k} per road {k}", loc="left", fontsize=9)
        ax.set_ylabel(units[k])
    axes[-1].set_xlabel("Frequency (Hz)")
    axes[0].legend(loc="upper right")
    return fig


def check_vehicle_options(given: dict) -> None:
    """The half-car rig's options (`given`: option -> whether it was given) have no meaning for a vehicle."""
    for opt in HALF_CAR_ONLY:
        if given.get(opt):
            raise InputError(opt, "applies to half-car rig configs, not to vehicle topology configs")


def predict_vehicles(configs, overrides=(), fmax: float = 20.0, points: int = 801) -> PredictResult:
    """The modes and modal stiffness of vehicle configs (files), side by side; the result's `.work` holds
    the predictions and tables, its `.write(folder)` the folder `his predict` writes for them."""
    from types import SimpleNamespace

    from hiscli.api.prediction import config_labels

    labels = config_labels(configs)
    cfgs = [load_vehicle_config(c, overrides) for c in configs]
    for cfg, c in zip(cfgs, configs, strict=True):
        refuse_effects(cfg, str(c), "his predict")
    preds = [predict_vehicle(cfg, lab, str(c)) for cfg, lab, c in zip(cfgs, labels, configs, strict=True)]
    f_hz = np.linspace(0.0, fmax, points)[1:]
    modes_long = pd.concat([p.modes_table() for p in preds], ignore_index=True)
    wide = side_by_side(preds)
    stiff = stiffness_side_by_side(preds)
    result = PredictResult(
        kind="vehicle", modes=[ModeSummary(**m.as_dict()) for m in preds[0].modes.modes],
        configs=[ComparedConfig(file=p.source, label=p.label) for p in preds] if len(preds) > 1 else None,
        vehicles=[VehicleSummary(
            file=p.source, label=p.label, name=p.vehicle.name, dof=list(p.vehicle.dof),
            modes=[ModeSummary(**m.as_dict()) for m in p.modes.modes],
            modes_conventional=[ModeSummary(**m.as_dict()) for m in p.modes_conventional.modes],
            modal_stiffness=p.stiffness.table().to_dict(orient="records"),
            static_tyre_load_N=dict(zip(p.vehicle.stations, p.vehicle.static_tyre_load.tolist(),
                                        strict=True)),
            config_si=vehicle_config_to_si_dict(cfg)) for p, cfg in zip(preds, cfgs, strict=True)],
        provenance=provenance(configs[0], list(configs[1:]), vehicle_config_to_si_dict(cfgs[0])),
    )
    result._work = SimpleNamespace(predictions=preds, labels=labels, modes=modes_long, side_by_side=wide,
                                   compact=compact(wide), stiffness=stiff)

    def files(tmp: Path, out: Path, figures: bool) -> None:
        from hiscli.output.style import save

        write_table(modes_long, tmp / "modes", caption="Modes with the HIS and conventional")
        write_table(wide, tmp / "modes_side_by_side", caption="Mode frequencies (Hz) and damping ratios")
        write_table(stiff, tmp / "modal_stiffness", caption="Quasi-static modal stiffness")
        frf_table(preds, f_hz).to_csv(tmp / "body_frf.csv", index=False)
        if figures:
            save(plot_body_frf(preds, f_hz), tmp / "body_frf")

    result._files = files
    return result
