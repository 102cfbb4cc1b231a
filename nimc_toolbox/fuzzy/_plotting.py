"""Plots of fuzzy models: membership functions of a variable (Fig. 4.4) and FBF surfaces.

matplotlib is imported when a plot is drawn, not when the package is imported.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_real_array, check_int
from ..exceptions import InvalidParameterError, NotFittedError
from ._labels import term_labels
from ._membership import Gaussian

if TYPE_CHECKING:
    from ._fbf import FBFRegressor
    from ._mamdani import MamdaniSystem

__all__ = [
    "plot_fbf_membership",
    "plot_fbf_surface",
    "plot_mamdani_firing",
    "plot_mamdani_surface",
    "plot_membership_functions",
]


def _require_fitted(model: Any, what: str) -> None:
    """Raise NotFittedError unless ``model`` has its public fitted attributes."""
    if getattr(model, "theta_", None) is None or getattr(model, "scale_", None) is None:
        raise NotFittedError(
            f"this {type(model).__name__} is not fitted yet; call fit before {what}"
        )


def _axes(ax: Any, projection: str | None = None) -> Any:
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(6.4, 4.0))
    return fig.add_subplot(projection=projection)


def plot_membership_functions(
    terms: dict[str, Any],
    universe: tuple[float, float],
    *,
    ax: Any = None,
    n: int = 601,
    xlabel: str = "x",
    title: str | None = None,
) -> Any:
    """Plot named membership functions over a universe of discourse.

    Parameters
    ----------
    terms : dict of str to callable
        Term name to a vectorised membership function (e.g. a
        :class:`~nimc_toolbox.fuzzy.Gaussian`).
    universe : (float, float)
        Range of x to draw.
    ax : matplotlib Axes, optional
    n : int, default 601
        Points on the x grid.
    xlabel, title : str

    Returns
    -------
    matplotlib.axes.Axes
    """
    n = check_int(n, "n", minimum=2)
    x = np.linspace(universe[0], universe[1], n)
    ax = _axes(ax)
    for name, mf in terms.items():
        ax.plot(x, mf(x), label=name)
    ax.set_xlim(*universe)
    ax.set_ylim(-0.02, 1.05)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("membership")
    if title:
        ax.set_title(title)
    ax.legend(loc="upper right", ncol=min(len(terms), 7), fontsize="small")
    ax.grid(True, alpha=0.3)
    return ax


def plot_fbf_membership(model: FBFRegressor, input_index: int = 0, *, ax: Any = None) -> Any:
    """Plot one input's terms of a fitted FBF model against the input's physical value.

    A secondary axis on top shows the normalised domain (Fig. 4.4 draws that one).

    Parameters
    ----------
    model : FBFRegressor
        A fitted model.
    input_index : int, default 0
    ax : matplotlib Axes, optional

    Returns
    -------
    matplotlib.axes.Axes
    """
    _require_fitted(model, "plot_membership")
    if (
        isinstance(input_index, bool)
        or not isinstance(input_index, int | np.integer)
        or not 0 <= input_index < model.n_features_in_
    ):
        raise InvalidParameterError(
            f"input_index must be in [0, {model.n_features_in_ - 1}], got {input_index!r}"
        )
    lo, hi = model.input_range_[input_index]
    scale, offset = float(model.scale_[input_index]), float(model.offset_[input_index])
    labels = term_labels(model.n_mf)
    terms = {
        lab: Gaussian((c - offset) / scale, model.sigma_ / scale)
        for lab, c in zip(labels, model.centres_[input_index], strict=True)
    }
    names = model.feature_names or [f"x{i}" for i in range(model.n_features_in_)]
    ax = plot_membership_functions(
        terms, (float(lo), float(hi)), ax=ax, xlabel=str(names[input_index])
    )
    top = ax.secondary_xaxis(
        "top", functions=(lambda x: x * scale + offset, lambda z: (z - offset) / scale)
    )
    top.set_xlabel("normalised domain")
    return ax


def plot_fbf_surface(
    model: FBFRegressor,
    dims: Sequence[int] = (0, 1),
    *,
    fixed: ArrayLike | None = None,
    n: int = 41,
    ax: Any = None,
) -> Any:
    """Plot a 2-D slice y(x_i, x_j) of an FBF model as a 3-D surface.

    Parameters
    ----------
    model : FBFRegressor
        A fitted model with at least two inputs.
    dims : (int, int), default (0, 1)
        The two inputs that vary.
    fixed : array_like of shape (n_inputs,), optional
        Values of the other inputs; default the middle of each input's range.
    n : int, default 41
        Grid points per axis.
    ax : matplotlib 3-D Axes, optional

    Returns
    -------
    mpl_toolkits.mplot3d.axes3d.Axes3D
    """
    _require_fitted(model, "plot_surface")
    n_in = model.n_features_in_
    n = check_int(n, "n", minimum=2)
    try:
        i, j = (check_int(d, "dims entry", minimum=0) for d in dims)
    except (TypeError, ValueError):
        raise InvalidParameterError(
            f"dims must be two different inputs in [0, {n_in - 1}], got {dims!r}"
        ) from None
    if n_in < 2 or not (0 <= i < n_in and 0 <= j < n_in) or i == j:
        raise InvalidParameterError(
            f"dims must be two different inputs in [0, {n_in - 1}], got {tuple(dims)!r}"
        )
    base = (
        model.input_range_.mean(axis=1)
        if fixed is None
        else as_real_array(fixed, "fixed", shape=(n_in,)).copy()
    )
    gi = np.linspace(*model.input_range_[i], n)
    gj = np.linspace(*model.input_range_[j], n)
    A, B = np.meshgrid(gi, gj)
    X = np.tile(base, (A.size, 1))
    X[:, i], X[:, j] = A.ravel(), B.ravel()
    Z = model.predict(X).reshape(A.shape)
    ax = _axes(ax, projection="3d")
    ax.plot_surface(A, B, Z, cmap="viridis", linewidth=0, antialiased=True)
    names = model.feature_names or [f"x{k}" for k in range(n_in)]
    ax.set_xlabel(str(names[i]))
    ax.set_ylabel(str(names[j]))
    ax.set_zlabel(model.target_name)
    return ax


def plot_mamdani_firing(system: MamdaniSystem, x: ArrayLike, *, ax: Any = None) -> Any:
    """Each input's terms with the memberships fired at ``x``, and the output set with its value.

    Parameters
    ----------
    system : MamdaniSystem
    x : array_like of shape (n_inputs,)
    ax : sequence of n_inputs + 1 matplotlib Axes, optional
        One per input, then the output's; default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    x = as_real_array(x, "x", shape=(len(system.inputs),))
    n = len(system.inputs) + 1
    own_figure = ax is None
    if own_figure:
        fig, axes = plt.subplots(n, 1, figsize=(6.4, 2.4 * n), squeeze=False)
    else:
        axes = np.asarray(ax, dtype=object).reshape(-1, 1)
        if axes.shape[0] != n:
            raise InvalidParameterError(
                f"ax must hold {n} Axes (one per input and the output's), got {axes.shape[0]}"
            )
        fig = axes[0, 0].figure
    for ax, var, xi in zip(axes[:-1, 0], system.inputs, x, strict=True):
        plot_membership_functions(var.terms, var.universe, ax=ax, xlabel=var.name)
        xc = float(np.clip(xi, *var.universe))
        ax.axvline(xc, color="k", lw=1)
        for mf in var.terms.values():
            level = float(mf(xc))
            if level > 0:
                ax.plot([var.universe[0], xc], [level, level], ":", color="0.3", lw=1)
    ax = axes[-1, 0]
    B = system.output_set(x[None, :])[0]
    ax.fill_between(system.grid, B, color="C0", alpha=0.4, label="aggregated output set")
    for name, mf in system.output.terms.items():
        ax.plot(system.grid, mf(system.grid), lw=0.8, color="0.6")
        ax.text(mf.peak, 1.02, name, ha="center", fontsize="small")
    y = float(system.evaluate(x[None, :])[0])
    ax.axvline(y, color="C3", label=f"{system.defuzzifier.value}: {y:.4g}")
    ax.set_xlabel(system.output.name)
    ax.set_ylim(0, 1.12)
    ax.legend(loc="upper right", fontsize="small")
    if own_figure:
        fig.tight_layout()
    return fig


