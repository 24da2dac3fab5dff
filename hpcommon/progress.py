"""Progress bars that stay quiet when output is not a terminal (logs, CI, ``make demo``)."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, TypeVar

from tqdm.auto import tqdm

__all__ = ["progress_bar"]

_T = TypeVar("_T")


def progress_bar(iterable: Iterable[_T], *, enabled: bool = True, **kwargs: Any) -> tqdm:
    """A tqdm bar over ``iterable``; off when ``enabled`` is false or stderr is no terminal.

    tqdm's ``disable=None`` is its own "only on a TTY" switch; a log then holds no redraws.
    """
    kwargs.setdefault("leave", False)
    return tqdm(iterable, disable=None if enabled else True, **kwargs)
