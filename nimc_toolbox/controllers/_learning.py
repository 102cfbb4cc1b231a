"""On-line learning pairs (Fig. 3.9, general learning): features that *did* produce an input.

While a loop runs, the input u_j applied on the hold interval (t_{j-1}, t_j] is known at
once, but the features that explain it (the realised output derivatives over that
interval, :func:`~nimc_toolbox.controllers._features.realized_weights`) need the measured
outputs up to ``lead`` samples after t_j. :class:`LearningPairs` keeps the short window
of outputs and inputs this needs and hands out the newest complete pair each sample.
"""

from __future__ import annotations

import numpy as np

from ..estimation import polynomial_weights
from ..exceptions import InvalidParameterError
from ._features import realized_weights

__all__ = ["LearningPairs"]


class LearningPairs:
    """A sliding window that turns measured outputs and applied inputs into (D, u) pairs.

    Parameters
    ----------
    order : int
        Plant order n.
    formulation : str
        "robust" (mid-interval derivatives, one sample of lead) or "dissertation"
        (backward differences, eq 3.26, no lead).
    dt : float
        Sampling period (s).
    y0 : numpy.ndarray of shape (q,)
        Initial outputs (the window starts filled with them).
    smoothing : int, default 0
        e > 0 (robust formulation only): the window grows by e samples on each side,
        y_{k-n-e} ... y_{k+1+e}, and the degree-(n+1) polynomial is fitted to it by
        least squares (a Savitzky–Golay window, evaluated at t_{k-1/2} as before), so
        noise on the measured outputs is averaged; each pair then comes e samples later.
    """

    def __init__(
        self, order: int, formulation: str, dt: float, y0: np.ndarray, smoothing: int = 0
    ) -> None:
        W, self.lead = realized_weights(order, formulation)
        if smoothing:
            if formulation != "robust":
                raise InvalidParameterError(
                    "smoothing of the learning pairs needs the robust formulation, "
                    f"got {formulation!r}"
                )
            e = int(smoothing)
            window = order + 2 + 2 * e
            # newest sample y_{k+1+e} is at +1.5 + e samples from t_{k-1/2}
            W = polynomial_weights(order + 1, window, order + 1, at=-(1.5 + e))
            self.lead = 1 + e
        self._W = W * (dt ** -np.arange(order + 1))[:, None]
        self._y = np.tile(np.asarray(y0, dtype=float), (W.shape[1], 1))  # oldest first
        self._u: list[np.ndarray | None] = []

    @property
    def weights(self) -> np.ndarray:
        """D^(i) = sum_s W[i, s] y_s: W of shape (n + 1, window), dt folded in (a copy)."""
        return self._W.copy()

    def noise_gains(self) -> np.ndarray:
        """Sd of each derivative of the pair per unit white noise on y: ||W_i||, (n + 1,)."""
        return np.linalg.norm(self._W, axis=1)

    @property
    def outputs(self) -> np.ndarray:
        """The window of measured outputs, oldest first, of shape (window, q) (a copy)."""
        return self._y.copy()

    @property
    def inputs(self) -> list[np.ndarray | None]:
        """The inputs kept for future pairs, oldest first (None: never learnt from)."""
        return list(self._u)

    def add_output(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Append the newest measured output y_{k-1}; return the newest complete pair.

        Parameters
        ----------
        y : numpy.ndarray of shape (q,)
            Measured outputs y_{k-1}.

        Returns
        -------
        (D, u) or None
            D of shape (q, n + 1) and the input u (shape (q,)) that acted on the newest
            interval whose output window is complete; None before there is one, or when
            that input was marked unusable (e.g. saturated).
        """
        buf = self._y
        buf[:-1] = buf[1:]
        buf[-1] = y
        j = len(self._u) - self.lead
        u = self._u[j - 1] if j >= 1 else None
        pair = ((self._W @ buf).T, u) if u is not None else None
        if len(self._u) > self.lead + 1:
            del self._u[0 : len(self._u) - self.lead - 1]
        return pair

    def add_input(self, u: np.ndarray, usable: bool = True) -> None:
        """Append the input u_k applied now.

        Parameters
        ----------
        u : numpy.ndarray of shape (q,)
            The input applied to the plant.
        usable : bool, default True
            False: never learn from this input (e.g. a limit acted on it).
        """
        self._u.append(u if usable else None)
