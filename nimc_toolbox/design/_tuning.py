"""Fair tuning of the baselines: minimise the same MSE against y_d that NIMC is judged by.

One documented, seeded routine for every plant: scipy's differential evolution over the
base-10 logarithms of the gains (PID: Kp, Ki, Kd; PID-FLC of PID type: Ke, Kd, Ku, Ki;
one set per output channel), on the given (nominal) plant, reference and horizon,
advanced with ``rk`` by default (the fast ZOH integrator; it agrees with cvodes to 1e-6
on the dissertation's plants). The cost is log10 of the worst channel's MSE of y against
y_d = F(r), plus a penalty for an input that chatters (``chatter_limit``); a run that
diverges costs 10. The baselines are given one piece of plant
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
from ..exceptions import InvalidParameterError, NimcError
from ..filters import DiscreteFilter, FilterSpec, transfer_functions
from ..plants import Plant, StateSpacePlant
from ..references import initial_state, run_defaults
from ..simulation import client_map, dask_client, effort_metrics, simulate

__all__ = [
    "BOUNDS",
    "CHATTER_LIMIT",
    "DECADES",
    "TuningResult",
    "baseline",
    "evaluate_baseline",
    "gain_scales",
    "input_gain_sign",
    "scaled_bounds",
    "tune_baseline",
]

BOUNDS = {
    "pid": {"kp": (-2.0, 4.0), "ki": (-3.0, 4.0), "kd": (-3.0, 3.0)},
    "pidflc": {"ke": (-2.0, 3.0), "kd": (-3.0, 2.0), "ku": (-2.0, 4.0), "ki": (-2.0, 4.0)},
}
"""log10 bounds of each gain used for the dissertation's plants (the shipped gains)."""

CHATTER_LIMIT = 0.1
"""The chatter above which :func:`tune_baseline` penalises gains (see there)."""

