"""The internal states behind a run: replayed from its inputs, and plotted.

A :class:`~nimc_toolbox.simulation.SimResult` keeps what the loop sees (outputs, inputs,
the controller's signals). The states of a plant with internal states are not outputs;
:func:`internal_states` replays the run's inputs open loop through the same
discretisation (same path, same numbers) and :func:`plot_internal_states` draws them,
beside the internal model's state when the controller recorded it (``x_model``).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..exceptions import InvalidParameterError
from ..plants import Plant, make_stepper
from ._plotting import one_of_ax, time_label
from ._result import SimResult

__all__ = ["internal_states", "plot_internal_states"]


def internal_states(plant: Plant, result: SimResult, x0: ArrayLike | None = None) -> np.ndarray:
    """The plant's states at t_0 ... t_N of a run, replayed from its inputs.

    Parameters
    ----------
    plant : Plant
        The simulated plant (a state-space one, or any plant).
    result : SimResult
        The run (its ``u``, ``dt`` and integrator are used).
    x0 : array_like of shape (n_states,), optional
        The initial state the run used; default the rest state at ``result.y[0]``
        (what ``simulate`` starts from when not given one).

    Returns
    -------
    numpy.ndarray of shape (N + 1, n_states)

    Raises
    ------
    InvalidParameterError
        If the run's inputs do not fit the plant.
    """
    if result.u.shape[1] != plant.n_outputs:
        raise InvalidParameterError(
            f"the run has {result.u.shape[1]} inputs, {plant.name!r} takes {plant.n_outputs}"
        )
    x0 = plant.rest_state(result.y[0]) if x0 is None else np.asarray(x0, dtype=float)
    integrator, options = _replayed_integrator(result.meta)
    stepper = make_stepper(plant, float(result.meta["dt"]), integrator, **options)
    keep = result.u.shape[0]
    _, X = stepper.run(result.u[1:keep], x0)
    return X


def plot_internal_states(
    plant: Plant,
    result: SimResult,
    *,
    x0: ArrayLike | None = None,
    ax: Any = None,
    axes: Any = None,
    path: str | os.PathLike[str] | None = None,
    dpi: int = 110,
) -> Any:
    """One panel per state: the plant's (replayed) and the internal model's, if recorded.

    Parameters
    ----------
    plant : Plant
    result : SimResult
    x0 : array_like of shape (n_states,), optional
        See :func:`internal_states`.
    ax : sequence of matplotlib Axes, optional
        One per state; default a new figure.
    axes : sequence of matplotlib Axes, optional
        The first release's name of ``ax``.
    path : path-like, optional
        Also write the figure there.
    dpi : int, default 110

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    axes = one_of_ax(ax, axes)
    X = internal_states(plant, result, x0)
    n = plant.n_states
    if axes is None:
        fig, axes = plt.subplots(n, 1, sharex=True, figsize=(7.0, 1.8 * n + 0.6), squeeze=False)
        axes = axes[:, 0]
    else:
        axes = np.atleast_1d(axes)
        fig = axes[0].figure
    model = result.signals.get("x_model")
    t = result.t[: X.shape[0]]
    for i, panel in enumerate(axes[:n]):
        panel.plot(t, X[:, i], label="plant")
        if model is not None:
            xm = np.asarray(model)
            panel.plot(result.t[: xm.shape[0]], xm[:, i], "--", label="internal model")
        panel.set_ylabel(plant.state_names[i])
        panel.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize="small")
    axes[n - 1].set_xlabel(time_label(result.meta.get("time_unit")))
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=dpi)
    return fig


def _replayed_integrator(meta: dict) -> tuple[str, dict[str, int]]:
    """The integrator a run's plant stepped on: under "rk_checked", what its check chose.

    Returns ``(name, options)`` for :func:`make_stepper` (``options`` its ``**options``).
    """
    name = meta["integrator"]
    check = meta.get("integrator_check")
    if name != "rk_checked" or not check:
        return name, {}
    if str(check.get("ran_on", "")).startswith("rk") and check.get("substeps"):
        return "rk", {"number_of_finite_elements": int(check["substeps"])}
    return "cvodes", {}
