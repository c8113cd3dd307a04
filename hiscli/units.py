"""Unit handling at the edges (pint), and the Hz <-> rad/s conversions.

The code inside works in SI with angular frequency ω in rad/s.  `hz_to_rad` and `rad_to_hz` are the
only places where the factor 2π appears, so a Hz/rad-s mix-up has one place to hide.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np
import pint

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

TWO_PI = 2.0 * math.pi
P_ATM = 101_325.0  # Pa; gauge pressures are relative to this
MAX_PRESSURE = 1e8  # Pa gauge (1000 bar): the highest pressure a config or a recording may give


@lru_cache(maxsize=1)
def ureg() -> pint.UnitRegistry:
    reg = pint.UnitRegistry(autoconvert_offset_to_baseunit=True)
    return reg


# dimension name -> SI unit string used to check and convert
DIMENSIONS: dict[str, str] = {
    "dimensionless": "dimensionless",
    "length": "m",
    "area": "m^2",
    "volume": "m^3",
    "mass": "kg",
    "inertia": "kg m^2",
    "stiffness": "N/m",
    "damping": "N s/m",
    "pressure": "Pa",
    "density": "kg/m^3",
    "viscosity": "Pa s",
    "loss_coefficient": "kg s^-1 m^-4",  # = Pa s / m^3
    "flow": "m^3/s",
    "force": "N",
    "time": "s",
    "frequency": "Hz",
}


def parse_quantity(value: object, dimension: str) -> float:
    """Return `value` in SI units of `dimension`.

    Plain numbers are taken as SI already.  Strings are parsed by pint ("13.3 mm", "20 bar",
    "320 cm^3", "2.665e9 kg/s/m^4").  A string with the wrong dimension raises ValueError.
    Frequencies given as strings are returned in Hz (the only non-SI-internal case, converted by the
    caller with `hz_to_rad`).
    """
    if isinstance(value, bool):
        raise ValueError(f"expected a {dimension} quantity, got a boolean")
    if isinstance(value, int | float):
        try:
            out = float(value)
        except OverflowError:
            raise ValueError(f"{value!r} is beyond the range of a float") from None
    elif isinstance(value, str):
        text = value.strip()
        if not text:
            raise ValueError(f"expected a {dimension} quantity, got an empty string")
        if len(text) > 100 or "**" in text or text.count("^") > 2:
            raise ValueError(f"{value!r} is not a plain quantity (number and unit)")
        try:
            number = float(text)  # a plain number in a string ("2e-5"): SI
        except (ValueError, OverflowError):
            number = None
        if number is not None:
            return _finite(number, value)
        try:
            q = ureg().Quantity(text)
        except OverflowError:
            raise ValueError(f"{value!r} is beyond the range of a float") from None
        except Exception as exc:  # pint raises several types for unparsable text
            raise ValueError(f"cannot read {value!r} as a quantity ({type(exc).__name__})") from None
        target = DIMENSIONS[dimension]
        if not isinstance(q, pint.Quantity):  # a bare number in a string
            out = float(q)
        else:
            try:
                out = float(q.to(target).magnitude)
            except OverflowError:
                raise ValueError(f"{value!r} is beyond the range of a float") from None
            except pint.DimensionalityError:
                raise ValueError(
                    f"{value!r} is not a {dimension} (expected units compatible with {target})"
                ) from None
    else:
        raise ValueError(f"expected a number or a unit string for a {dimension}, got {type(value).__name__}")
    return _finite(out, value)


def _finite(out: float, value: object) -> float:
    if not math.isfinite(out):
        raise ValueError(f"{value!r} is not finite")
    return out


def hz_to_rad(f_hz: ArrayLike) -> np.ndarray | float:
    """Frequency in Hz -> angular frequency in rad/s (ω = 2π f)."""
    return np.asarray(f_hz, dtype=float) * TWO_PI if not np.isscalar(f_hz) else float(f_hz) * TWO_PI


def rad_to_hz(omega: ArrayLike) -> np.ndarray | float:
    """Angular frequency in rad/s -> frequency in Hz (f = ω / 2π)."""
    return np.asarray(omega, dtype=float) / TWO_PI if not np.isscalar(omega) else float(omega) / TWO_PI


def gauge_to_absolute(p_gauge: float) -> float:
    return p_gauge + P_ATM
