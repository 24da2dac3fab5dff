"""Settings dataclasses: each field carries its default, type and help text in one place.

A settings class is a frozen dataclass whose fields are made with :func:`setting`; the
command lines build their options from the fields (:mod:`hpcommon.options`), the classes
check values by their type hints (:meth:`Settings._check_types`) and convert to and from
plain dicts, and :func:`describe` writes the fields as a docstring's parameter list.
"""

from __future__ import annotations

import numbers
import types
import typing
from collections.abc import Callable, Sequence
from dataclasses import MISSING, asdict, field, fields
from typing import Any, TypeVar

from hpcommon.checks import ArgumentTypeError, is_int

__all__ = ["Settings", "check_field", "describe", "field_help", "setting"]

_C = TypeVar("_C")


def setting(
    default: Any,
    help: str,
    choices: tuple[str, ...] | Callable[[], Sequence[str]] | None = None,
    *,
    parse: Callable[[str], Any] | None = None,
    metavar: str | None = None,
    show: Callable[[Any], str] | None = None,
    cli: bool = True,
) -> Any:
    """A dataclass field with its help text, read by the command lines and the docs.

    :param choices: the allowed strings (or a function giving them, for registries that grow).
    :param parse: how a command line's text becomes the value (default: by the type hint).
    :param metavar: the option's placeholder in ``--help``.
    :param show: how ``--help`` writes a value (the inverse of ``parse``).
    :param cli: whether the command lines offer the field as an option.
    """
    metadata = {
        "help": help,
        "choices": choices,
        "parse": parse,
        "metavar": metavar,
        "show": show,
        "cli": cli,
    }
    return field(default=default, metadata=metadata)


def describe(cls: type, indent: str = "    ") -> str:
    """The fields of a settings class as a list for a docstring: one ``- ``name`` (default
    ``value``): help`` line each."""
    lines = []
    for f in fields(cls):
        default = "" if f.default is MISSING else f" (default ``{f.default!r}``)"
        lines.append(f"{indent}- ``{f.name}``{default}: {f.metadata.get('help', '')}")
    return "\n".join(lines)


def field_help(cls: type, name: str) -> str:
    """The help text of field ``name`` of a config class."""
    for f in fields(cls):
        if f.name == name:
            return str(f.metadata.get("help", ""))
    raise KeyError(name)


def _type_name(hint: Any) -> str:
    return getattr(hint, "__name__", str(hint))


def check_field(owner: str, name: str, hint: Any, value: Any) -> Any:
    """Check ``value`` against the annotation ``hint``; returns it normalised (int / float).

    Supports ``int``, ``float``, ``bool``, ``str``, ``tuple[int, int]`` and ``X | None``.
    """
    args = typing.get_args(hint)
    if typing.get_origin(hint) in (typing.Union, types.UnionType) and type(None) in args:
        if value is None:
            return None
        (hint,) = [a for a in args if a is not type(None)]
    if hint is bool:
        if not isinstance(value, bool):
            raise ArgumentTypeError(f"{owner}.{name} must be a bool, got {value!r}")
        return value
    if hint is int:
        if not is_int(value):
            raise ArgumentTypeError(f"{owner}.{name} must be an int, got {value!r}")
        return int(value)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise ArgumentTypeError(f"{owner}.{name} must be a number, got {value!r}")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ArgumentTypeError(f"{owner}.{name} must be a str, got {value!r}")
        return value
    if typing.get_origin(hint) is tuple:
        if isinstance(value, str) or not isinstance(value, tuple | list):
            raise ArgumentTypeError(f"{owner}.{name} must be a tuple, got {value!r}")
        items = typing.get_args(hint)
        if len(value) != len(items):
            raise ValueError(f"{owner}.{name} must have {len(items)} items, got {value!r}")
        return tuple(
            check_field(owner, f"{name}[{i}]", h, v)
            for i, (h, v) in enumerate(zip(items, value, strict=True))
        )
    raise TypeError(f"{owner}.{name}: unsupported annotation {_type_name(hint)}")


class Settings:
    """Validation of annotated fields and plain-dict conversion, shared by the configs."""

    def _check_types(self) -> None:
        hints = typing.get_type_hints(type(self))
        for f in fields(self):  # type: ignore[arg-type]
            value = check_field(type(self).__name__, f.name, hints[f.name], getattr(self, f.name))
            object.__setattr__(self, f.name, value)

    def to_dict(self) -> dict[str, Any]:
        """A plain dict (for checkpoints and JSON)."""
        return asdict(self)  # type: ignore[call-overload]

    @classmethod
    def from_dict(cls: type[_C], data: dict[str, Any]) -> _C:
        """Inverse of :meth:`to_dict`; unknown keys are an error. A key missing from
        ``data`` (a file written before the field existed) takes the value that reproduces
        what that run did (``_MISSING_MEANS``), else the default."""
        if not isinstance(data, dict):
            raise ArgumentTypeError(
                f"{cls.__name__}.from_dict needs a dict, got {type(data).__name__}"
            )
        known = {f.name for f in fields(cls)}  # type: ignore[arg-type]
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(
                f"unknown {cls.__name__} keys {unknown}; expected a subset of {sorted(known)}"
            )
        value = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
        legacy = {k: v for k, v in getattr(cls, "_MISSING_MEANS", {}).items() if k not in value}
        return cls(**legacy, **value)

    @classmethod
    def defaults(cls) -> dict[str, Any]:
        """Every field's default value."""
        return {
            f.name: f.default
            for f in fields(cls)  # type: ignore[arg-type]
            if f.default is not MISSING
        }
