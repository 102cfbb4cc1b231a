"""Ctrl-C seen as Ctrl-C even where a library turns it into another exception.

A SIGINT that lands inside a CasADi call does not always come out of it as
``KeyboardInterrupt``: SWIG's wrapper can report it as ``NotImplementedError`` ("Wrong
number or type of arguments") or ``TypeError`` (measured in a user trial: 2 of 17
interrupts of ``nimc compare``). :func:`interrupt_watch` records that a SIGINT arrived
(and still raises ``KeyboardInterrupt`` as Python's own handler does), so ``nimc`` can
call the run interrupted whatever exception reached it.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import Any

__all__ = ["InterruptWatch", "interrupt_watch"]


class InterruptWatch:
    """Whether a SIGINT arrived while the watch was on (:attr:`seen`)."""

    def __init__(self) -> None:
        self.seen = False

    def handler(self, signum: int, frame: Any) -> None:
        """Record the interrupt, then do what Python's default handler does."""
        self.seen = True
        signal.default_int_handler(signum, frame)


@contextlib.contextmanager
def interrupt_watch() -> Iterator[InterruptWatch]:
    """Install :class:`InterruptWatch`'s handler for SIGINT for the block (main thread only).

    Where another handler is installed (an embedding application's) or this is not the
    main thread, nothing is installed and ``seen`` stays False.
    """
    watch = InterruptWatch()
    if threading.current_thread() is not threading.main_thread():
        yield watch
        return
    previous = signal.getsignal(signal.SIGINT)
    if previous is not signal.default_int_handler:
        yield watch
        return
    signal.signal(signal.SIGINT, watch.handler)
    try:
        yield watch
    finally:
        signal.signal(signal.SIGINT, previous)
