"""Progress reports: a tqdm bar on a terminal, a short line every 30 s in a log.

:func:`progress_bar` wraps an iterable. On a terminal (stderr is a TTY) it is tqdm's bar;
elsewhere (a log file, CI, a notebook's captured stderr, ``make demo``) it is a
:class:`LogProgress`, which redraws nothing and writes one line such as
``fit[adam]: 1200/3000 epochs (40%), 31 s, about 46 s left, C=0.0123`` at most every
``interval`` seconds (30 by default), and a last one when work that printed ends. With
``enabled=False`` it is silent either way.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterable, Iterator
from typing import IO, Any, TypeVar

from tqdm.auto import tqdm

__all__ = ["INTERVAL_S", "LogProgress", "progress_bar"]

_T = TypeVar("_T")

#: Seconds between two progress lines in a log.
INTERVAL_S = 30.0


class LogProgress:
    """Progress for logs: one line to ``stream`` at most every ``interval`` seconds.

    It offers the part of tqdm's interface the toolkit uses: iteration, ``update``,
    ``set_postfix``, ``set_description`` and ``close``.
    """

    def __init__(
        self,
        iterable: Iterable[_T] | None = None,
        *,
        desc: str | None = None,
        total: int | None = None,
        initial: int = 0,
        unit: str = "it",
        interval: float = INTERVAL_S,
        stream: IO[str] | None = None,
        **_: Any,
    ) -> None:
        self.iterable = iterable
        self.desc = desc or ""
        if total is None and iterable is not None and hasattr(iterable, "__len__"):
            total = len(iterable) + initial  # type: ignore[arg-type]
        self.total = total
        self.n = self._start = initial
        self.unit = unit
        self.interval = float(interval)
        self.stream = stream
        self.postfix = ""
        self._t0 = self._last = time.monotonic()
        self._printed = False
        self._printed_n = -1
        self._closed = False

    def __iter__(self) -> Iterator[Any]:
        if self.iterable is None:
            return
        try:
            for item in self.iterable:
                yield item
                self.update()
        finally:
            self.close()

    def __enter__(self) -> LogProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def update(self, n: int = 1) -> None:
        """Count ``n`` more items; write a line when ``interval`` has passed."""
        self.n += n
        now = time.monotonic()
        if now - self._last >= self.interval:
            self._write(now)

    def set_postfix(self, **values: Any) -> None:
        """Values shown after the count, e.g. ``C=0.0123``."""
        self.postfix = ", ".join(f"{k}={v}" for k, v in values.items())

    def set_description(self, desc: str) -> None:
        self.desc = desc

    def line(self, now: float | None = None) -> str:
        """The progress line as of ``now``."""
        now = time.monotonic() if now is None else now
        elapsed = now - self._t0
        parts = [f"{self.n}/{self.total}" if self.total else f"{self.n}", self.unit]
        text = " ".join(parts)
        if self.total:
            text += f" ({100 * self.n / self.total:.0f}%)"
        text += f", {elapsed:.0f} s"
        done = self.n - self._start
        if self.total and 0 < done and self.n < self.total:
            left = elapsed / done * (self.total - self.n)
            text += f", about {left:.0f} s left"
        if self.postfix:
            text += f", {self.postfix}"
        return f"{self.desc}: {text}" if self.desc else text

    def _write(self, now: float) -> None:
        stream = self.stream or sys.stderr
        print(self.line(now), file=stream, flush=True)
        self._last = now
        self._printed = True
        self._printed_n = self.n

    def close(self) -> None:
        """Write a last line if this report printed anything (and was not closed yet)."""
        if self._closed:
            return
        self._closed = True
        if self._printed and self._printed_n != self.n:
            self._write(time.monotonic())


def _is_terminal() -> bool:
    isatty = getattr(sys.stderr, "isatty", None)
    return bool(isatty and isatty())


def progress_bar(
    iterable: Iterable[_T], *, enabled: bool = True, **kwargs: Any
) -> tqdm | LogProgress:
    """A progress report over ``iterable``: tqdm's bar on a terminal, a
    :class:`LogProgress` line every 30 s elsewhere, nothing when ``enabled`` is false.

    :param kwargs: tqdm's keywords (``desc``, ``total``, ``initial``, ``unit``, ...);
        ``interval`` sets a log's seconds between lines.
    """
    interval = kwargs.pop("interval", INTERVAL_S)
    if not enabled:
        return tqdm(iterable, disable=True, **kwargs)
    if _is_terminal():
        kwargs.setdefault("leave", False)
        return tqdm(iterable, **kwargs)
    return LogProgress(iterable, interval=interval, **kwargs)
