"""Stopping long work on a signal: Ctrl-C (SIGINT) and SIGTERM (``kill``, a batch
scheduler's time limit) end a command the same way, with exit status 128 + the signal.

Every ``rpcl`` command turns SIGTERM into the ``KeyboardInterrupt`` Ctrl-C raises
(:func:`sigterm_as_interrupt`), so the same clean-up runs (``rpcl bench`` ends its session
as interrupted; no half-written file stays). ``rpcl train`` goes further
(:func:`graceful_stop`): it stops at the end of the current episode, after its checkpoint.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any


class Interrupted(KeyboardInterrupt):
    """Work stopped on a signal. ``exit_code`` is the shell's 128 + signal number (130 for
    SIGINT, 143 for SIGTERM); ``checkpointed`` says whether a checkpoint was written."""

    def __init__(self, signum: int, where: str = "", checkpointed: bool = False) -> None:
        super().__init__(" ".join(filter(None, [signal.Signals(signum).name, where])))
        self.exit_code = 128 + signum
        self.checkpointed = checkpointed


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises :class:`Interrupted` as Ctrl-C raises
    ``KeyboardInterrupt``. Outside the main thread (no handlers there) nothing changes."""
    if not _in_main_thread():
        yield
        return

    def on_sigterm(signum: int, frame: Any) -> None:
        raise Interrupted(signum)

    previous = signal.signal(signal.SIGTERM, on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


class StopRequest:
    """Set by :func:`graceful_stop` when a stop signal arrives; read at each episode's end."""

    signum: int | None = None


@contextmanager
def graceful_stop() -> Iterator[StopRequest]:
    """Turn SIGINT (Ctrl-C) and SIGTERM (``kill``, a batch scheduler's stop) into a stop at
    the end of the current episode, with a checkpoint, so a resumed run loses nothing.

    A second signal stops at once, as Ctrl-C always does (the last periodic checkpoint is
    kept). A SIGINT the process was started ignoring (``nohup``, a shell's background job)
    stays ignored. Outside the main thread, where Python cannot install handlers, nothing
    changes.
    """
    stop = StopRequest()
    if not _in_main_thread():
        yield stop
        return
    signums = [signal.SIGTERM]
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:
        signums.append(signal.SIGINT)
    previous = {s: signal.getsignal(s) for s in signums}

    def on_signal(signum: int, frame: Any) -> None:
        if stop.signum is not None:
            raise Interrupted(signum, "(second signal)")
        stop.signum = signum
        print(
            f"\n{signal.Signals(signum).name}: stopping at the end of this episode, with a "
            "checkpoint (send it again to stop now)",
            file=sys.stderr,
            flush=True,
        )

    for s in signums:
        signal.signal(s, on_signal)
    try:
        yield stop
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
