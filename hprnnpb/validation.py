"""Small argument checks shared by the modes and the configs.

The convention (Gymnasium's): ``TypeError`` for a value of the wrong type, ``ValueError`` for
a value of the right type that is out of range.
"""

from __future__ import annotations

import math
import numbers

__all__ = ["check_nonnegative", "check_rate", "is_int"]


def is_int(value: object) -> bool:
    """Whether ``value`` is an integer (Python or NumPy), not a bool."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def check_rate(name: str, value: object) -> float:
    """A step size: a positive, finite real number (returned as float).

    :raises TypeError: for a non-number (bools included).
    :raises ValueError: for zero, a negative number, NaN or inf.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number, got {value!r}")
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be positive and finite, got {value}")
    return float(value)


def check_nonnegative(name: str, value: object) -> float:
    """A weight or a noise level: a finite real number >= 0 (returned as float).

    :raises TypeError: for a non-number (bools included).
    :raises ValueError: for a negative number, NaN or inf.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number, got {value!r}")
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value}")
    return float(value)
