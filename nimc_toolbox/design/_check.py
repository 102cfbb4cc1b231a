"""Closed-loop validation of an identified inverse on a held-out reference.

The fuzzy NIMC and (where the plant's exact inverse can be built) the exact-inverse
NIMC run on the identification plant with the same filter, limits, dt and integrator,
on random steps over the plant's *operating range* drawn with another seed than the
training data. Errors are normalised by the operating span: nMSE = MSE / span^2 (the
worst output). The model passes when it stays within ``ratio`` times the exact
inverse's nMSE or below ``floor``, and neither diverges nor leaves its region by more
than ``REGION_SPANS`` spans.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..controllers import NIMC, ExactInverse, InverseModel
from ..exceptions import NimcError
from ..filters import FilterSpec
from ..plants import Plant
from ..references import initial_state
from ..simulation import SimResult, simulate
from ._scales import alternating_steps

__all__ = ["REGION_SPANS", "Validation", "normalised_mse", "validate_inverse"]

REGION_SPANS = 10.0
"""A validation run whose output leaves the operating range by this many spans counts
as diverged (it is also stopped there)."""


@dataclass(frozen=True)
class Validation:
    """The result of :func:`validate_inverse`.

    Attributes
    ----------
    nmse : float
        Worst-output MSE / span^2 of the fuzzy NIMC (``inf`` if it diverged).
    exact_nmse : float or None
        The same for the exact-inverse NIMC (None: no exact inverse could run).
    passed : bool
    diverged : bool
    cause : str
        Why it diverged (empty otherwise).
    tolerance : float
        The nMSE it had to stay below.
    """

    nmse: float
    exact_nmse: float | None
    passed: bool
    diverged: bool
    cause: str
    tolerance: float


def normalised_mse(res: SimResult, span: np.ndarray) -> float:
    """Worst-output MSE over span^2 of a run (``inf`` if it diverged).

    Parameters
    ----------
    res : SimResult
    span : numpy.ndarray of shape (q,)

    Returns
    -------
    float
    """
    if res.diverged:
        return float("inf")
    return float(np.max(np.asarray(res.mse, dtype=float) / span**2))


def validate_inverse(
    plant: Plant,
    filter: FilterSpec,
    inverse: InverseModel,
    *,
    dt: float,
    hold: tuple[float, float],
    n_samples: int,
    formulation: str,
    integrator: str,
    u_limit: object,
    seed: int,
    ratio: float = 10.0,
    floor: float = 1e-4,
) -> Validation:
    """Run the fuzzy (and the exact) NIMC on a held-out reference (module docstring).

    Parameters
    ----------
    plant : Plant
        The identification plant.
    filter : FilterSpec
    inverse : InverseModel
        The identified inverse (not modified).
    dt : float
        Sampling period (s).
    hold : (float, float)
        Hold times of the reference steps (s).
    n_samples : int
        Length of the run.
    formulation, integrator : str
    u_limit : optional
        The input limits in force, as (low, high) pairs.
    seed : int
        Seed of the held-out steps.
    ratio, floor : float
        The pass rule: nMSE <= max(ratio * exact nMSE, floor).

    Returns
    -------
    Validation
    """
    op = np.asarray(plant.operating_range, dtype=float).reshape(plant.n_outputs, 2)
    mid, half = 0.5 * (op[:, 0] + op[:, 1]), 0.5 * (op[:, 1] - op[:, 0])
    span = 2.0 * half
    r = alternating_steps(mid, half, n_samples, hold, dt, seed)
    x0 = initial_state(plant, r[0])
    bound = float(np.max(np.abs(mid) + half + REGION_SPANS * span))

    def run(inv: InverseModel) -> SimResult:
        c = NIMC(filter, inv, formulation=formulation, u_limit=u_limit)
        return simulate(plant, c, r, dt, n_samples * dt, integrator, x0=x0, bound=bound)

    fuzzy = run(inverse)
    nmse = normalised_mse(fuzzy, span)
    try:
        exact: float | None = normalised_mse(run(ExactInverse(plant)), span)
    except NimcError:
        exact = None
    tol = floor if exact is None or not np.isfinite(exact) else max(ratio * exact, floor)
    return Validation(
        nmse=nmse,
        exact_nmse=exact,
        passed=bool(np.isfinite(nmse) and nmse <= tol),
        diverged=bool(fuzzy.diverged),
        cause=fuzzy.cause if fuzzy.diverged else "",
        tolerance=float(tol),
    )
