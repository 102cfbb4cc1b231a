"""The small interfaces that make blocks interchangeable (as do-mpc's ``make_step``).

* An :class:`InverseModel` maps a derivative array ``D`` (shape (q, n + 1): row j is
  (y_j, y_j', ..., y_j^(n))) to the plant input u (shape (q,)): the controller C of the
  NIMC structure. :class:`~nimc_toolbox.controllers.ExactInverse` and
  :class:`~nimc_toolbox.controllers.FuzzyInverse` implement it; an
  :class:`AdaptiveInverse` can also be adapted on line by recursive least squares.
* A :class:`Controller` is reset with the sampling period and the initial outputs, then
  called once per sample with r_k and the last measured outputs y_{k-1} (sample k at
  t_k = k dt; the plant holds u_k over (t_{k-1}, t_k]).
* Two optional capabilities the runner looks for: a :class:`ReferenceShaping`
  controller tells the runner the desired response y_d = F(r) it is judged by, and an
  :class:`Instrumented` block returns the internal signals of its last step, which the
  runner's recorder stores (blocks hold state, never history).
* An :class:`AdaptationLaw` is what :class:`~nimc_toolbox.controllers.NIMC` calls around
  every step to adapt its gain ``a`` and its inverse (§3.8's strategy is the first one,
  :class:`~nimc_toolbox.controllers.AdaptiveStrategy`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = [
    "AdaptationContext",
    "AdaptationLaw",
    "AdaptiveInverse",
    "Compilable",
    "Controller",
    "CovarianceReset",
    "Instrumented",
    "InverseModel",
    "ReferenceShaping",
    "input_bounds",
    "operating_span",
]


@runtime_checkable
class InverseModel(Protocol):
    """u = C(D): an exact or learned inverse of the plant (eq 3.8, 3.26)."""

    n_outputs: int
    """q, the number of plant outputs (and inputs)."""
    order: int
    """n, the highest output derivative the model takes."""

    def __call__(self, D: np.ndarray) -> np.ndarray:
        """Compute the plant input for a derivative array.

        Parameters
        ----------
        D : numpy.ndarray of shape (q, n + 1)
            Row j is (y_j, y_j', ..., y_j^(n)).

        Returns
        -------
        numpy.ndarray of shape (q,)
            The input u.
        """
        ...


@runtime_checkable
class AdaptiveInverse(InverseModel, Protocol):
    """An inverse that recursive least squares can adapt on line (eq 2.51).

    An adaptive inverse may also offer ``reset_covariance(value)`` (set the RLS
    covariance to ``value * I``), which the adaptation laws call when configured to.
    """

    def update(self, D: np.ndarray, u: np.ndarray, lam: float | None = None) -> bool:
        """Take one RLS step towards input ``u`` at ``D``.

        Parameters
        ----------
        D : numpy.ndarray of shape (q, n + 1)
            Derivative array the input belongs to.
        u : numpy.ndarray of shape (q,)
            The input the inverse should have given at ``D``.
        lam : float, optional
            Forgetting factor in (0, 1]; default the inverse's own.

        Returns
        -------
        bool
            True if the RLS wind-up safeguard acted.
        """
        ...


@runtime_checkable
class CovarianceReset(Protocol):
    """An adaptive inverse whose RLS covariance can be reset."""

    def reset_covariance(self, value: float) -> None:
        """Set the RLS covariance to ``value * I`` (a covariance reset).

        Parameters
        ----------
        value : float
            The new covariance's diagonal, > 0.
        """
        ...


@runtime_checkable
class Controller(Protocol):
    """A discrete controller run by :func:`~nimc_toolbox.simulate`."""

    def reset(self, dt: float, y0: np.ndarray) -> None:
        """Start a run.

        Parameters
        ----------
        dt : float
            Sampling period (s).
        y0 : numpy.ndarray of shape (q,)
            Initial outputs.
        """
        ...

    def step(self, r: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Compute the input u_k from the reference r_k and the last outputs y_{k-1}.

        Parameters
        ----------
        r : numpy.ndarray of shape (q,)
            Reference r_k.
        y : numpy.ndarray of shape (q,)
            Last measured outputs y_{k-1}.

        Returns
        -------
        numpy.ndarray of shape (q,)
            The input u_k.
        """
        ...


@runtime_checkable
class ReferenceShaping(Protocol):
    """A controller that is asked to follow a shaped reference y_d = F(r)."""

    def desired_output(self, r: np.ndarray, y0: np.ndarray) -> np.ndarray:
        """The desired response to ``r`` from rest at ``y0``.

        Row 0 is ``y0``; row k is F applied to r_1 ... r_k, computed with a fresh copy
        of the controller's discretised filter, so it does not disturb a run.

        Parameters
        ----------
        r : numpy.ndarray of shape (N + 1, q)
            The reference on the run's time grid (row 0 is not used).
        y0 : numpy.ndarray of shape (q,)
            The outputs at rest at the start.

        Returns
        -------
        numpy.ndarray of shape (N + 1, q)
            y_d.
        """
        ...


@runtime_checkable
class Instrumented(Protocol):
    """A block that reports the internal signals of its last step."""

    def signals(self) -> Mapping[str, Any]:
        """Signals of the last step (arrays or floats), e.g. ``{"v": ..., "e": ...}``.

        The values must not be modified by the block afterwards (return fresh arrays);
        the recorder keeps references to them.
        """
        ...


@runtime_checkable
class Compilable(Protocol):
    """A controller whose step has a symbolic (CasADi) form: the compiled loop, C export.

    After ``reset(dt, y0)``, :meth:`casadi_step` returns the step as one CasADi function
    of (state, r_k, y_{k-1}) (:class:`~nimc_toolbox.controllers.StepFunction`), starting
    from the state ``reset`` left. A configuration without a symbolic form raises
    :class:`~nimc_toolbox.exceptions.NotCompilableError`, and the runner falls back to
    the Python loop (``engine="auto"``). An optional property ``compile_by_default``
    (default True) tells ``engine="auto"`` to keep the Python loop for a controller whose
    compiled step is slower.
    """

    def casadi_step(self) -> Any:
        """Return this controller's step as a ``StepFunction``.

        Returns
        -------
        StepFunction
            The step after the last ``reset``.

        Raises
        ------
        NotCompilableError
            If this configuration has no symbolic form.
        """
        ...


@dataclass(frozen=True)
class AdaptationContext:
    """What an adaptation law is told at the start of a run.

    Attributes
    ----------
    dt : float
        Sampling period (s).
    y0 : numpy.ndarray of shape (q,)
        Initial outputs.
    inverse : InverseModel
        The inverse the law may adapt (the controller's own working copy).
    order : int
        Plant order n.
    formulation : str
        The NIMC formulation ("robust" or "dissertation"): which features fed the inverse.
    a0 : float
        The controller's nominal feedback gain ``a``.
    pair_smoothing : int, default 0
        Extra samples on each side of the learning pairs' window (robust formulation):
        their derivatives are then a Savitzky–Golay fit, lagging this many samples more
        (:class:`~nimc_toolbox.controllers._learning.LearningPairs`).
    output_span : numpy.ndarray of shape (q,) or None
        Width of the loop's operating range per output (the inverse's
        ``operating_range``), the unit of relative thresholds; None if unknown.
    filter_speed : float or None
        The reference filter's fastest pole (1 / time unit), the scale of the
        "filter" learning pairs' speed; None if unknown.
    noise_sd : numpy.ndarray of shape (q,) or None
        The sensor's noise sd the controller was given (output units); None: not given.
    input_range : numpy.ndarray of shape (q, 2) or None
        The plant's input range the inverse states (:func:`input_bounds`); None: unknown
        or unbounded.
    """

    dt: float
    y0: np.ndarray
    inverse: InverseModel
    order: int
    formulation: str
    a0: float = 1.0
    pair_smoothing: int = 0
    output_span: np.ndarray | None = None
    filter_speed: float | None = None
    noise_sd: np.ndarray | None = None
    input_range: np.ndarray | None = None


@runtime_checkable
class AdaptationLaw(Protocol):
    """An on-line adaptation law that :class:`~nimc_toolbox.controllers.NIMC` calls.

    Per sample k the controller calls :meth:`before_step` with the feedback signal
    d_{k-1} and the measured outputs y_{k-1} (the law returns the gain ``a`` to use for
    e_k = r_k - a d_{k-1}), then :meth:`after_step` with e_k, the input u_k the plant
    is given (after the controller's input limits) and whether a limit acted. The law
    adapts ``context.inverse`` itself (e.g. by calling its ``update``); it should not
    learn from saturated inputs (the inverse did not produce them).
    """

    def reset(self, context: AdaptationContext) -> None:
        """Start a run.

        Parameters
        ----------
        context : AdaptationContext
            The run's sampling period, initial outputs and the inverse to adapt.
        """
        ...

    def before_step(self, k: int, d: np.ndarray, y: np.ndarray) -> float:
        """Observe d_{k-1} and y_{k-1}, adapt, and return the gain ``a`` for sample k.

        Parameters
        ----------
        k : int
            The sample number, from 1.
        d : numpy.ndarray of shape (q,)
            Feedback signal d_{k-1}.
        y : numpy.ndarray of shape (q,)
            Measured outputs y_{k-1}.

        Returns
        -------
        float
            The gain ``a`` of e_k = r_k - a d_{k-1}.
        """
        ...

    def after_step(self, e: np.ndarray, u: np.ndarray, saturated: bool) -> None:
        """Record the filter input e_k, the applied input u_k and whether it was limited.

        Parameters
        ----------
        e : numpy.ndarray of shape (q,)
            Filter input e_k.
        u : numpy.ndarray of shape (q,)
            The input the plant is given (after the controller's limits).
        saturated : bool
            Whether a limit changed the inverse's input.
        """
        ...

    def signals(self) -> Mapping[str, Any]:
        """Signals of the last sample (e.g. ``pcf``, ``adapting``, ``event_mask``)."""
        ...

    @property
    def events(self) -> Sequence[Any]:
        """The decisions of the current run, in order."""
        ...


def operating_span(inverse: object) -> np.ndarray | None:
    """Width of the operating range an inverse states (``operating_range``), or None.

    Parameters
    ----------
    inverse : object
        An inverse model; :class:`~nimc_toolbox.controllers.ExactInverse` states its
        plant's range, an identified :class:`~nimc_toolbox.controllers.FuzzyInverse`
        the one it was identified for.

    Returns
    -------
    numpy.ndarray of shape (q,) or None
    """
    rng = getattr(inverse, "operating_range", None)
    if rng is None:
        return None
    pairs = np.asarray(rng, dtype=float).reshape(-1, 2)
    return pairs[:, 1] - pairs[:, 0]


def input_bounds(inverse: object) -> np.ndarray | None:
    """The plant's input range an inverse states (``input_range``), or None.

    Parameters
    ----------
    inverse : object
        An inverse model: an identified :class:`~nimc_toolbox.controllers.FuzzyInverse`
        states its plant's ``input_range``, an inverse on a plant (``inverse.plant``,
        e.g. :class:`~nimc_toolbox.controllers.ExactInverse`) the plant's.

    Returns
    -------
    numpy.ndarray of shape (p, 2) or None
        (low, high) per input; None when nothing is stated or every bound is infinite.
    """
    rng = getattr(inverse, "input_range", None)
    if rng is None:
        rng = getattr(getattr(inverse, "plant", None), "input_range", None)
    if rng is None:
        return None
    pairs = np.asarray(rng, dtype=float).reshape(-1, 2)
    return pairs if np.any(np.isfinite(pairs)) else None
