"""Linguistic labels for evenly spaced terms (NB ... PB), named as in §2.3.3 and §4.1.1."""

from __future__ import annotations

__all__ = ["term_labels"]

_NAMED = {
    1: ("ZE",),
    2: ("N", "P"),
    3: ("N", "ZE", "P"),
    5: ("NB", "NS", "ZE", "PS", "PB"),
    7: ("NB", "NM", "NS", "ZE", "PS", "PM", "PB"),
}


def term_labels(n: int) -> tuple[str, ...]:
    """Labels of ``n`` terms ordered from most negative to most positive.

    Parameters
    ----------
    n : int
        Number of terms, >= 1.

    Returns
    -------
    tuple of str
        ``("NB", "NS", "ZE", "PS", "PB")`` for 5, the 3 and 7 term sets likewise,
        ``("T1", ..., "Tn")`` for other counts.
    """
    return _NAMED.get(n, tuple(f"T{k + 1}" for k in range(n)))
