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
from collections.abc import Callable, Iterable
from dataclasses import MISSING, fields
from typing import Any, TypeVar

__all__ = [
    "HelpFormatter",
    "add_config_options",
    "argument_type",
    "command_parser",
    "config_from_args",
    "option_name",
]

_C = TypeVar("_C")
_T = TypeVar("_T")


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """``--help`` shows each option's default once, taken from the parser (help texts never
    restate it): " (default: X)" is added where the help does not already say one, the
    default is not ``None`` or ``False``, and the argument is an option."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if (
            "(default" in text
            or not action.option_strings
            or action.default in (None, False, argparse.SUPPRESS)
        ):
            return text
        return text + " (default: %(default)s)"


def command_parser(
    prog: str, doc: str | None, *, out: str | None = None, **kwargs: Any
) -> argparse.ArgumentParser:
    """A command's parser: described by the first line of ``doc``, ``--help`` showing each
    default once (:class:`HelpFormatter`), and with ``out``, an ``--out`` folder option
    defaulting to it (the benchmarks' report folder)."""
    parser = argparse.ArgumentParser(
        prog=prog,
        description=(doc or "").strip().split("\n")[0],
        formatter_class=HelpFormatter,
        **kwargs,
    )
    if out is not None:
        parser.add_argument("--out", default=out, help="output folder")
    return parser


def argument_type(parse: Callable[[str], _T]) -> Callable[[str], _T]:
    """``parse`` as an argparse ``type=``, keeping its message: argparse replaces a
    ``ValueError`` from a type with "invalid <name> value", so the one that says what was
    expected is re-raised as :class:`argparse.ArgumentTypeError`."""

    def convert(text: str) -> _T:
        try:
            return parse(text)
        except (TypeError, ValueError) as err:
            raise argparse.ArgumentTypeError(str(err)) from None

    convert.__name__ = getattr(parse, "__name__", "value")
    return convert


def option_name(field_name: str) -> str:
    """``input_noise`` -> ``--input-noise``."""
    return "--" + field_name.replace("_", "-")


def _none_or(kind: type) -> Any:
    def parse(text: str) -> Any:
        return None if text.lower() == "none" else kind(text)

    parse.__name__ = kind.__name__
    return parse


def _default_text(value: Any) -> str:
    """A default as ``--help`` shows it: words as typed (``cosine square``), else ``str``."""
    if isinstance(value, tuple | list) and all(isinstance(v, str) for v in value):
        return " ".join(value)
    return str(value)


def add_config_options(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup,
    cls: type,
    *,
    skip: Iterable[str] = (),
    only: Iterable[str] | None = None,
    defaults: dict[str, Any] | None = None,
    unset_note: str | None = None,
) -> list[str]:
    """Add an option for every field of ``cls`` (made with :func:`hpcommon.settings.setting`)
    that is not in ``skip``, is in ``only`` (when given) and is offered on command lines;
    returns the field names.

    The option's type, default, choices and help come from the field: bools become
    ``--x/--no-x``, ``tuple[str, ...]`` one or more words, ``tuple[int, int]`` two numbers, a
    field's ``parse`` its own text format, ``X | None`` also takes ``none``.

    :param defaults: defaults that differ from the dataclass's (for a command whose own
        recipe differs); the help text says which default applies.
    :param unset_note: leave options that are not given out of the parsed namespace (so a
        recipe chosen later fills them, see :func:`config_from_args`'s ``base``); the help
        text then reads "(default: <unset_note>)".
    """
    hints = typing.get_type_hints(cls)
    skip = set(skip)
    wanted = None if only is None else set(only)
    added = []
    for f in fields(cls):
        meta = f.metadata
        if f.name in skip or (wanted is not None and f.name not in wanted):
            continue
        if not meta.get("cli", True):
            continue
        default = (defaults or {}).get(f.name, f.default)
        if default is MISSING:
            raise TypeError(f"{cls.__name__}.{f.name} has no default")
        hint = hints[f.name]
        optional = typing.get_origin(hint) in (typing.Union, types.UnionType)
        if optional:
            (hint,) = [a for a in typing.get_args(hint) if a is not type(None)]
        choices = meta.get("choices")
        if callable(choices):
            choices = tuple(choices())
        shown = (meta.get("show") or _default_text)(default)
        text = f"{meta.get('help', '')} (default: {unset_note or shown})"
        name = option_name(f.name)
        if unset_note is not None:
            default = argparse.SUPPRESS
        kwargs: dict[str, Any] = {"dest": f.name, "default": default, "help": text}
        if meta.get("metavar"):
            kwargs["metavar"] = meta["metavar"]
        items = typing.get_args(hint) if typing.get_origin(hint) is tuple else ()
        if hint is bool:
            parser.add_argument(name, action=argparse.BooleanOptionalAction, **kwargs)
        elif meta.get("parse") is not None:
            parser.add_argument(name, type=argument_type(meta["parse"]), **kwargs)
        elif len(items) == 2 and items[1] is Ellipsis:
            parser.add_argument(name, nargs="+", type=items[0], choices=choices, **kwargs)
        elif items:
            kwargs.setdefault("metavar", tuple(k.__name__.upper() for k in items))
            parser.add_argument(name, nargs=len(items), type=items[0], **kwargs)
        elif choices:
            parser.add_argument(name, choices=choices, **kwargs)
        else:
            kwargs.setdefault("metavar", hint.__name__.upper())
            kwargs["help"] = text + ("; 'none' for none" if optional else "")
            parser.add_argument(name, type=_none_or(hint) if optional else hint, **kwargs)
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
