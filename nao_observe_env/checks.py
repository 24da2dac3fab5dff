"""Argument checks shared by the package: each error names the argument and what it got."""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

__all__ = ["check_choice", "check_int", "check_non_negative", "check_positive"]


def check_int(name: str, value: object, minimum: int = 1) -> int:
    """``value`` as an int >= ``minimum`` (bools rejected)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _as_float(name: str, value: object, what: str) -> float:
    if isinstance(value, str | bytes | bool):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    try:
        val = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {what}, got {value!r}") from None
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
    if not isinstance(value, str) or value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")
    return value
