"""Solver chatter kept off the terminal: SUNDIALS and CasADi messages, collected.

CasADi routes the messages of its solvers through Python's ``sys.stderr`` (CVODES'
"At t = ..., mxstep steps taken before reaching tout.", "t + h = t on the next step",
CasADi's own ``WARNING(...)`` lines, the inputs it dumps when a call fails). Inside
:func:`solver_messages` those lines go to a list instead; every other line (warnings,
tracebacks) passes through unchanged once it is complete, and a progress bar's redraw
at once. The run that caused them keeps them (``SimResult.meta["solver_messages"]``),
and the ``nimc`` command prints one line saying how many there were.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any, TextIO

__all__ = ["SOLVER_LINE", "SolverLog", "solver_messages"]

SOLVER_LINE = re.compile(
    r"^(At t = |Internal t = |The above warning has been issued|\[(CVODES|IDAS|KINSOL)|"
    r"(CVODE|CVode|IDA|KINSOL)[A-Za-z]* |CasADi - .*WARNING|"
    r"Function \S+ \(0x[0-9a-f]+\)|(Input|Output) \d+ \([^)]*\): )"
)
"""A line that is solver chatter: SUNDIALS' message texts, CasADi's warnings and the
inputs CasADi dumps when a function call fails."""

MAX_LINE = 4096
"""A partial line longer than this is passed on without waiting for its end."""

MAX_KEPT = 200
"""Lines kept per log; the rest are counted (a failing integrator can repeat itself)."""


class SolverLog:
    """The solver lines collected inside one :func:`solver_messages` block.

    Attributes
    ----------
    lines : list of str
        The first :data:`MAX_KEPT` lines, in order.
    count : int
        How many lines there were.
    """

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.count = 0

    def add(self, line: str) -> None:
        self.count += 1
        if len(self.lines) < MAX_KEPT:
            self.lines.append(line)


class _Filter:
    """A text stream that diverts solver lines to a log and passes the rest on."""

    def __init__(self, target: TextIO, log: SolverLog) -> None:
        self._target = target
        self._log = log
        self._pending = ""

    def write(self, text: str) -> int:
        # CasADi writes a line in pieces ("Function ", "name", " (", ...): hold a line
        # until its end to judge it; a progress bar's "\r" redraw passes at once
        if "\r" in text and not self._pending:
            return self._target.write(text)
        self._pending += text
        while "\n" in self._pending:
            line, self._pending = self._pending.split("\n", 1)
            if SOLVER_LINE.match(line):
                self._log.add(line.strip())
            else:
                self._target.write(line + "\n")
        if len(self._pending) > MAX_LINE:
            self._target.write(self._pending)
            self._pending = ""
        return len(text)

    def close_pending(self) -> None:
        if self._pending:
            if SOLVER_LINE.match(self._pending):
                self._log.add(self._pending.strip())
            else:
                self._target.write(self._pending)
            self._pending = ""

    def flush(self) -> None:
        self._target.flush()

    def __getattr__(self, name: str) -> Any:  # isatty, encoding, fileno, ...
        return getattr(self._target, name)


@contextmanager
def solver_messages() -> Iterator[SolverLog]:
    """Collect solver chatter written to ``sys.stderr`` inside the block.

    Yields
    ------
    SolverLog
        Filled while the block runs.

    Notes
    -----
    ``sys.stderr`` is swapped for the block's duration; blocks nest (the innermost
    one collects). If other code replaced ``sys.stderr`` meanwhile, it is left as
    that code set it.
    """
    log = SolverLog()
    previous = sys.stderr
    stream = _Filter(previous, log)
    sys.stderr = stream  # type: ignore[assignment]
    try:
        yield log
    finally:
        stream.close_pending()
        if sys.stderr is stream:
            sys.stderr = previous
