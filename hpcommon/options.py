"""Command lines: parsers that check every value before work starts, and options built from
the settings dataclasses, so defaults and help live once.

:func:`command_parser` makes a command's parser (:class:`Parser`): a bad value ends the
command with one line that names the option and what it accepts, and exit status 2.
:func:`int_type` and :func:`float_type` give hand-written options their range;
:func:`add_config_options` adds one ``--field-name`` option per field of a settings class
(:class:`~hprnnpb.HPConfig`, :class:`~hprnnpb.FitConfig`, the env's ``EnvSettings``), each
value checked by the class itself as it is parsed; :func:`config_from_args` builds the
settings back from the parsed options. :func:`command_line` gives the command as run, for
the records that say what made a file. :func:`run_quietly_piped` runs a command's work so
that a reader who stops reading (``... | head``) is not reported as an error.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import shlex
import sys
import types
import typing
from collections.abc import Callable, Iterable, Sequence
from dataclasses import MISSING, fields
from typing import Any, NoReturn, TypeVar

from hpcommon.checks import one_line

__all__ = [
    "HelpFormatter",
    "Parser",
    "add_config_options",
    "argument_type",
    "command_line",
    "command_parser",
    "config_from_args",
    "float_type",
    "int_type",
    "option_name",
    "plain",
    "run_quietly_piped",
]

_C = TypeVar("_C")
_T = TypeVar("_T")


def command_line(prog: str | None = None, argv: Sequence[str] | None = None) -> str:
    """The command as run, shell-quoted, for a file's record.

    :param prog: the program's name to put first (e.g. ``"nao-observe"``); ``None``: the
        whole ``sys.argv`` as the interpreter saw it.
    :param argv: the arguments after the program's name (default: ``sys.argv[1:]``).
    """
    words = list(sys.argv[1:] if argv is None else argv)
    if prog is None:
        return " ".join(shlex.quote(w) for w in [sys.argv[0], *words])
    return " ".join([prog, *(shlex.quote(w) for w in words)])


def run_quietly_piped(work: Callable[[], int]) -> int:
    """``work()``'s exit status, with its output flushed before it returns. If the reader of
    standard output has gone (``hprnnpb info model.pt | head``), the rest of the output goes
    to the null device and the status is 1, with no traceback and no error line, as Python's
    documentation advises (``signal``, "Note on SIGPIPE")."""
    try:
        status = work()
        sys.stdout.flush()  # a broken pipe shows here, not at the interpreter's exit
        return status
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1


def plain(text: str) -> str:
    """Docstring markup as a terminal shows it: ````x```` -> x, ``:func:`~a.b``` -> b."""
    text = re.sub(r":[a-z]+:`~?([^`]+)`", lambda m: m.group(1).split(".")[-1], text)
    return text.replace("``", "")


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """``--help`` shows each option's default once, taken from the parser (help texts never
    restate it): " (default: X)" is added where the help does not already say one, the
    default is not ``None`` or ``False``, and the argument is an option."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = plain(action.help or "")
        if (
            "(default" in text
            or not action.option_strings
            or action.default in (None, False, argparse.SUPPRESS)
        ):
            return text
        return text + " (default: %(default)s)"


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line: ``PROG: error: MESSAGE (see PROG
    --help)``, exit status 2 (argparse's own status; it prints the usage first). Its
    subcommands' parsers are of this class too."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")

    def add_subparsers(self, **kwargs: Any) -> Any:
        kwargs.setdefault("parser_class", type(self))
        return super().add_subparsers(**kwargs)


def command_parser(
    prog: str,
    doc: str | None,
    *,
    out: str | None = None,
    version: str | None = None,
    **kwargs: Any,
) -> Parser:
    """A command's parser: described by the first paragraph of ``doc``, ``--help`` showing each
    default once (:class:`HelpFormatter`), errors on one line (:class:`Parser`); with
    ``out``, an ``--out`` folder option defaulting to it (the benchmarks' report folder),
    with ``version``, ``--version``."""
    parser = Parser(
        prog=prog,
        description=plain(" ".join((doc or "").strip().split("\n\n")[0].split())),
        formatter_class=HelpFormatter,
        **kwargs,
    )
    if out is not None:
        parser.add_argument("--out", default=out, help="output folder")
    if version is not None:
        parser.add_argument("--version", action="version", version=f"%(prog)s {version}")
    return parser


def int_type(minimum: int | None = 1, maximum: int | None = None) -> Callable[[str], int]:
    """An option's ``type=`` for an int in [``minimum``, ``maximum``] (``None``: unbounded).
    The returned parser carries ``minimum`` and ``maximum`` as attributes."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if (
            value is None
            or (minimum is not None and value < minimum)
            or (maximum is not None and value > maximum)
        ):
            raise argparse.ArgumentTypeError(
                f"must be {_range_text('an int', minimum, maximum)}, got {text!r}"
            )
        return value

    parse.__name__ = "int"
    parse.minimum, parse.maximum = minimum, maximum  # type: ignore[attr-defined]
    return parse


def float_type(
    minimum: float | None = None, maximum: float | None = None, *, above: bool = False
) -> Callable[[str], float]:
    """An option's ``type=`` for a finite number in [``minimum``, ``maximum``] (``above``:
    strictly greater than ``minimum``). The parser carries ``minimum`` and ``maximum``."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        low_ok = minimum is None or (value > minimum if above else value >= minimum)
        if not (math.isfinite(value) and low_ok and (maximum is None or value <= maximum)):
            what = _range_text("a finite number", minimum, maximum, above)
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
        return value

    parse.__name__ = "float"
    parse.minimum, parse.maximum = minimum, maximum  # type: ignore[attr-defined]
    return parse


