"""Fair tuning of the baselines: minimise the same MSE against y_d that NIMC is judged by.

One documented, seeded routine for every plant: scipy's differential evolution over the
base-10 logarithms of the gains (PID: Kp, Ki, Kd; PID-FLC of PID type: Ke, Kd, Ku, Ki;
one set per output channel), on the given (nominal) plant, reference and horizon,
advanced with ``rk`` by default (the fast ZOH integrator; it agrees with cvodes to 1e-6
on the dissertation's plants). The cost is log10 of the worst channel's MSE of y against
y_d = F(r); a run that diverges costs 10. The baselines are given one piece of plant
knowledge: the sign of each input's gain at the start of the run
(:func:`input_gain_sign`), by which their positive gains are multiplied.

The dissertation's plants are tuned by
:func:`nimc_toolbox.experiments.tune_seed_baseline` (their filter and reference), and
the gains it found ship with the package.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import differential_evolution

from .._validation import check_int
from ..controllers import PID, PIDFLC
from ..exceptions import InvalidParameterError
from ..filters import FilterSpec
from ..plants import Plant
from ..references import initial_state
from ..simulation import simulate

__all__ = [
    "BOUNDS",
    "TuningResult",
    "baseline",
    "evaluate_baseline",
    "input_gain_sign",
    "tune_baseline",
]

BOUNDS = {
    "pid": {"kp": (-2.0, 4.0), "ki": (-3.0, 4.0), "kd": (-3.0, 3.0)},
    "pidflc": {"ke": (-2.0, 3.0), "kd": (-3.0, 2.0), "ku": (-2.0, 4.0), "ki": (-2.0, 4.0)},
}
"""log10 bounds of each gain."""

Reference = str | np.ndarray | Callable[[float], Any]


@dataclass(frozen=True)
class TuningResult:
    """Outcome of :func:`tune_baseline`.

    Attributes
    ----------
    kind : str
        "pid" or "pidflc".
    plant : str
        The plant's name.
    gains : dict of str to list of float
        Positive gains per channel (multiplied by :func:`input_gain_sign` when used).
    mse : list of float
        MSE per channel of the tuned controller on the tuning run.
    evaluations : int
        Closed-loop runs the optimiser made.
    seconds : float
    """

    kind: str
    plant: str
    gains: dict[str, list[float]]
    mse: list[float]
    evaluations: int
    seconds: float


def input_gain_sign(plant: Plant, x0: np.ndarray | None = None) -> np.ndarray:
    """Sign of d y_j^(n) / d u_j at the state ``x0`` (default the standard start), per channel.

    Returns
    -------
    numpy.ndarray of shape (q,)
        +1 or -1 (the inverted pendulum's is -1).
    """
    x = initial_state(plant) if x0 is None else np.asarray(x0, dtype=float)
    q = plant.n_outputs
    base = plant.ode(x, np.zeros(q))[-q:]
    signs = np.array([np.sign(plant.ode(x, np.eye(q)[j])[-q:][j] - base[j]) for j in range(q)])
    if np.any(signs == 0):
        raise InvalidParameterError(
            f"input_gain_sign: input {int(np.flatnonzero(signs == 0)[0])} has no effect on its "
            f"output at x0 = {x.tolist()}; pass another x0"
        )
    return signs


def baseline(
    kind: str,
    plant: Plant,
    gains: dict[str, list[float]],
    filter: FilterSpec,
    *,
    u_limit: float | None = None,
) -> PID | PIDFLC:
    """A PID or PID-FLC (PID type) for ``plant`` with the given per-channel gains.

    The output gains (Kp, Ki, Kd for PID; Ku, Ki for the FLC) are multiplied by
    :func:`input_gain_sign`.
    """
    if not isinstance(plant, Plant):
        raise InvalidParameterError(
            f"plant must be a Plant, got {type(plant).__name__}; for the dissertation's "
            "plants by name use nimc_toolbox.experiments.seed_baseline"
        )
    q = plant.n_outputs
    s = input_gain_sign(plant)
    g = {k: np.asarray(v, dtype=float) for k, v in gains.items()}
    if kind == "pid":
        return PID(filter, s * g["kp"], s * g["ki"], s * g["kd"], n_outputs=q, u_limit=u_limit)
    if kind == "pidflc":
        return PIDFLC(
            filter,
            kind="pid",
            ke=g["ke"],
            kd=g["kd"],
            ku=s * g["ku"],
            ki=s * g["ki"],
            n_outputs=q,
            u_limit=u_limit,
        )
    raise InvalidParameterError(f"kind must be 'pid' or 'pidflc', got {kind!r}")


def _gains(kind: str, z: np.ndarray, q: int) -> dict[str, list[float]]:
    names = list(BOUNDS[kind])
    vals = 10.0 ** np.asarray(z).reshape(len(names), q)
    return {n: vals[i].tolist() for i, n in enumerate(names)}


def evaluate_baseline(
    kind: str,
    plant: Plant,
    filter: FilterSpec,
    gains: dict[str, list[float]],
    reference: Reference = "square",
    *,
    dt: float = 0.01,
    t_final: float = 20.0,
    integrator: str = "rk",
    u_limit: float | None = None,
) -> list[float]:
    """MSE per channel of a baseline with ``gains`` on ``plant`` (``inf`` if it diverged)."""
    res = simulate(
        plant,
        baseline(kind, plant, gains, filter, u_limit=u_limit),
        reference,
        dt,
        t_final,
        integrator,
    )
    return [float(m) for m in res.mse]


def tune_baseline(
    kind: str,
    plant: Plant,
    filter: FilterSpec,
    reference: Reference = "square",
    *,
    dt: float = 0.01,
    t_final: float = 20.0,
    integrator: str = "rk",
    u_limit: float | None = None,
    random_state: int = 0,
    maxiter: int = 12,
    popsize: int = 6,
) -> TuningResult:
    """Tune a baseline on ``plant`` (see the module docstring).

    Parameters
    ----------
    kind : {"pid", "pidflc"}
    plant : Plant
        The nominal plant the controller is designed on.
    filter : FilterSpec
        The reference filter F: the baseline tracks y_d = F(r), the NIMC's target.
    reference : str, array or callable, default "square"
        As in :func:`~nimc_toolbox.simulate`.
    dt, t_final, integrator : as in :func:`~nimc_toolbox.simulate`
    u_limit : float, optional
        Input saturation of the tuned controller.
    random_state : int, default 0
        Seed of the differential evolution.
    maxiter, popsize : int
        Differential evolution's budget (234-624 runs per plant with the defaults).

    Returns
    -------
    TuningResult
    """
    if kind not in BOUNDS:
        raise InvalidParameterError(f"kind must be one of {list(BOUNDS)}, got {kind!r}")
    if not isinstance(plant, Plant):
        raise InvalidParameterError(
            f"plant must be a Plant, got {type(plant).__name__}; for the dissertation's "
            "plants by name use nimc_toolbox.experiments.tune_seed_baseline"
        )
    check_int(random_state, "random_state", minimum=0)
    q = plant.n_outputs
    bounds = [b for b in BOUNDS[kind].values() for _ in range(q)]
    count = 0
    options = {"dt": dt, "t_final": t_final, "integrator": integrator, "u_limit": u_limit}

    def cost(z: np.ndarray) -> float:
        nonlocal count
        count += 1
        mse = evaluate_baseline(kind, plant, filter, _gains(kind, z, q), reference, **options)
        worst = max(mse)
        return 10.0 if not math.isfinite(worst) else max(math.log10(worst + 1e-300), -30.0)

    t0 = time.perf_counter()
    opt = differential_evolution(
        cost, bounds, maxiter=maxiter, popsize=popsize, seed=random_state, polish=False, tol=1e-3
    )
    gains = _gains(kind, opt.x, q)
    mse = evaluate_baseline(kind, plant, filter, gains, reference, **options)
    return TuningResult(kind, plant.name, gains, mse, count, time.perf_counter() - t0)
