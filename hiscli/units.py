"""Unit handling at the edges (pint), and the Hz <-> rad/s conversions.

The code inside works in SI with angular frequency ω in rad/s.  `hz_to_rad` and `rad_to_hz` are the
only places where the factor 2π appears, so a Hz/rad-s mix-up has one place to hide.
"""

from __future__ import annotations

import math
import re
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
    """pint's registry, its parsed definitions cached in the user's cache folder (pint's `:auto:`, e.g.
    ~/.cache/pint): about 0.05 s instead of 0.4 s at every start of `his`.  Where that folder cannot be
    used (read-only, or a file another process is still writing), the definitions are parsed afresh."""
    try:
        return pint.UnitRegistry(autoconvert_offset_to_baseunit=True, cache_folder=":auto:")
    except Exception:  # noqa: BLE001 - any failure of the cache: the same registry, uncached
        return pint.UnitRegistry(autoconvert_offset_to_baseunit=True)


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
    "velocity": "m/s",
    "acceleration": "m/s^2",
    "voltage": "V",
}


def article(word: str) -> str:
    """'a' or 'an' before `word` ("an acceleration", "a length")."""
    return "an" if word[:1].lower() in "aeiou" else "a"


_SPELLING = str.maketrans({"²": "^2", "³": "^3", "µ": "u", "μ": "u", "·": "*", "−": "-"})
_GAUGE = re.compile(r"^(bar|mbar|hPa|kPa|MPa|Pa|psi)\s*(\(g\)|\(gauge\)|g|gauge)$")


def normalize_unit(text: str) -> str:
    """A unit as acquisition files spell it, in pint's spelling: `m/s2`, `m/s²`, `m s-2` -> `m/s^2`,
    `m s^-2`; `µ` -> `u`; the gauge marks `bar(g)`, `barg`, `psig` -> `bar`, `psi` (pressures are gauge
    inside); a unit word written capitalised (`Volts`, `Meter`) in lower case; UTF-8 read as Latin-1
    (`Â°`, `Âµm`, as some DAQ files store them) mended."""
    s = str(text).strip()
    if "Â" in s or "Ã" in s:
        try:
            s = s.encode("latin-1").decode("utf-8")
        except UnicodeError:
            pass
    s = re.sub(r"\b([A-Z][a-z]{2,})\b", lambda m: m[1].lower(), s.translate(_SPELLING))
    s = re.sub(r"(?<=[A-Za-z])([23])(?![\d.])", r"^\1", s)  # s2 -> s^2, cm3 -> cm^3
    s = re.sub(r"(?<=[A-Za-z])\s*-([1-3])(?![\d.])", r"^-\1", s)  # s-2 -> s^-2
    return _GAUGE.sub(r"\1", s)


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
        return _parse_text(value, dimension)
    else:
        raise ValueError(f"expected a number or a unit string for a {dimension}, got {type(value).__name__}")
    return _finite(out, value)


@lru_cache(maxsize=4096)
def _parse_text(value: str, dimension: str) -> float:
    """`parse_quantity` of a string (pint's parse, a few ms, made once per string: configs repeat them)."""
    text = value.strip()
    if not text:
        raise ValueError(f"expected a {dimension} quantity, got an empty string")
    if len(text) > 100 or "**" in text or text.count("^") > 2:
        raise ValueError(f"{value!r} is not a plain quantity (number and unit)")
    _refuse_ambiguous_numerals(text)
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
    except pint.UndefinedUnitError as exc:
        if not any("0" <= ch <= "9" for ch in text):  # no number at all ('lots'): not a unit typo
            raise ValueError(f"cannot read {value!r} as a quantity (a number and a unit, e.g. "
                             f"{EXAMPLES.get(dimension, '20 bar')!r})") from None
        raise ValueError(_unknown_unit(text, exc, dimension)) from None
    except Exception:  # pint raises several types for unparsable text
        raise ValueError(f"cannot read {value!r} as a quantity (a number and a unit, e.g. "
                         f"{EXAMPLES.get(dimension, '20 bar')!r})") from None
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
                f"{value!r} is not {article(dimension)} {dimension} (expected units compatible with "
                f"{target})"
            ) from None
    return _finite(out, value)


