"""The learned region of a fuzzy inverse: where its inputs leave the FBF's domain.

An FBF model is fitted over ``input_range_`` (each input mapped onto the normalised
domain); outside it the basis still sums to one but the expansion is flat (the nearest
terms' consequents), so a controller driven outside gives an input that no longer
follows its features. :func:`excursions` finds the stretches where a feature is
outside; :class:`DomainEvent` records one, with its time and feature, and
:class:`DomainReporting` is what a controller implements for ``simulate`` to record them
(``SimResult.domain_events()``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["DOMAIN_TOLERANCE", "DomainEvent", "DomainReporting", "excursions", "feature_name"]

DOMAIN_TOLERANCE = 0.01
"""A feature counts as outside its model's range when it passes either end by more than
this fraction of the range's width (round-off at the ends is not an excursion)."""


@dataclass(frozen=True)
class DomainEvent:
    """One stretch where a learned inverse's input was outside its model's region.

    Attributes
    ----------
    t_start, t_end : float
        First and last sample outside.
    model : int
        The FBF model (plant input).
    feature : str
        The feature, e.g. ``"y0''"`` (output channel 0, second derivative).
    peak : float
        The value furthest outside.
    low, high : float
        The model's ``input_range_`` for that feature.
    """

    t_start: float
    t_end: float
    model: int
    feature: str
    peak: float
    low: float
    high: float

    def to_dict(self) -> dict[str, Any]:
        """As JSON-able values."""
        return {k: (v if isinstance(v, str) else float(v)) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> DomainEvent:
        """From :meth:`to_dict`'s mapping.

        Parameters
        ----------
        d : mapping
            ``t_start``, ``t_end``, ``model``, ``feature``, ``peak``, ``low``, ``high``.

        Returns
        -------
        DomainEvent
        """
        return cls(
            float(d["t_start"]),
            float(d["t_end"]),
            int(d["model"]),
            str(d["feature"]),
            float(d["peak"]),
            float(d["low"]),
            float(d["high"]),
        )


@runtime_checkable
class DomainReporting(Protocol):
    """A controller that can say where its learned inverse left its region."""

    def domain_events(self, signals: Mapping[str, np.ndarray], t: np.ndarray) -> list[DomainEvent]:
        """Excursions over a run.

        Parameters
        ----------
        signals : mapping of str to numpy.ndarray
            The run's recorded signals (one row per sample k = 1 ... N).
        t : numpy.ndarray of shape (N,)
            The samples' times.

        Returns
        -------
        list of DomainEvent
        """
        ...


def feature_name(channel: int, level: int) -> str:
    """``"y<channel>"`` with ``level`` primes (the derivative level)."""
    return f"y{channel}" + "'" * level


def excursions(
    X: np.ndarray, low: np.ndarray, high: np.ndarray
) -> list[tuple[int, int, int, float]]:
    """Stretches of consecutive samples where a column of ``X`` is outside [low, high].

    Parameters
    ----------
    X : numpy.ndarray of shape (n_samples, n_features)
    low, high : numpy.ndarray of shape (n_features,)

    Returns
    -------
    list of (start, end, column, peak)
        ``start`` and ``end`` sample indices (inclusive), ordered by start; ``peak``
        the value of the column furthest outside in the stretch. A NaN is outside.
    """
    X = np.asarray(X, dtype=float)
    out: list[tuple[int, int, int, float]] = []
    if X.size == 0:
        return out
    with np.errstate(invalid="ignore"):
        beyond = np.maximum(low - X, X - high)
    outside = ~(beyond <= 0)
    for col in range(X.shape[1]):
        flags = np.concatenate([[False], outside[:, col], [False]])
        edges = np.flatnonzero(np.diff(flags.astype(np.int8)))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            seg = beyond[a:b, col]
            i = a + int(np.nanargmax(seg)) if np.any(np.isfinite(seg)) else a
            out.append((int(a), int(b - 1), col, float(X[i, col])))
    out.sort(key=lambda e: (e[0], e[2]))
    return out
