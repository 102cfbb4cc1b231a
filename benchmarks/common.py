"""Helpers shared by the benchmark scripts: best-of timing and the Markdown table."""

from __future__ import annotations

import timeit
from collections.abc import Callable, Iterable


def best(stmt: Callable[[], object], number: int, repeat: int = 5) -> float:
    """Seconds per call, best of ``repeat`` runs of ``number`` calls."""
    return min(timeit.repeat(stmt, number=number, repeat=repeat)) / number


def print_table(rows: Iterable[tuple[str, float, str, str]]) -> None:
    """Print (what, value, unit, goal) rows as the Markdown table the README records."""
    print("| what | measured | unit | goal |\n| --- | ---: | --- | --- |")
    for name, value, unit, goal in rows:
        print(f"| {name} | {value:.3g} | {unit} | {goal} |")