EXAMPLES = {"length": "30.1 mm", "area": "7.1 cm^2", "volume": "241 cm^3", "mass": "51.1 kg",
            "inertia": "347.4 kg*m^2", "stiffness": "20.6 kN/m", "damping": "1.2 kN*s/m",
            "pressure": "20 bar",
            "density": "870 kg/m^3", "viscosity": "0.028 Pa*s", "loss_coefficient": "2.665e9 kg/s/m^4",
            "flow": "9e-5 m^3/s", "force": "1.5 N", "time": "0.1 s", "frequency": "3 Hz",
            "velocity": "20 m/s", "dimensionless": "1.4"}

# A digit group, a decimal comma or a number split by a space reads two ways ("30,1 mm": 30.1 or 301?
# "1 000 bar": pint multiplies 1 by 000).  Refused, never guessed.
_AMBIGUOUS = [
    (re.compile(r","), "a comma in a number is ambiguous (a decimal comma or a thousands separator?); "
                       "write a decimal point and no separators, e.g. 30.1 or 1000"),
    (re.compile(r"\d[_'’]\d"), "a digit group separator (_ or ') in a number is ambiguous; "
                               "write the digits alone"),
    (re.compile(r"[\d.]\s+[\d.]"), "two numbers separated by a space (a thousands separator?); "
                                    "write one number, e.g. 1000 bar"),
    (re.compile(r"\d\.\d*\."), "a number with two decimal points"),
]


def _refuse_ambiguous_numerals(text: str) -> None:
    if any(ch.isdigit() and not "0" <= ch <= "9" for ch in text):
        raise ValueError(f"{text!r}: write the number with the digits 0-9")
    for pattern, why in _AMBIGUOUS:
        if pattern.search(text):
            raise ValueError(f"{text!r}: {why}")


@lru_cache(maxsize=32)
def _unit_names(dimension: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(units of `dimension`, every unit) by name and symbol, with the usual prefixes of this field."""
    reg = ureg()
    names = set(getattr(reg, "_units", ()))  # pint's table of defined units (names, symbols, aliases)
    for base in ("m", "g", "N", "Pa", "bar", "L", "s", "Hz"):
        names |= {f"{pre}{base}" for pre in ("k", "M", "G", "c", "m", "u", "µ")}
    target = DIMENSIONS.get(dimension)
    same = set()
    if target is not None:
        dim = reg.Quantity(1, target).dimensionality
        for n in names:
            try:
                if reg.Quantity(1, n).dimensionality == dim:
                    same.add(n)
            except Exception:  # a name pint lists but cannot build alone (offset units, ...)
                continue
    return tuple(sorted(same)), tuple(sorted(names))


def _unknown_unit(text: str, exc: Exception, dimension: str) -> str:
    """`unknown unit 'barr' in '20 barr' (did you mean 'bar'?)`: the nearest unit, of the right kind first."""
    import difflib

    bad = next(iter(getattr(exc, "unit_names", ()) or ()), None) or str(exc).strip("'\" ")
    same, every = _unit_names(dimension)
    power = re.fullmatch(r"([^\W\d_]+)([23])", bad)  # cm3 -> cm^3
    folded = [n for n in same + every if n.lower() == bad.lower()]  # Bar -> bar
    if power and power.group(1) in every:
        near = [f"{power.group(1)}^{power.group(2)}"]
    elif folded:
        near = folded[:1]
    else:
        near = difflib.get_close_matches(bad, same, n=1, cutoff=0.5) or \
            difflib.get_close_matches(bad, every, n=1, cutoff=0.7)
    hint = f" (did you mean {near[0]!r}?)" if near else ""
    return f"unknown unit {bad!r} in {text!r}{hint}"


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