def plot_mamdani_surface(system: MamdaniSystem, *, n: int = 41, ax: Any = None) -> Any:
    """The control surface y(x1, x2) of a two-input system over its universes (3-D).

    Parameters
    ----------
    system : MamdaniSystem
        A system with two inputs.
    n : int, default 41
        Grid points per axis, >= 2.
    ax : matplotlib 3-D Axes, optional
        Axes to draw into; default a new figure's.

    Returns
    -------
    mpl_toolkits.mplot3d.axes3d.Axes3D

    Raises
    ------
    InvalidParameterError
        If the system does not have two inputs, or ``n < 2``.
    """
    if len(system.inputs) != 2:
        raise InvalidParameterError(
            f"a control surface needs a two-input system, this one has {len(system.inputs)}"
        )
    n = check_int(n, "n", minimum=2)
    v1, v2 = system.inputs
    A, B = np.meshgrid(np.linspace(*v1.universe, n), np.linspace(*v2.universe, n))
    Z = system.evaluate(np.column_stack([A.ravel(), B.ravel()])).reshape(A.shape)
    ax = _axes(ax, projection="3d")
    ax.plot_surface(A, B, Z, cmap="viridis", linewidth=0, antialiased=True)
    ax.set_xlabel(v1.name)
    ax.set_ylabel(v2.name)
    ax.set_zlabel(system.output.name)
    return ax
