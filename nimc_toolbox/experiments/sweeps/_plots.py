"""Pictures of a sweep: heatmaps of log10 MSE per controller, or a pairwise view.

* one swept parameter: log10 MSE against it, one line per controller;
* two: one panel per controller, a heatmap of log10 MSE over the grid (or the sample
  points coloured by it), diverged points marked with a red x, failed ones with a grey
  square, and the dissertation's Table 4.1-4.3 points drawn where they fall on the
  plane (:func:`table_marks`);
* more: one row per controller, one panel per pair of parameters, every point coloured
  by log10 MSE with the diverged ones marked.
"""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import matplotlib.pyplot as plt
import numpy as np

from ..._files import atomic_path
from ...exceptions import InvalidParameterError
from ..reproduction import plant_names, plant_spec
from ._stability import stable_mask

if TYPE_CHECKING:
    from ._sweep import SweepResult

__all__ = ["is_geometric", "log_mse", "plot_heatmaps", "plot_pairs", "plot_sweep", "table_marks"]

CMAP = "viridis"


def table_marks(result: SweepResult, axes: Sequence[str] | None = None) -> dict[str, tuple]:
    """The registered plant's table points that lie on the swept axes.

    A table's point lies on the plane of ``axes`` when the table defines every axis
    and its other parameters (those it lists) equal the nominal values the sweep
    holds fixed.

    Parameters
    ----------
    result : SweepResult
    axes : sequence of str, optional
        Default the swept parameters.

    Returns
    -------
    dict of str to tuple of float
        Table name -> its value on each axis (empty for an unregistered plant).
    """
    axes = tuple(result.parameters if axes is None else axes)
    if result.plant not in plant_names():
        return {}
    marks = {}
    for table, values in plant_spec(result.plant).table_parameters.items():
        if not all(a in values for a in axes):
            continue
        fixed = [k for k in values if k not in result.parameters and k in result.nominal]
        if all(math.isclose(values[k], result.nominal[k], rel_tol=1e-12) for k in fixed):
            marks[table] = tuple(float(values[a]) for a in axes)
    return marks


def is_geometric(values: Sequence[float]) -> bool:
    """True for 3 or more distinct positive values with a constant ratio (to 2 %).

    Such an axis (``numpy.geomspace``, even rounded) is drawn on a log scale; an
    evenly spaced one is not.
    """
    v = np.unique(np.asarray(values, dtype=float))
    if v.size < 3 or v[0] <= 0:
        return False
    r, d = np.diff(np.log(v)), np.diff(v)
    return bool(np.allclose(r, r.mean(), rtol=0.02) and not np.allclose(d, d.mean(), rtol=0.02))


def log_mse(result: SweepResult, output: str | None = None) -> tuple[str, np.ndarray]:
    """(output, log10 MSE of every row), NaN where the run diverged or failed."""
    output = result.outputs[0] if output is None else output
    if output not in result.outputs:
        raise InvalidParameterError(f"output must be one of {result.outputs}, got {output!r}")
    mse = result.table[f"mse_{output}"].to_numpy(dtype=float)
    with np.errstate(divide="ignore"):
        lm = np.log10(np.where(np.isfinite(mse) & (mse > 0), mse, np.nan))
    return output, lm


def _edges(values: np.ndarray, log: bool) -> np.ndarray:
    v = np.log10(values) if log else values
    if v.size == 1:
        e = np.array([v[0] - 0.5, v[0] + 0.5])
    else:
        mid = 0.5 * (v[1:] + v[:-1])
        e = np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])
    return 10.0**e if log else e


def _limits(lm: np.ndarray) -> tuple[float, float]:
    finite = lm[np.isfinite(lm)]
    if finite.size == 0:
        return -1.0, 0.0
    lo, hi = float(np.floor(finite.min())), float(np.ceil(finite.max()))
    return lo, max(hi, lo + 1.0)


def _marks(ax: Any, marks: Mapping[str, tuple], legend: bool) -> None:
    for i, (name, (x, y)) in enumerate(marks.items()):
        ax.plot(
            x,
            y,
            marker="*",
            ms=13,
            mfc="white",
            mec="black",
            ls="none",
            label="dissertation table" if legend and i == 0 else None,
        )
        ax.annotate(f"T{name}", (x, y), xytext=(5, 5), textcoords="offset points", fontsize=8)


