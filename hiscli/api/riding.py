"""`ride`: ride comfort, tyre-load fluctuation and suspension travel on an ISO 8608 road, with the HIS and
without."""

from __future__ import annotations

from pathlib import Path

from hiscli.errors import InputError
from hiscli.model.results import RideResult
from hiscli.model.road import CLASSES, Road
from hiscli.output.provenance import provenance
from hiscli.output.tables import write_table
from hiscli.units import parse_quantity

MAX_SPEED = 150.0  # m/s: beyond any road vehicle


def ride(config, *, speed: str, road_class: str | None = None, gd: str | None = None, waviness: float = 2.0,
         coherence: str = "independent", points: int = 2001, overrides=()) -> RideResult:
    """RMS body accelerations (ISO 2631-1 weighted and not), tyre load and travel of a vehicle (a vehicle
    topology config file) on an ISO 8608 road (`road_class` A-H or `gd`, G_d(n₀) as a unit string) at
    `speed` (a unit string), with its HIS and without (`his ride`).  The result's `.work` holds the
    comparison, its table and the road; `.write(folder)` writes what the CLI writes."""
    from types import SimpleNamespace

    from hiscli.config.topology import (
        is_vehicle_config,
        load_vehicle_config,
        refuse_effects,
        vehicle_config_to_si_dict,
    )
    from hiscli.model.ride import compare, undamped_frequencies
    from hiscli.model.vehicle import vehicle_from_config

    config = Path(config)
    road = _road(road_class, gd, waviness, coherence)
    v = _speed(speed)
    if config.is_file() and not is_vehicle_config(config):
        raise InputError(str(config), "is not a vehicle config (no top-level `stations:`); the half-car rig "
                                      "in that form is configs/vehicles/uts-halfcar-topology.yaml")
    cfg = load_vehicle_config(config, overrides)
    refuse_effects(cfg, str(config), "his ride")
    vehicle = vehicle_from_config(cfg)
    if not vehicle.with_his:
        raise InputError(str(config), "has no HIS circuits: nothing to compare with the conventional car")
    undamped = undamped_frequencies(vehicle.conventional())
    if undamped:
        raise InputError(str(config), "without its HIS the car has undamped modes at "
                         f"{', '.join(f'{f:.3g}' for f in undamped)} Hz (spring and tyre damping 0): "
                         "its ride response is unbounded; give the stations' spring.damping")
    res = compare(vehicle, road, v, points)
    table = res.table()
    result = RideResult(road=road.as_dict(), speed_m_s=v, band_Hz=list(road.temporal_band(v)),
                        weightings={"bounce": "W_k", "roll": "W_e", "pitch": "W_e"},
                        stations=list(vehicle.stations), static_tyre_load_N=vehicle.static_tyre_load.tolist(),
                        rms=table.to_dict(orient="records"),
                        provenance=provenance(config, [], vehicle_config_to_si_dict(cfg)))
    result._work = SimpleNamespace(comparison=res, table=table, road=road, speed=v)

    def files(tmp: Path, out: Path, figures: bool) -> None:
        caption = f"RMS on {road.label or 'a road'} (G_d(n₀) = {road.gd_n0:.4g} m³, w = {road.waviness:g}) " \
                  f"at {v:g} m/s, {coherence} tracks: with the HIS and without"
        write_table(table, tmp / "ride", formats=("csv", "md"), caption=caption)
        res.his.psd_table().to_csv(tmp / "psd_his.csv", index=False)
        res.conventional.psd_table().to_csv(tmp / "psd_conventional.csv", index=False)
        if figures:
            _save_figure(res, tmp / "psd", f"{config.stem}: {road.label or 'road'}, {v:g} m/s")

    result._files = files
    return result


def _road(road_class: str | None, gd: str | None, waviness: float, coherence: str) -> Road:
    if (road_class is None) == (gd is None):
        raise InputError("--road/--gd", "give one of --road (a class A-H) or --gd (G_d(n₀))")
    if not 1.0 <= waviness <= 4.0:
        raise InputError("--waviness", f"{waviness:g} is outside 1..4 (ISO 8608's default is 2)")
    if road_class is not None:
        key = road_class.strip().upper()
        if key not in CLASSES:
            raise InputError("--road", f"unknown ISO 8608 class {road_class!r} (A to H)")
        return Road.iso_class(key, waviness=waviness, coherence=coherence)
    try:
        value = parse_quantity(gd, "volume")
    except ValueError as exc:
        raise InputError("--gd", str(exc)) from None
    if not 0 < value < 1.0:
        raise InputError("--gd", f"G_d(n₀) = {value:g} m³ must be positive (class A is 16e-6 m³)")
    return Road(value, waviness=waviness, coherence=coherence, label=f"G_d(n₀) = {value:.4g} m³")


def _speed(speed: str) -> float:
    try:
        v = parse_quantity(speed, "velocity")
    except ValueError as exc:
        raise InputError("--speed", str(exc)) from None
    if not 0 < v <= MAX_SPEED:
        raise InputError("--speed", f"{v:g} m/s must be positive and at most {MAX_SPEED:g} m/s")
    return v


def _save_figure(result, stem: Path, title: str) -> None:
    """Weighted accelerations, tyre loads and travels: HIS solid, conventional dashed, on the same axes."""
    import matplotlib

    from hiscli.output.style import STYLE, save, subplots

    with matplotlib.rc_context(STYLE):
        _draw(result, stem, title, save, subplots)


def _draw(result, stem: Path, title: str, save, subplots) -> None:

    groups = [("Body acceleration, ISO 2631-1 weighted", "PSD ((m/s², rad/s²)²/Hz)", "_acc"),
              ("Dynamic tyre load / static load", "PSD (1/Hz)", "tyre_load_"),
              ("Suspension travel", "PSD (m²/Hz)", "travel_")]
    fig, axes = subplots(3, 1, figsize=(6.5, 8.0), sharex=True, constrained_layout=True)
    for ax, (name, ylabel, key) in zip(axes, groups, strict=True):
        names = [o.name for o in result.his.outputs if key in o.name]
        for c, out in enumerate(names):
            j = [o.name for o in result.his.outputs].index(out)
            for res, ls in ((result.his, "-"), (result.conventional, "--")):
                ax.loglog(res.f_hz, res.psd_weighted[:, j], ls=ls, color=f"C{c % 10}",
                          label=f"{out} ({res.label})")
        top = max(line.get_ydata().max() for line in ax.get_lines())
        ax.set_ylim(top * 1e-6, top * 3)  # six decades: the wheelbase-filter notches go deeper
        ax.set_title(name, loc="left", fontsize=9)
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=6, ncol=2)
    axes[-1].set_xlabel("Frequency (Hz)")
    fig.suptitle(title, fontsize=10)
    save(fig, stem)
