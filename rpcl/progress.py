"""Progress of long work on stderr: a ``rich`` bar on a terminal, plain lines otherwise.

One helper for every long loop of the ``rpcl`` command (an evaluation's control steps, a
video's frames); ``rpcl bench`` (``benchmarks/progress.py``) shares its time format. Work
that ends within ``after_s`` seconds shows nothing. The time left is extrapolated from the
rate of the work since its first unit was done (the first one carries the setup: building a
batch of 1000 simulator copies, compiling); before a second update there is nothing to go
on, and the line says so instead of printing a number.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from types import TracebackType
from typing import TextIO

NO_ESTIMATE = "not known yet"
SHOW_AFTER_S = 3.0  # work shorter than this shows no progress
LINE_EVERY_S = 15.0  # interval of the plain lines (not on a terminal)


def format_duration(seconds: float | None) -> str:
    """``h:mm:ss`` (or ``m:ss``) of a duration; ``"?"`` for ``None`` or NaN."""
    if seconds is None or seconds != seconds:
        return "?"
    seconds = int(max(0, seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def remaining_s(elapsed: float, completed: float, total: float) -> float | None:
    """Time left at the rate so far: ``elapsed / completed * (total - completed)``; ``None``
    before anything is completed (nothing to go on)."""
    if completed <= 0:
        return None
    return elapsed / completed * max(0.0, total - completed)


class Progress:
    """Progress of ``total`` units of work, shown once it has run ``after_s`` seconds.

    On a terminal, a ``rich.progress`` bar on ``stream`` (as ``rpcl bench`` shows); otherwise
    a plain line every ``every_s`` seconds. Use as a context manager and call
    :meth:`update` as work completes.

    Parameters
    ----------
    description
        What is running, e.g. ``"eval mpc on cartpole"``.
    total
        Units of work in all.
    unit
        Their name, e.g. ``"steps"``.
    after_s, every_s
        Delay before anything is shown; interval between plain lines (default:
        ``SHOW_AFTER_S``, ``LINE_EVERY_S``).
    stream
        Where to write (default: stderr).
    clock
        The time source (seconds), for tests.
    """

    def __init__(
        self,
        description: str,
        total: int,
        *,
        unit: str = "steps",
        after_s: float | None = None,
        every_s: float | None = None,
        stream: TextIO | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.description, self.total, self.unit = description, total, unit
        self.after_s = SHOW_AFTER_S if after_s is None else after_s
        self.every_s = LINE_EVERY_S if every_s is None else every_s
        self.stream = sys.stderr if stream is None else stream
        self.clock = clock
        self.start = clock()
        self.completed = 0
        self.note = ""
        self.shown = False
        self._last_line: float | None = None
        self._first: tuple[float, int] | None = None  # (time, units) of the first update
        self._bar = None
        self._bar_task = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close(finished=kind is None)

    def elapsed(self) -> float:
        return self.clock() - self.start

    def line(self) -> str:
        """The plain progress line: done, elapsed and time left (or that it is not known)."""
        left = None
        if self._first is not None:
            t0, c0 = self._first
            left = remaining_s(self.clock() - t0, self.completed - c0, self.total - c0)
        estimate = NO_ESTIMATE if left is None else f"~{format_duration(left)}"
        note = f"; {self.note}" if self.note else ""
        return (
            f"{self.description}: {self.completed}/{self.total} {self.unit}{note}; elapsed "
            f"{format_duration(self.elapsed())}, remaining {estimate}"
        )

    def update(self, completed: int, note: str = "") -> None:
        """Record ``completed`` units done so far (and a note shown beside them)."""
        if self._first is None:
            self._first = (self.clock(), completed)
        self.completed, self.note = completed, note
        elapsed = self.elapsed()
        if not self.shown:
            if elapsed < self.after_s:
                return
            self.shown = True
            if self.stream.isatty():
                self._start_bar()
        if self._bar is not None:
            self._bar.update(self._bar_task, completed=completed, note=note)
        elif self._last_line is None or elapsed - self._last_line >= self.every_s:
            self._last_line = elapsed
            print(self.line(), file=self.stream, flush=True)

    def close(self, finished: bool = True) -> None:
        """Stop the bar; a progress already shown ends with its last line."""
        if self._bar is not None:
            self._bar.stop()
            self._bar = None
        if self.shown and finished:
            print(self.line(), file=self.stream, flush=True)
        self.shown = False

    def _start_bar(self) -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )
        from rich.progress import Progress as RichProgress

        self._bar = RichProgress(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn(self.unit),
            TimeElapsedColumn(),
            TimeRemainingColumn(),
            TextColumn("{task.fields[note]}"),
            console=Console(file=self.stream),
            refresh_per_second=2,
            transient=True,
        )
        self._bar_task = self._bar.add_task(self.description, total=self.total, note=self.note)
        self._bar.start()