def _panels(ax: Any, rows: int, cols: int, figsize: tuple[float, float]) -> tuple[Any, Any]:
    """A new (rows, cols) figure, or the caller's axes checked to hold rows x cols."""
    if ax is None:
        fig, axs = plt.subplots(rows, cols, figsize=figsize, squeeze=False, constrained_layout=True)
        return fig, axs
    axs = np.asarray(ax, dtype=object)
    if axs.size != rows * cols:
        raise InvalidParameterError(
            f"ax must hold {rows} x {cols} = {rows * cols} axes for this figure, got {axs.size}"
        )
    axs = axs.reshape(rows, cols)
    return axs[0, 0].figure, axs


def plot_heatmaps(
    result: SweepResult,
    *,
    output: str | None = None,
    axes: tuple[str, str] | None = None,
    ax: Any = None,
) -> Any:
    """One panel per controller: log10 MSE over the two swept parameters.

    Parameters
    ----------
    result : SweepResult
        A sweep of two parameters (or give ``axes``; other parameters are then mixed
        on the plane, as in :func:`plot_pairs`).
    output : str, optional
        The output whose MSE is shown (default the first).
    axes : (str, str), optional
        x and y parameters (default the two swept ones, in order).
    ax : array of matplotlib Axes, optional
        One per controller (a square-ish grid of them beyond three; the shape is
        refused with the count it needs); default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
    """
    x, y = axes or tuple(result.parameters[:2])
    output, lm = log_mse(result, output)
    t = result.table
    vmin, vmax = _limits(lm)
    n = len(result.controllers)
    cols = n if n <= 3 else math.ceil(math.sqrt(n))
    rows = -(-n // cols)
    fig, axs = _panels(ax, rows, cols, (3.6 * cols + 1.0, 3.3 * rows))
    gx = np.array(sorted(set(t[x]))) if result.grid is not None else None
    gy = np.array(sorted(set(t[y]))) if result.grid is not None else None
    logx = is_geometric(gx if gx is not None else t[x].to_numpy())
    logy = is_geometric(gy if gy is not None else t[y].to_numpy())
    marks = table_marks(result, (x, y))
    mesh = None
    for k, name in enumerate(result.controllers):
        ax = axs[k // cols][k % cols]
        sel = (t["controller"] == name).to_numpy()
        sub, val = t[sel], lm[sel]
        if gx is not None and len(result.parameters) == 2:
            grid = np.full((gy.size, gx.size), np.nan)
            ix = np.searchsorted(gx, sub[x].to_numpy())
            iy = np.searchsorted(gy, sub[y].to_numpy())
            grid[iy, ix] = val
            mesh = ax.pcolormesh(
                _edges(gx, logx), _edges(gy, logy), grid, cmap=CMAP, vmin=vmin, vmax=vmax
            )
        else:
            mesh = ax.scatter(sub[x], sub[y], c=val, cmap=CMAP, vmin=vmin, vmax=vmax, s=18)
        ax.set_facecolor("0.85")
        div = sub["diverged"].to_numpy()
        bad = sub["failed"].to_numpy()
        ok = stable_mask(sub)
        gone = ~ok & ~div & ~bad  # ran to the end but left its region or grew
        if div.any():
            ax.plot(sub[x][div], sub[y][div], "x", color="red", ms=4, mew=1.0, label="diverged")
        if bad.any():
            ax.plot(sub[x][bad], sub[y][bad], "s", color="0.4", ms=4, label="failed")
        if gone.any():
            ax.plot(
                sub[x][gone], sub[y][gone], "o", mfc="none", mec="red", ms=6,
                label="left region / grew",
            )  # fmt: skip
        _marks(ax, marks, legend=True)
        ax.set_xscale("log" if logx else "linear")
        ax.set_yscale("log" if logy else "linear")
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        _short_ticks(ax)
        ax.set_title(f"{name}: stable {int(ok.sum())}/{len(sub)}", fontsize=10)
    for k in range(n, rows * cols):
        axs[k // cols][k % cols].set_visible(False)
    legend: dict[str, Any] = {}
    for ax in axs.ravel():
        for h, label in zip(*ax.get_legend_handles_labels(), strict=True):
            legend.setdefault(label, h)
    if legend:
        fig.legend(legend.values(), legend.keys(), loc="outside lower center", ncol=3, fontsize=8)
    if mesh is not None:
        fig.colorbar(mesh, ax=axs, shrink=0.9, label=f"log10 MSE ({output})")
    unit = result.time_unit
    fig.suptitle(
        f"{result.plant}: {result.settings.t_final:g} {unit} runs, dt {result.settings.dt:g} {unit}"
    )
    return fig


def _short_ticks(ax: Any) -> None:
    """Tick labels of 3 significant digits on linear axes (1e-4 steps run together else)."""
    from matplotlib.ticker import FuncFormatter

    fmt = FuncFormatter(lambda v, _pos: f"{v:.3g}")
    for axis, scale in ((ax.xaxis, ax.get_xscale()), (ax.yaxis, ax.get_yscale())):
        if scale == "linear":
            axis.set_major_formatter(fmt)


def plot_pairs(result: SweepResult, *, output: str | None = None, ax: Any = None) -> Any:
    """A pairwise view: one row per controller, one panel per pair of parameters.

    Every point is drawn on each pair's plane coloured by its log10 MSE, the diverged
    ones as red crosses on top (so a panel shows where any combination of the other
    parameters diverged).

    Parameters
    ----------
    result : SweepResult
    output : str, optional
        The output whose MSE is shown (default the first).
    ax : array of matplotlib Axes, optional
        Controllers x pairs of parameters; default a new figure.

    Returns
    -------
    matplotlib.figure.Figure
    """
    output, lm = log_mse(result, output)
    pairs = list(itertools.combinations(result.parameters, 2))
    if not pairs:
        raise InvalidParameterError("a pairwise view needs at least two swept parameters")
    t = result.table
    vmin, vmax = _limits(lm)
    rows, cols = len(result.controllers), len(pairs)
    fig, axs = _panels(ax, rows, cols, (3.2 * cols + 1.0, 2.9 * rows))
    sc = None
    for r, name in enumerate(result.controllers):
        sel = (t["controller"] == name).to_numpy()
        sub, val = t[sel], lm[sel]
        div = ~stable_mask(sub)
        for c, (a, b) in enumerate(pairs):
            ax = axs[r][c]
            sc = ax.scatter(sub[a][~div], sub[b][~div], c=val[~div], cmap=CMAP, s=10)
            sc.set_clim(vmin, vmax)
            ax.plot(sub[a][div], sub[b][div], "x", color="red", ms=4)
            _marks(ax, table_marks(result, (a, b)), legend=False)
            ax.set_xscale("log" if is_geometric(sub[a].to_numpy()) else "linear")
            ax.set_yscale("log" if is_geometric(sub[b].to_numpy()) else "linear")
            ax.set_xlabel(a)
            ax.set_ylabel(b)
            _short_ticks(ax)
            if c == 0:
                ax.set_title(f"{name}: stable {int((~div).sum())}/{len(sub)}", fontsize=9)
    if sc is not None:
        fig.colorbar(sc, ax=axs, shrink=0.9, label=f"log10 MSE ({output}); x not stable")
    return fig


def _line(result: SweepResult, output: str | None, ax: Any = None) -> Any:
    output, lm = log_mse(result, output)
    (x,) = result.parameters
    t = result.table
    fig, axs = _panels(ax, 1, 1, (6.5, 3.8))
    ax = axs[0, 0]
    for name in result.controllers:
        sel = (t["controller"] == name).to_numpy()
        sub = t[sel]
        order = np.argsort(sub[x].to_numpy())
        (line,) = ax.plot(sub[x].to_numpy()[order], lm[sel][order], "o-", ms=3, label=name)
        div = (sub["diverged"] | sub["failed"]).to_numpy()
        ax.plot(sub[x][div], np.full(int(div.sum()), _limits(lm)[1]), "x", color=line.get_color())
    ax.set_xscale("log" if is_geometric(t[x].to_numpy()) else "linear")
    ax.set_xlabel(x)
    ax.set_ylabel(f"log10 MSE ({output}); x at top: diverged")
    ax.legend(fontsize=8)
    return fig


def plot_sweep(
    result: SweepResult,
    *,
    output: str | None = None,
    ax: Any = None,
    path: str | os.PathLike[str] | None = None,
    dpi: int = 110,
) -> Any:
    """The picture that fits the sweep: a line (1 parameter), heatmaps (2) or pairs (more).

    Parameters
    ----------
    result : SweepResult
    output : str, optional
        The output whose MSE is shown (default the first).
    ax : matplotlib Axes or array of them, optional
        Where to draw (one axes for a line; as :func:`plot_heatmaps` or
        :func:`plot_pairs` take them otherwise); default a new figure.
    path : path-like, optional
        Also save the figure there (atomically, replacing a file of that name).
    dpi : int, default 110

    Returns
    -------
    matplotlib.figure.Figure
    """
    n = len(result.parameters)
    if n == 1:
        fig = _line(result, output, ax)
    elif n == 2:
        fig = plot_heatmaps(result, output=output, ax=ax)
    else:
        fig = plot_pairs(result, output=output, ax=ax)
    if path is not None:
        with atomic_path(path, overwrite=True) as tmp:
            fig.savefig(tmp, dpi=dpi, format=str(path).rsplit(".", 1)[-1] or "png")
    return fig
