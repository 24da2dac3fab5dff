"""How many torch threads the modes use: one for small networks, scoped to the call.

The paper's network is tiny (50 + 50 hidden units, 4 inputs): each step is a few products of
at most 100 x 100, and torch's intra-op threads only contend for them. On this project's
2-core machines an epoch took 9.9 ms with torch's default threads and 9.5 ms with one on a
quiet machine, but 36 ms against 16 ms beside one other CPU-bound process and 69 ms against
11 ms on a busy one. So :func:`~hprnnpb.fit`, :func:`~hprnnpb.recognize` and
:func:`~hprnnpb.generate` run a small network with one thread, set for the call and the
caller's setting put back after it (:func:`torch_threads`), and larger networks with the
caller's setting. ``threads=`` on each of them overrides the choice.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar

import torch

from hpcommon.checks import check_int

__all__ = ["SMALL_HIDDEN", "threads_for", "torch_threads", "with_model_threads"]

#: Networks with at most this many hidden units in all (n_d + n_v) run with one thread.
SMALL_HIDDEN = 256

_F = TypeVar("_F", bound=Callable[..., Any])


def threads_for(model: Any, threads: int | None = None) -> int | None:
    """The torch threads a mode should use for ``model``: ``threads`` if given (>= 1), else 1
    for a network of at most :data:`SMALL_HIDDEN` hidden units, else ``None`` (the
    caller's setting)."""
    if threads is not None:
        return check_int("threads", threads)
    config = getattr(model, "config", None)
    hidden = getattr(config, "n_dorsal", 0) + getattr(config, "n_ventral", 0)
    hidden = hidden or getattr(config, "hidden", 0)  # the baselines' networks
    return 1 if 0 < hidden <= SMALL_HIDDEN else None


@contextmanager
def torch_threads(threads: int | None) -> Iterator[None]:
    """Run the block with ``threads`` intra-op torch threads and restore the caller's count
    after it (``None``: leave the setting alone)."""
    before = torch.get_num_threads()
    if threads is None or threads == before:
        yield
        return
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def with_model_threads(func: _F) -> _F:
    """Decorate a mode whose first argument is the network and whose signature has a
    keyword ``threads: int | None = None``: the call runs under :func:`torch_threads` of
    :func:`threads_for` (the mode itself does nothing with ``threads``)."""

    @functools.wraps(func)
    def wrapper(model: Any, *args: Any, **kwargs: Any) -> Any:
        with torch_threads(threads_for(model, kwargs.get("threads"))):
            return func(model, *args, **kwargs)

    return wrapper  # type: ignore[return-value]
