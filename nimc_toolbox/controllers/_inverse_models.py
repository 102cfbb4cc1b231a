"""Inverse models (the controller C of Fig. 3.4): the exact one derived from a CasADi plant."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from .._validation import check_finite_scalar
from ..exceptions import InvalidParameterError, NotCompilableError
from ..plants import Plant, PlantInverse

__all__ = ["RELATIVE_AUTHORITY", "ExactInverse", "nominal_authority"]

RELATIVE_AUTHORITY = 1e-3
"""Default loss-of-authority threshold, relative to the plant's authority over its
operating range (:func:`nominal_authority`)."""


def nominal_authority(plant: Plant, inverse: PlantInverse) -> float:
    """The largest authority |det df/du| / |det df/dy^(n)| at rest over the operating range.

    Evaluated with all derivatives zero at the low end, the middle and the high end of
    every output's ``operating_range`` (points where no equilibrium exists are skipped).

    Parameters
    ----------
    plant : Plant
        The plant.
    inverse : PlantInverse
        Its exact inverse, whose ``function`` gives the authority.

    Returns
    -------
    float
        0.0 when the inputs have no authority at any of those points.
    """
    lo, hi = np.array(plant.operating_range, dtype=float).T
    best = 0.0
    for level in (lo, 0.5 * (lo + hi), hi):
        D = np.zeros((plant.n_outputs, plant.order + 1))
        D[:, 0] = level
        d = D.T.reshape(-1, 1)
        try:
            _, authority = inverse.function(d, plant.p)
        except RuntimeError:  # e.g. no root of a non-affine residual there
            continue
        value = float(np.asarray(authority).ravel()[0])
        if math.isfinite(value):
            best = max(best, value)
    return best


class ExactInverse:
    """The plant's exact inverse u = phi(y, y', ..., y^(n)) as an :class:`InverseModel`.

    Parameters
    ----------
    plant : Plant
        The model the inverse is derived from. Use a plant with other parameters than
        the simulated one to study mismatch (the controller *designed* for one plant,
        run on another).
    scale : float, default 1.0
        Multiplies the inverse's output: ``scale < 1`` under-estimates the input the
        plant needs, ``scale > 1`` over-estimates it (the rho of eq 3.26's inner loop).
    authority_threshold : float, optional
        Where the inputs' authority |det df/du| / |det df/dy^(n)| falls below it, the
        inverse raises :class:`~nimc_toolbox.exceptions.NotInvertibleError` instead of
        commanding an input that grows like 1/authority (a run then ends there, with the
        time and the point recorded). Default ``RELATIVE_AUTHORITY`` (1e-3) times the
        plant's :func:`nominal_authority`, and never below the plant inverse's own
        singularity threshold.

    Attributes
    ----------
    threshold : float
        The authority threshold in use.
    """

    def __init__(
        self, plant: Plant, scale: float = 1.0, *, authority_threshold: float | None = None
    ) -> None:
        if not isinstance(plant, Plant):
            raise InvalidParameterError(f"plant must be a Plant, got {type(plant).__name__}")
        self.plant = plant
        self.scale = check_finite_scalar(scale, "scale")
        if self.scale == 0.0:
            raise InvalidParameterError("scale must be non-zero, got 0.0")
        self.n_outputs = plant.n_outputs
        self.order = plant.order
        self._phi = PlantInverse(plant)
        floor = self._phi.threshold
        if authority_threshold is None:
            nominal = nominal_authority(plant, self._phi)
            self.threshold = max(floor, RELATIVE_AUTHORITY * nominal)
        else:
            value = check_finite_scalar(authority_threshold, "authority_threshold")
            if value < 0:
                raise InvalidParameterError(f"authority_threshold must be >= 0, got {value!r}")
            self.threshold = max(floor, value)
        self._phi.threshold = self.threshold

    @property
    def operating_range(self) -> tuple[tuple[float, float], ...]:
        """The plant's operating range, one (low, high) per output."""
        return self.plant.operating_range

    def __call__(self, D: np.ndarray) -> np.ndarray:
        """Compute the input u = scale * phi(D) for one derivative array.

        Parameters
        ----------
        D : numpy.ndarray of shape (q, n + 1)
            Row j is (y_j, y_j', ..., y_j^(n)).

        Returns
        -------
        numpy.ndarray of shape (q,)

        Raises
        ------
        NotInvertibleError
            Where the inputs' authority is below :attr:`threshold`, or no input inside
            the plant's ``input_range`` solves the residual.
        """
        u = self._phi(D)
        return u * self.scale if self.scale != 1.0 else u

    def casadi_function(self) -> ca.Function:
        """The inverse as a CasADi function (the compiled loop, C export).

        Returns
        -------
        casadi.Function
            ``exact_inverse(D) -> (u, fault)``: D of shape (q, n + 1), u (q,), fault 1
            where the call would raise :class:`~nimc_toolbox.exceptions.NotInvertibleError`
            (authority below :attr:`threshold`, or a non-finite input), else 0.

        Raises
        ------
        NotCompilableError
            For a plant that is not affine in u (its inverse is a multi-start Newton
            search with a range check, which has no fixed symbolic form).
        """
        if not self._phi.affine:
            raise NotCompilableError(
                f"the exact inverse of {self.plant.name} solves f = 0 by a multi-start "
                "Newton search (f is not affine in u); it has no symbolic step"
            )
        q, n = self.n_outputs, self.order
        D = ca.SX.sym("D", q, n + 1)
        u, authority = self._phi.function(ca.vec(D), ca.DM(self.plant.p))
        if self.scale != 1.0:
            u = u * self.scale
        bad = ca.logic_not(authority >= self.threshold)
        for j in range(q):
            bad = ca.logic_or(bad, ca.logic_not(u[j] - u[j] == 0))
        return ca.Function("exact_inverse", [D], [u, ca.if_else(bad, 1, 0)], ["D"], ["u", "fault"])

    def __repr__(self) -> str:
        extra = f", scale={self.scale:g}" if self.scale != 1.0 else ""
        return f"ExactInverse({self.plant.name}, {self.plant.values}{extra})"