DECADES = 3.5
"""Half width, in decades, of the scaled search box around each gain's scale."""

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

    For a state-space plant y_j^(r) (the relative degree's derivative, its
    ``top_function``): its last state is no output derivative.

    Parameters
    ----------
    plant : Plant
        The plant.
    x0 : array_like of shape (n_states,), optional
        The state; default :func:`~nimc_toolbox.references.initial_state` (rest at the
        middle of the operating range).

    Returns
    -------
    numpy.ndarray of shape (q,)
        +1 or -1 (the inverted pendulum's is -1).

    Raises
    ------
    InvalidParameterError
        If an input has no effect on its output's highest derivative at ``x0``.
    """
    x = initial_state(plant) if x0 is None else np.asarray(x0, dtype=float)
    q = plant.n_outputs

    def top(u: np.ndarray) -> np.ndarray:  # y^(n), or y^(r) of a state-space plant
        if isinstance(plant, StateSpacePlant):  # its last state is not an output derivative
            return np.asarray(plant.top_function(x, u, plant.p), dtype=float).ravel()
        return plant.ode(x, u)[-q:]

    base = top(np.zeros(q))
    signs = np.array([np.sign(top(np.eye(q)[j])[j] - base[j]) for j in range(q)])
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

    Parameters
    ----------
    kind : {"pid", "pidflc"}
        The baseline.
    plant : Plant
        The plant to control (its output count and input gain signs are used).
    gains : dict of str to list of float
        Positive gains per channel: ``kp``, ``ki``, ``kd`` for PID, ``ke``, ``kd``,
        ``ku``, ``ki`` for the PID-FLC (as :attr:`TuningResult.gains`).
    filter : FilterSpec
        The reference filter F the baseline tracks.
    u_limit : float, optional
        Input saturation (see :func:`~nimc_toolbox.controllers._limits.input_limits`).

    Returns
    -------
    PID or PIDFLC

    Raises
    ------
    InvalidParameterError
        If ``plant`` is not a Plant or ``kind`` is unknown.
    KeyError
        If a gain of ``kind`` is missing from ``gains``.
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


def gain_scales(plant: Plant, filter: FilterSpec) -> dict[str, np.ndarray]:
    """The natural scales of a baseline's gains on ``plant``, per channel.

    From the plant's operating range (half span E of each output), the filter's speed
    (its fastest pole w, rad/s) and the input U the plant needs there: the largest
    of the equilibrium inputs at the range's ends and middle and the input that
    produces y^(n) = E w^n at the middle (the filter's demand over the range, through
    the exact inverse's input gain). Then, per channel:

    * PID: Kp = U / E, Ki = Kp w, Kd = Kp / w;
    * PID-FLC (universes [-1, 1]): Ke = 1 / E, Kd = 1 / (E w), Ku = U, Ki = U w.

    Parameters
    ----------
    plant : Plant
        The plant.
    filter : FilterSpec
        The reference filter.

    Returns
    -------
    dict of str to numpy.ndarray of shape (q,)
        ``E``, ``U``, ``w`` and the gains of both kinds by name.
    """
    q = plant.n_outputs
    lo, hi = np.array(plant.operating_range, dtype=float).T
    E = 0.5 * (hi - lo)
    tfs = filter.continuous if isinstance(filter, DiscreteFilter) else transfer_functions(filter, q)
    w = np.array([float(np.abs(tf.poles()).max()) for tf in tfs])
    U = np.zeros(q)
    for level in (lo, 0.5 * (lo + hi), hi):
        try:
            U = np.maximum(U, np.abs(plant.equilibrium(level).u))
        except NimcError:  # no equilibrium at that end of the range
            pass
    mid = initial_state(plant, 0.5 * (lo + hi))
    base = plant.ode(mid, np.zeros(q))[-q:]
    gain = np.array([abs(plant.ode(mid, np.eye(q)[j])[-q:][j] - base[j]) for j in range(q)])
    demand = np.where(gain > 0, E * w**plant.order / np.where(gain > 0, gain, 1.0), 0.0)
    U = np.maximum(np.maximum(U, demand), 1e-6)
    return {
        "E": E,
        "U": U,
        "w": w,
        "kp": U / E,
        "ki": U / E * w,
        "kd": U / E / w,
        "ke": 1 / E,
        "kd_flc": 1 / (E * w),
        "ku": U,
        "ki_flc": U * w,
    }


def scaled_bounds(
    kind: str, plant: Plant, filter: FilterSpec
) -> dict[str, list[tuple[float, float]]]:
    """log10 search bounds per gain and channel: ``DECADES`` around :func:`gain_scales`.

    Parameters
    ----------
    kind : {"pid", "pidflc"}
        The baseline.
    plant : Plant
        The plant.
    filter : FilterSpec
        The reference filter.

    Returns
    -------
    dict of str to list of (float, float)
        (low, high) per channel for each gain of ``kind``.
    """
    sc = gain_scales(plant, filter)
    key = {
        "pid": {"kp": "kp", "ki": "ki", "kd": "kd"},
        "pidflc": {"ke": "ke", "kd": "kd_flc", "ku": "ku", "ki": "ki_flc"},
    }[kind]
    return {
        name: [(float(np.log10(v)) - DECADES, float(np.log10(v)) + DECADES) for v in sc[src]]
        for name, src in key.items()
    }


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
    with_chatter: bool = False,
    jit: bool | None = None,
) -> list[float] | tuple[list[float], float]:
    """MSE per channel of a baseline with ``gains`` on ``plant`` (``inf`` if it diverged).

    Parameters
    ----------
    kind : {"pid", "pidflc"}
        The baseline.
    plant : Plant
        The plant the run is made on.
    filter : FilterSpec
        The reference filter F; the MSE is that of y against y_d = F(r).
    gains : dict of str to list of float
        Positive gains per channel, as for :func:`baseline`.
    reference : str, array or callable, default "square"
        As in :func:`~nimc_toolbox.simulate`.
    dt : float, default 0.01
        Sampling period (s).
    t_final : float, default 20.0
        Length of the run (s).
    integrator : str, default "rk"
        Plant integrator (see :func:`~nimc_toolbox.plants.make_stepper`).
    u_limit : float, optional
        Input saturation of the baseline.
    with_chatter : bool, default False
        Also return the largest chatter over the inputs
        (:func:`~nimc_toolbox.simulation.effort_metrics`).
    jit : bool, optional
        As in :func:`~nimc_toolbox.simulate` (:func:`tune_baseline` compiles the
        loop of both baselines: the candidates share one loop, its numbers inputs, so
        one compilation, cached on disk, serves every candidate).

    Returns
    -------
    list of float, or (list of float, float)
        MSE per output channel (and the chatter).
    """
    res = simulate(
        plant,
        baseline(kind, plant, gains, filter, u_limit=u_limit),
        reference,
        dt,
        t_final,
        integrator,
        jit=jit,
    )
    mse = [float(m) for m in res.mse]
    if not with_chatter:
        return mse
    chatter = max(
        (effort_metrics(res.u[1:, j])["chatter"] for j in range(res.u.shape[1])), default=0.0
    )
    return mse, (0.0 if math.isnan(chatter) else chatter)


class _BaselineCost:
    """The tuner's cost of one gain vector: log10 of the worst MSE, plus the chatter penalty.

    A picklable callable (the Dask workers receive it), so a generation can be evaluated
    anywhere.

    Parameters
    ----------
    kind : {"pid", "pidflc"}
        The baseline.
    plant : Plant
        The plant the runs are made on.
    filter : FilterSpec
        The reference filter F.
    reference : str, array or callable
        As in :func:`~nimc_toolbox.simulate`.
    options : dict
        ``dt``, ``t_final``, ``integrator``, ``u_limit`` of :func:`evaluate_baseline`.
    chatter_limit : float or None
        As in :func:`tune_baseline`.
    """

    def __init__(
        self,
        kind: str,
        plant: Plant,
        filter: FilterSpec,
        reference: Reference,
        options: dict[str, Any],
        chatter_limit: float | None,
    ) -> None:
        self.kind, self.plant, self.filter = kind, plant, filter
        self.reference, self.options, self.chatter_limit = reference, options, chatter_limit

    def __call__(self, z: np.ndarray) -> float:
        """Return the cost of the gain vector ``z`` (one closed-loop run)."""
        q = self.plant.n_outputs
        mse, chatter = evaluate_baseline(
            self.kind,
            self.plant,
            self.filter,
            _gains(self.kind, z, q),
            self.reference,
            with_chatter=True,
            **self.options,
        )
        worst = max(mse)
        if not math.isfinite(worst):
            return 10.0
        limit = self.chatter_limit
        penalty = 0.0 if limit is None else 10.0 * max(0.0, chatter - limit)
        return max(math.log10(worst + 1e-300), -30.0) + penalty


def tune_baseline(
    kind: str,
    plant: Plant,
    filter: FilterSpec,
    reference: Reference = "square",
    *,
    dt: float | None = None,
    t_final: float | None = None,
    integrator: str = "rk",
    u_limit: float | None = None,
    random_state: int = 0,
    maxiter: int = 12,
    popsize: int = 6,
    bounds: str = "scaled",
    chatter_limit: float | None = CHATTER_LIMIT,
    workers: int | None = None,
    client: Any = None,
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
        As in :func:`~nimc_toolbox.simulate`; a named square wave or sine has the
        period of the filter's time scale (:func:`~nimc_toolbox.filters.run_scales`).
    dt, t_final : float, optional
        Sampling period and horizon of every run, in the plant's time unit; default
        the filter's time scale (:func:`~nimc_toolbox.filters.run_scales`: dt = t_s /
        150, two periods of the square wave, 1-2-5 rounded; 0.01 and 20 for t_s from
        about 1.07 to 2.12).
    integrator : as in :func:`~nimc_toolbox.simulate`
    u_limit : float, optional
        Input saturation of the tuned controller.
    random_state : int, default 0
        Seed of the differential evolution.
    maxiter, popsize : int
        Differential evolution's budget (234-624 runs per plant with the defaults).
    bounds : {"scaled", "dissertation"}, default "scaled"
        The search box: ``DECADES`` decades around the gains' natural scales on this
        plant (:func:`gain_scales`), or the fixed :data:`BOUNDS` the shipped gains of
        the dissertation's plants were tuned in.
    chatter_limit : float or None, default 0.1
        Gains whose input chatters on more than this fraction of the samples are
        penalised: the cost grows by 10 per unit of chatter above the limit. Tuned on
        MSE alone, a PID-FLC on a tank reached MSE 1e-5 with 97 % of its input samples
        flipping the rate; None turns the penalty off (the shipped gains were tuned
        without it).
    workers : int, optional
        Evaluate each generation of the differential evolution in parallel: 1 runs it
        in this process, n > 1 on a Dask ``LocalCluster`` of n worker processes
        (:func:`~nimc_toolbox.simulation._executor.dask_client`). Any number gives the
        same gains, bit for bit: the population is updated once per generation
        (scipy's ``updating="deferred"``). None (default): the first release's serial
        search, updated after every evaluation (``"immediate"``, the shipped gains),
        which finds other gains than the deferred one.
    client : distributed.Client or str, optional
        Run on this Dask client or scheduler address instead (implies the deferred
        search, like ``workers``).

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
    run = run_defaults(filter, q, dt, t_final, reference)
    dt, t_final, reference = run.dt, run.t_final, run.reference
    if bounds == "scaled":
        box = [
            b for per_channel in scaled_bounds(kind, plant, filter).values() for b in per_channel
        ]
    elif bounds == "dissertation":
        box = [b for b in BOUNDS[kind].values() for _ in range(q)]
    else:
        raise InvalidParameterError(f"bounds must be 'scaled' or 'dissertation', got {bounds!r}")
    options = {"dt": dt, "t_final": t_final, "integrator": integrator, "u_limit": u_limit}
    # one shared loop for every candidate (the PID-FLC's gains ride in its state, the
    # PID's numbers are lifted into an input): compiled once, cached on disk. The PID
    # joined 2026-12-24 (72 candidates 0.6-1.1 s -> 0.44-0.49 s CPU; the same gains)
    options["jit"] = True
    cost = _BaselineCost(kind, plant, filter, reference, options, chatter_limit)
    de = {"maxiter": maxiter, "popsize": popsize, "seed": random_state, "polish": False}
    t0 = time.perf_counter()
    if workers is None and client is None:
        opt = differential_evolution(cost, box, tol=1e-3, **de)
    else:
        if workers is not None:
            workers = check_int(workers, "workers", minimum=1)
        if client is None and workers == 1:
            opt = differential_evolution(cost, box, tol=1e-3, updating="deferred", **de)
        else:
            with dask_client(client, workers) as c:
                opt = differential_evolution(
                    cost, box, tol=1e-3, updating="deferred", workers=client_map(c), **de
                )
    count = int(opt.nfev)
    gains = _gains(kind, opt.x, q)
    mse = evaluate_baseline(kind, plant, filter, gains, reference, **options)
    return TuningResult(kind, plant.name, gains, mse, count, time.perf_counter() - t0)
