"""Frequency-domain model: mechanics, hydraulics (two-ports) and their coupling."""

from hiscli.model.build import halfcar_from_config
from hiscli.model.halfcar import HalfCar, Transmissibility

__all__ = ["HalfCar", "Transmissibility", "halfcar_from_config"]