def _range_text(
    what: str, minimum: float | None, maximum: float | None, above: bool = False
) -> str:
    if minimum is not None and maximum is not None:
        return f"{what} in {'(' if above else '['}{minimum:g}, {maximum:g}]"
    if minimum is not None:
        return f"{what} {'>' if above else '>='} {minimum:g}"
    if maximum is not None:
        return f"{what} <= {maximum:g}"
    return what


_KINDS = {"int": "an int", "float": "a number", "str": "a string"}


def _field_check(cls: type, name: str, convert: Callable[[str], Any]) -> Callable[[str], Any]:
    """``convert`` followed by the settings class's own check of this one field (the
    others at their defaults), so a bad value fails as the option is parsed."""

    def parse(text: str) -> Any:
        try:
            value = convert(text)
        except (TypeError, ValueError):
            what = _KINDS.get(getattr(convert, "__name__", ""), "a valid value")
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
        try:
            cls(**{name: value})
        except (TypeError, ValueError) as err:
            raise argparse.ArgumentTypeError(one_line(err)) from None
        return value

    parse.__name__ = getattr(convert, "__name__", "value")
    parse.settings = (cls, name)  # type: ignore[attr-defined]
    return parse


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
    unset_note: str | Callable[[str], str] | None = None,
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
        text then reads "(default: <unset_note>)", or with a function, "(default:
        <unset_note(field name)>)" (e.g. the recipes' values).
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
        note = unset_note(f.name) if callable(unset_note) else unset_note
        text = f"{meta.get('help', '')} (default: {note or shown})"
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
            parser.add_argument(name, type=_field_check(cls, f.name, meta["parse"]), **kwargs)
        elif len(items) == 2 and items[1] is Ellipsis:
            parser.add_argument(name, nargs="+", choices=choices, **kwargs)
        elif items:
            kwargs.setdefault("metavar", tuple(k.__name__.upper() for k in items))
            parser.add_argument(name, nargs=len(items), type=items[0], **kwargs)
        elif choices:
            parser.add_argument(name, choices=choices, **kwargs)
        else:
            kwargs.setdefault("metavar", hint.__name__.upper())
            kwargs["help"] = text + ("; 'none' for none" if optional else "")
            convert = _none_or(hint) if optional else hint
            parser.add_argument(name, type=_field_check(cls, f.name, convert), **kwargs)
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
    try:
        return cls(**values)
    except (TypeError, ValueError) as err:  # name the option, as argparse would
        text = one_line(err)
        for f in fields(cls):  # type: ignore[arg-type]
            for prefix in (f"{cls.__name__}.{f.name} ", f"{f.name} "):
                if text.startswith(prefix) and hasattr(args, f.name):
                    raise ValueError(f"argument {option_name(f.name)}: {text}") from None
        raise
