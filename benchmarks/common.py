"""Helpers shared by the benchmark scripts: best-of timing, the tracking check, the table."""

from __future__ import annotations

import timeit
from collections.abc import Callable, Iterable
from typing import Any


class NotTrackingError(RuntimeError):
    """A benchmark's run did not track: its time would describe a failed run."""


def best(stmt: Callable[[], object], number: int, repeat: int = 5) -> float:
    """Seconds per call, best of ``repeat`` runs of ``number`` calls."""
    return min(timeit.repeat(stmt, number=number, repeat=repeat)) / number


def check_tracking(result: Any, what: str) -> Any:
    """Return ``result`` (a SimResult) if its verdict is tracking, else raise.

    Every benchmark that times a closed-loop run passes the run through this before it
    reports a time, so no figure describes a run in which the plant fell over.

    Raises
    ------
    NotTrackingError
        Naming the benchmark row, the verdict and its reason, and the MSE.
    """
    verdict = result.verdict
    if verdict.kind.value != "tracking":
        raise NotTrackingError(
            f"{what}: the run's verdict is {verdict.kind.value!r} ({verdict.reason}; MSE "
            f"{list(map(float, result.mse))}): no time is reported for a run that does not track"
        )
    return result


def print_table(rows: Iterable[tuple[str, float, str, str]]) -> None:
    """Print (what, value, unit, goal) rows as the Markdown table the README records."""
    print("| what | measured | unit | goal |\n| --- | ---: | --- | --- |")
    for name, value, unit, goal in rows:
        print(f"| {name} | {value:.3g} | {unit} | {goal} |")
