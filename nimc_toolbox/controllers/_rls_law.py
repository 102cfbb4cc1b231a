"""A second adaptation law: plain RLS while the feedback signal is large, ``a`` fixed.

It exists to compare against §3.8's strategy (which adds the stability criterion of
eq 3.33/3.34 and the a-hold) and to show that a law is a class implementing
:class:`~nimc_toolbox.controllers.AdaptationLaw`, with no change to
:class:`~nimc_toolbox.controllers.NIMC`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .._validation import check_finite_scalar
from ..exceptions import InvalidParameterError
from ._learning import LearningPairs
from ._protocols import AdaptationContext, AdaptiveInverse, CovarianceReset

__all__ = ["ContinuousRLS"]


class ContinuousRLS:
    """RLS with forgetting (eq 2.51) at every sample where max |d| > ``threshold``.

    Parameters
    ----------
    threshold : float, default 0.0
        Learn only while max_i |d_i| exceeds it (0: every sample).
    forgetting : float, default 0.995
        RLS forgetting factor, in (0, 1].
    covariance : float or None, default 1000.0
        Covariance reset ``covariance * I`` at the start of each run (None: keep).
    """

    def __init__(
        self, threshold: float = 0.0, forgetting: float = 0.995, covariance: float | None = 1000.0
    ) -> None:
        self.threshold = check_finite_scalar(threshold, "threshold")
        if self.threshold < 0:
            raise InvalidParameterError(f"threshold must be >= 0, got {threshold!r}")
        self.forgetting = check_finite_scalar(forgetting, "forgetting")
        if not 0.0 < self.forgetting <= 1.0:
            raise InvalidParameterError(f"forgetting must lie in (0, 1], got {forgetting!r}")
        if covariance is not None and not check_finite_scalar(covariance, "covariance") > 0:
            raise InvalidParameterError(f"covariance must be > 0 or None, got {covariance!r}")
        self.covariance = covariance
        self.n_updates = 0

    def reset(self, context: AdaptationContext) -> None:
        """Start a run (a covariance reset if configured).

        Parameters
        ----------
        context : AdaptationContext
            The run's sampling period, initial outputs and the inverse to adapt.

        Raises
        ------
        InvalidParameterError
            If the inverse cannot be adapted (it has no ``update``).
        """
        if not isinstance(context.inverse, AdaptiveInverse):
            raise InvalidParameterError(
                "ContinuousRLS needs an inverse with update(D, u, lam) "
                f"(e.g. FuzzyInverse), got {type(context.inverse).__name__}"
            )
        self.inverse = context.inverse
        self.a0 = context.a0
        self._pairs = LearningPairs(context.order, context.formulation, context.dt, context.y0)
        self._learning = False
        self.n_updates = 0
        if self.covariance is not None and isinstance(self.inverse, CovarianceReset):
            self.inverse.reset_covariance(self.covariance)

    def before_step(self, k: int, d: np.ndarray, y: np.ndarray) -> float:
        """Learn from the newest pair while max |d| > threshold; ``a`` stays nominal.

        Parameters
        ----------
        k : int
            The sample number, from 1 (not used by this law).
        d : numpy.ndarray of shape (q,)
            Feedback signal d_{k-1}.
        y : numpy.ndarray of shape (q,)
            Measured outputs y_{k-1}.

        Returns
        -------
        float
            The controller's nominal gain ``a``.
        """
        pair = self._pairs.add_output(y)
        self._learning = float(np.max(np.abs(d))) > self.threshold
        if self._learning and pair is not None:
            self.inverse.update(pair[0], pair[1], self.forgetting)
            self.n_updates += 1
        return self.a0

    def after_step(self, e: np.ndarray, u: np.ndarray, saturated: bool) -> None:
        """Keep u_k as a future learning target (unless a limit acted on it).

        Parameters
        ----------
        e : numpy.ndarray of shape (q,)
            Filter input e_k (not used by this law).
        u : numpy.ndarray of shape (q,)
            The input the plant is given.
        saturated : bool
            Whether a limit acted; then ``u`` is never learned from.
        """
        self._pairs.add_input(u, usable=not saturated)

    def signals(self) -> Mapping[str, Any]:
        """``adapting`` of the sample."""
        return {"adapting": self._learning}

    @property
    def events(self) -> list[Any]:
        """The decisions of the run: always empty (the law makes no discrete decisions)."""
        return []

    def __repr__(self) -> str:
        return f"ContinuousRLS(threshold={self.threshold:g}, forgetting={self.forgetting:g})"
