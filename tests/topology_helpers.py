"""The half-car rig's setups as topology configs (`configs/vehicles/uts-halfcar-topology.yaml`), for the
tests that compare `HalfCar` with `Vehicle`."""

from __future__ import annotations

from pathlib import Path

HALF = Path(__file__).resolve().parents[1] / "configs" / "vehicles" / "uts-halfcar-topology.yaml"
CHAMBERS = {  # each arrangement's circuit -> (left chamber, right chamber)
    "anti-oppositional": {"A": ("left.annulus", "right.bore"), "B": ("left.bore", "right.annulus")},
    "anti-synchronous": {"A": ("left.annulus", "right.annulus"), "B": ("left.bore", "right.bore")}}


def halfcar_topology(rig, mc: int = 4, arrangement: str = "anti-oppositional", p: float = 20e5):
    """The topology config of one rig setup (mass config `mc`, `arrangement`, mean pressure `p` Pa): the
    rig's branches on the arrangement's chambers, as a `Vehicle`."""
    from hiscli.config.load import read_yaml
    from hiscli.config.topology import validate_vehicle
    from hiscli.model.vehicle import vehicle_from_config

    data = read_yaml(HALF)  # a fresh mapping each call (libyaml's loader: ~1 ms, pure Python's ~25)
    data["body"]["mass"] = rig.mass_configs[mc].sprung_mass
    data["body"]["roll_inertia"] = rig.mass_configs[mc].roll_inertia
    for name, (left, right) in CHAMBERS[arrangement].items():
        c = data["circuits"][name]
        c["mean_pressure"] = p
        c["branches"][0]["chamber"], c["branches"][1]["chamber"] = left, right
    return vehicle_from_config(validate_vehicle(data, "test"))
