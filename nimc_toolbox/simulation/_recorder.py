"""The runner's recorder (like filterpy's ``Saver``): blocks hold state, the recorder history."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["Recorder"]


class Recorder:
    """Collects a block's per-step signals and stacks them into arrays at the end.

    Each call of :meth:`record` takes the mapping a block's ``signals()`` returned for
    one step; keys may differ between steps (a key missing at some steps is dropped
    from the result, so every array has one row per recorded step).
    """

    def __init__(self) -> None:
        self._rows: list[Mapping[str, Any]] = []

    def record(self, signals: Mapping[str, Any]) -> None:
        """Keep one step's signals (the mapping is stored, not copied).

        Parameters
        ----------
        signals : mapping of str to array or float
            What the block's ``signals()`` returned for this step.
        """
        self._rows.append(signals)

    def __len__(self) -> int:
        return len(self._rows)

    def arrays(self, n: int | None = None) -> dict[str, np.ndarray]:
        """The first ``n`` recorded steps (default all) as arrays with one row per step.

        Parameters
        ----------
        n : int, optional
            Number of steps from the first; default all.

        Returns
        -------
        dict of str to numpy.ndarray
            ``{key: array of shape (n, ...)}`` for every key present at every step.
        """
        rows = self._rows if n is None else self._rows[:n]
        if not rows:
            return {}
        keys = set(rows[0])
        for row in rows[1:]:
            keys &= set(row)
        return {k: np.array([row[k] for row in rows]) for k in rows[0] if k in keys}
