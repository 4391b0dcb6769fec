"""Small validation helpers shared by the plant's frozen data classes.

They keep every range check worded the same way (``Expected <name> <condition> [<unit>], but got
<value>``) and reject ``bool`` (a ``True`` mass is a bug, not 1 kg) and non-finite numbers.
"""

from __future__ import annotations

import math
from numbers import Real

from abs_plant.errors import PlantError


def _unit_suffix(unit: str) -> str:
    return f" [{unit}]" if unit else ""


def as_finite_float(
    name: str, value: object, error: type[PlantError], unit: str = ""
) -> float:
    """Return ``value`` as a finite float, or raise ``error`` naming it."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise error(f"Expected {name} to be a number{_unit_suffix(unit)}, but got {value!r}")
    result = float(value)
    if not math.isfinite(result):
        raise error(f"Expected {name} to be finite{_unit_suffix(unit)}, but got {value!r}")
    return result


def positive(name: str, value: object, error: type[PlantError], unit: str = "") -> float:
    """Return ``value`` as a float > 0, or raise ``error``."""
    result = as_finite_float(name, value, error, unit)
    if result <= 0.0:
        raise error(f"Expected {name} > 0{_unit_suffix(unit)}, but got {value!r}")
    return result


def non_negative(name: str, value: object, error: type[PlantError], unit: str = "") -> float:
    """Return ``value`` as a float >= 0, or raise ``error``."""
    result = as_finite_float(name, value, error, unit)
    if result < 0.0:
        raise error(f"Expected {name} >= 0{_unit_suffix(unit)}, but got {value!r}")
    return result


def within(
    name: str,
    value: object,
    low: float,
    high: float,
    error: type[PlantError],
    unit: str = "",
) -> float:
    """Return ``value`` as a float within ``[low, high]``, or raise ``error``."""
    result = as_finite_float(name, value, error, unit)
    if not low <= result <= high:
        raise error(
            f"Expected {name} within [{low}, {high}]{_unit_suffix(unit)}, but got {value!r}"
        )
    return result


def positive_int(name: str, value: object, error: type[PlantError]) -> int:
    """Return ``value`` as an int >= 1, or raise ``error``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise error(f"Expected {name} to be an integer >= 1, but got {value!r}")
    return value
