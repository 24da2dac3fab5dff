"""Argument checks shared by the package: each error names the argument and what it got.

Errors follow Gymnasium's convention, with one addition that keeps Gym-style code working: a
value of the wrong type raises :class:`ArgumentTypeError`, which is a ``TypeError`` AND a
``ValueError`` (as NumPy's ``AxisError`` is both a ``ValueError`` and an ``IndexError``), so
``except ValueError`` catches every bad constructor keyword, reset option and action; a
value of the right type that is out of range raises ``ValueError``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

__all__ = [
    "ArgumentTypeError",
    "check_choice",
    "check_int",
    "check_non_negative",
    "check_positive",
]


class ArgumentTypeError(TypeError, ValueError):
    """An argument of the wrong type (a ``TypeError`` that is also a ``ValueError``)."""


def check_int(name: str, value: object, minimum: int = 1) -> int:
    """``value`` as an int >= ``minimum`` (bools rejected)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ArgumentTypeError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _as_float(name: str, value: object, what: str) -> float:
    if isinstance(value, str | bytes | bool | complex | np.complexfloating) or not isinstance(
        value, int | float | np.integer | np.floating
    ):
        raise ArgumentTypeError(f"{name} must be {what}, got {value!r}")
    val = float(value)
    if not math.isfinite(val):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return val


def check_positive(name: str, value: object) -> float:
    """``value`` as a finite float > 0."""
    val = _as_float(name, value, "a positive finite number")
    if val <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return val


def check_non_negative(name: str, value: object) -> float:
    """``value`` as a finite float >= 0."""
    val = _as_float(name, value, "a finite number >= 0")
    if val < 0:
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return val


def check_choice(name: str, value: object, allowed: Iterable[str]) -> str:
    """``value`` if it is one of the strings ``allowed``."""
    allowed = tuple(allowed)
    if not isinstance(value, str):
        raise ArgumentTypeError(f"{name} must be one of {allowed}, got {value!r}")
    if value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")
    return value
