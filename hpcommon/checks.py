"""Argument checks for every package: each error names the argument and what it got.

The convention (Gymnasium's, with one addition that keeps Gym-style code working): a value of
the wrong type raises :class:`ArgumentTypeError`, which is a ``TypeError`` AND a
``ValueError`` (as NumPy's ``AxisError`` is both a ``ValueError`` and an ``IndexError``), so
``except ValueError`` catches every bad constructor keyword, reset option, action and config
field; a value of the right type that is out of range raises ``ValueError``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable

__all__ = [
    "ArgumentTypeError",
    "check_choice",
    "check_int",
    "check_non_negative",
    "check_positive",
    "is_int",
    "is_real",
    "one_line",
]


class ArgumentTypeError(TypeError, ValueError):
    """An argument of the wrong type (a ``TypeError`` that is also a ``ValueError``)."""


def is_int(value: object) -> bool:
    """Whether ``value`` is an integer (Python or NumPy), not a bool."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def is_real(value: object) -> bool:
    """Whether ``value`` is a real number (Python or NumPy), not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def check_int(name: str, value: object, minimum: int | None = 1) -> int:
    """``value`` as an int >= ``minimum`` (``None``: any int; bools are not ints).

    :raises ArgumentTypeError: for a non-integer.
    :raises ValueError: for an int below ``minimum``.
    """
    if not is_int(value):
        raise ArgumentTypeError(f"{name} must be an int, got {value!r}")
    if minimum is not None and value < minimum:  # type: ignore[operator]
        raise ValueError(f"{name} must be an int >= {minimum}, got {value!r}")
    return int(value)  # type: ignore[call-overload]


def check_positive(name: str, value: object) -> float:
    """A step size, a duration, a speed: a positive, finite real number, as float.

    :raises ArgumentTypeError: for a non-number (bools included).
    :raises ValueError: for zero, a negative number, NaN or inf.
    """
    if not is_real(value):
        raise ArgumentTypeError(f"{name} must be a number, got {value!r}")
    if not (math.isfinite(value) and value > 0):  # type: ignore[arg-type,operator]
        raise ValueError(f"{name} must be positive and finite, got {value}")
    return float(value)  # type: ignore[arg-type]


def check_non_negative(name: str, value: object) -> float:
    """A weight or a noise level: a finite real number >= 0, as float.

    :raises ArgumentTypeError: for a non-number (bools included).
    :raises ValueError: for a negative number, NaN or inf.
    """
    if not is_real(value):
        raise ArgumentTypeError(f"{name} must be a number, got {value!r}")
    if not (math.isfinite(value) and value >= 0):  # type: ignore[arg-type,operator]
        raise ValueError(f"{name} must be a finite number >= 0, got {value}")
    return float(value)  # type: ignore[arg-type]


def check_choice(name: str, value: object, allowed: Iterable[str]) -> str:
    """``value`` if it is one of the strings ``allowed``.

    :raises ArgumentTypeError: for a non-string.
    :raises ValueError: for another string; the message lists ``allowed``.
    """
    allowed = tuple(allowed)
    if not isinstance(value, str):
        raise ArgumentTypeError(f"{name} must be one of {allowed}, got {value!r}")
    if value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")
    return value


def one_line(exc: BaseException, limit: int = 300) -> str:
    """An exception's message on one line, for errors that wrap another (its type's name
    when it has no message; at most ``limit`` characters)."""
    text = " ".join(str(exc).split())
    return text[:limit] if text else type(exc).__name__
