"""Command-line options built from the config dataclasses, so defaults and help live once.

:func:`add_config_options` adds one ``--field-name`` option per field of a config class
(:class:`~hprnnpb.HPConfig`, :class:`~hprnnpb.FitConfig`), with the field's type, default and
help text; :func:`config_from_args` builds the config back from the parsed arguments. Both
``hprnnpb train`` and ``nao-observe pretrain`` use them.
"""

from __future__ import annotations

import argparse
import types
import typing
from collections.abc import Iterable
from dataclasses import MISSING, fields
from typing import Any, TypeVar

__all__ = ["add_config_options", "config_from_args", "option_name"]

_C = TypeVar("_C")


def option_name(field_name: str) -> str:
    """``input_noise`` -> ``--input-noise``."""
    return "--" + field_name.replace("_", "-")


def _none_or(kind: type) -> Any:
    def parse(text: str) -> Any:
        return None if text.lower() == "none" else kind(text)

    parse.__name__ = kind.__name__
    return parse


def add_config_options(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup,
    cls: type,
    *,
    skip: Iterable[str] = (),
    defaults: dict[str, Any] | None = None,
    unset_note: str | None = None,
) -> list[str]:
    """Add an option for every field of ``cls`` not in ``skip``; returns the field names.

    :param defaults: defaults that differ from the dataclass's (for a command whose own
        recipe differs); the help text says which default applies.
    :param unset_note: leave options that are not given out of the parsed namespace (so a
        recipe chosen later fills them, see :func:`config_from_args`'s ``base``); the help
        text then reads "(default: <unset_note>)".
    """
    hints = typing.get_type_hints(cls)
    skip = set(skip)
    added = []
    for f in fields(cls):
        if f.name in skip:
            continue
        default = (defaults or {}).get(f.name, f.default)
        if default is MISSING:
            raise TypeError(f"{cls.__name__}.{f.name} has no default")
        hint = hints[f.name]
        optional = typing.get_origin(hint) in (typing.Union, types.UnionType)
        if optional:
            (hint,) = [a for a in typing.get_args(hint) if a is not type(None)]
        text = f"{f.metadata.get('help', '')} (default: {unset_note or default})"
        name = option_name(f.name)
        if unset_note is not None:
            default = argparse.SUPPRESS
        if hint is bool:
            parser.add_argument(
                name,
                dest=f.name,
                action=argparse.BooleanOptionalAction,
                default=default,
                help=text,
            )
        elif typing.get_origin(hint) is tuple:
            kinds = typing.get_args(hint)
            parser.add_argument(
                name,
                dest=f.name,
                nargs=len(kinds),
                type=kinds[0],
                default=default,
                metavar=tuple(k.__name__.upper() for k in kinds),
                help=text,
            )
        elif f.metadata.get("choices"):
            parser.add_argument(
                name, dest=f.name, choices=f.metadata["choices"], default=default, help=text
            )
        else:
            parser.add_argument(
                name,
                dest=f.name,
                type=_none_or(hint) if optional else hint,
                default=default,
                metavar=hint.__name__.upper(),
                help=text + ("; 'none' for none" if optional else ""),
            )
        added.append(f.name)
    return added


def config_from_args(cls: type[_C], args: argparse.Namespace, base: Any = None, **fixed: Any) -> _C:
    """Build ``cls`` from the parsed options of :func:`add_config_options` plus ``fixed``
    fields (e.g. ``n_features`` taken from the data); fields left out of ``args`` come from
    ``base`` (a config instance) when given."""
    values = {} if base is None else base.to_dict()
    for f in fields(cls):  # type: ignore[arg-type]
        if f.name in fixed:
            values[f.name] = fixed[f.name]
        elif hasattr(args, f.name):
            value = getattr(args, f.name)
            values[f.name] = tuple(value) if isinstance(value, list) else value
    return cls(**values)
