"""The report's figures: every panel labelled with units, titles from the objects drawn.

Legends are 9 pt and files 110 dpi. In a run figure the non-adaptive comparison trace
is drawn within the adaptive run's y-range: where it leaves the view (a diverged run)
the last visible point is marked and the legend says when it left its band.
"""

from __future__ import annotations

import io
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from ...filters import filter_report
from ...fuzzy import Gaussian, plot_membership_functions
from ...plants import make_stepper, van_der_pol
from ._ablations import VARIANTS
from ._divergence import band
from ._figure_layout import fixed_layout
from ._reproduction import Run, summary_plant
from ._specs import plant_spec

__all__ = [
    "DPI",
    "LEGEND_PT",
    "UNITS",
    "criterion_figure",
    "render_run_figures",
    "run_figure",
    "run_figure_pairs",
    "static_figures",
]

DPI = 110
LEGEND_PT = 9
UNITS: dict[str, dict[str, str]] = {
    "inverted_pendulum": {"theta": "rad", "u": "N"},
    "pendulum": {"theta": "rad", "u": "N"},
    "van_der_pol": {"y": "-", "u": "-"},
    "cylindrical_robot": {"theta": "rad", "r": "m", "tau1": "N·m", "tau2": "N"},
}
"""Units of the outputs and inputs of the dissertation's plants (others: "units")."""


def unit(plant: str, channel: str) -> str:
    """The unit of ``channel`` of ``plant`` ("units" when unknown).

    Parameters
    ----------
    plant, channel : str

    Returns
    -------
    str
    """
    return UNITS.get(plant, {}).get(channel, "units")


def _view(*arrays: np.ndarray) -> tuple[float, float]:
    lo = min(float(np.min(a)) for a in arrays)
    hi = max(float(np.max(a)) for a in arrays)
    pad = 0.15 * (hi - lo) if hi > lo else 0.1 * max(1.0, abs(hi))
    return lo - pad, hi + pad


def _leaves(t: np.ndarray, y: np.ndarray, lo: float, hi: float) -> int | None:
    out = np.flatnonzero((y < lo) | (y > hi))
    return int(out[0]) if out.size else None


def run_figure(adaptive: Run, fixed: Run, path: Path | io.BytesIO) -> None:
    """The adaptive run (y, v, u, d, a, pcf) with the non-adaptive y for comparison.

    Parameters
    ----------
    adaptive, fixed : Run
        The adaptive run and the non-adaptive run of the same scenario.
    path : pathlib.Path or io.BytesIO
        Where to write the PNG.
    """
    import matplotlib
    import matplotlib.pyplot as plt

    res, fx = adaptive.result, fixed.result
    plant = adaptive.scenario.plant_name
    # titles at y = 1 (where matplotlib puts them: the x tick labels are below): it
    # does not measure each axes' tick labels again to place them (the same bytes, about
    # 10 % of a run figure's CPU)
    with matplotlib.rc_context({"axes.titley": 1.0}):
        fig = res.plot(show_a=True, layout=False)  # laid out once, below
    q = res.y.shape[1]
    b = band(summary_plant(adaptive.scenario))
    for j, name in enumerate(res.outputs):
        ax1, ax2 = fig.axes[4 * j], fig.axes[4 * j + 1]
        ax3, ax4 = fig.axes[4 * j + 2], fig.axes[4 * j + 3]
        u_name = res.inputs[j]
        for ax in (ax1, ax2):
            ax.set_ylabel(f"{name} ({unit(plant, name)})")
        ax3.set_ylabel(f"{u_name} ({unit(plant, u_name)})")
        ax4.set_ylabel(f"d of {name} ({unit(plant, name)})")
        lo, hi = _view(res.r[:, j], res.y_d[:, j], res.y[:, j])
        status = f"unstable at {fx.t_diverged:.2f} s" if fx.diverged else f"MSE {fx.mse[j]:.3g}"
        ax1.plot(fx.t, fx.y[:, j], ":", color="C3", label=f"non-adaptive {name} ({status})")
        ax1.axhspan(
            b.middle[j] - b.half_width[j], b.middle[j] + b.half_width[j], color="0.96", zorder=0
        )
        k = _leaves(fx.t, fx.y[:, j], lo, hi)
        if k is not None:
            edge = hi if fx.y[k, j] > hi else lo
            ax1.plot(
                [fx.t[k]],
                [edge],
                "v" if edge == hi else "^",
                color="C3",
                ms=8,
                label=f"non-adaptive leaves the view at {fx.t[k]:.2f} s",
            )
        ax1.set_ylim(lo, hi)
        ax1.legend(loc="best", fontsize=LEGEND_PT)
    ax_a, ax_p = fig.axes[4 * q], fig.axes[4 * q + 1]
    settings = adaptive_settings(adaptive)
    kinds = res.signals["event_kind"]
    times = res.signals["event_time"]
    stab, large = times[kinds == 1], times[kinds == 2]
    ax_a.set_ylabel("a (-)")
    ax_a.set_ylim(-0.05, 1.05)
    if "adapting" in res.signals:
        adapting = np.asarray(res.signals["adapting"], dtype=float)
        ax_a.fill_between(
            res.t[1 : 1 + len(adapting)],
            0,
            adapting,
            step="pre",
            color="C2",
            alpha=0.25,
            label=f"RLS adapting ({100 * adapting.mean():.0f} % of samples)",
        )
    if stab.size:
        ax_a.plot(stab, np.interp(stab, res.t, res.a), "v", color="C3", label="eq 3.33 fails")
    ax_a.legend(loc="lower right", fontsize=LEGEND_PT)
    ax_a.set_title(
        f"a(t): eq 3.33 failed {stab.size}×, min a = {res.a.min():.3g}; "
        f"{large.size} large-error episodes"
        + (f" (first at {large[0]:.2f} s)" if large.size else "")
    )
    if "pcf" in res.signals and settings is not None:
        pcf = np.maximum(res.signals["pcf"], 1e-12)
        ax_p.set_yscale("log")
        ax_p.set_ylabel("pcf (-)")
        ax_p.axhline(1 / settings.K, color="C3", ls="--", label=f"1/K = {1 / settings.K:.3g}")
        for t in large:
            ax_p.axvline(t, color="0.6", lw=0.6)
        ax_p.set_title(f"pseudo gain (eq 3.35): max {pcf.max():.3g}; grey: large-error starts")
        ax_p.set_ylim(min(float(pcf.min()), 1e-3) / 2, max(float(pcf.max()), 1 / settings.K) * 2)
        ax_p.legend(loc="lower right", fontsize=LEGEND_PT)
    extra = f"; adaptive unstable at {res.t_diverged:.2f} s" if res.diverged else ""
    fig.suptitle(
        f"{adaptive.setting} setting, Table {adaptive.scenario.table}, {plant}: adaptive "
        f"fuzzy NIMC (dotted: non-adaptive){extra}",
        fontsize="medium",
        color="red" if res.diverged else "black",
    )
    fixed_layout(fig)  # tight_layout's margins, not measured (:mod:`._figure_layout`)
    fig.savefig(path, dpi=DPI, format="png")
    plt.close(fig)


def run_figure_pairs(rep: Any) -> Iterator[tuple[Run, Run, str]]:
    """The report's run figures: (adaptive run, non-adaptive run, file name), in run order.

    Parameters
    ----------
    rep : Reproduction

    Yields
    ------
    (Run, Run, str)
        Every adaptive main run with the fuzzy run of its row, and its PNG's name.
    """
    for run in rep.runs:
        if run.controller != "adaptive":
            continue
        sc = run.scenario
        try:
            fixed = rep.get(run.setting, sc.table, sc.plant_name, "fuzzy")
        except KeyError:
            continue
        yield run, fixed, f"{run.setting}_{sc.table.replace('.', '_')}_{sc.plant_name}.png"


def render_run_figures(rep: Any) -> dict[str, bytes]:
    """Every run figure of ``rep`` as PNG bytes, by file name (the report writes them).

    A lane of :mod:`~._lanes` renders its groups' figures while the others still run.

    Parameters
    ----------
    rep : Reproduction

    Returns
    -------
    dict of str to bytes
    """
    import matplotlib

    matplotlib.use("Agg")
    out = {}
    for run, fixed, name in run_figure_pairs(rep):
        buffer = io.BytesIO()
        run_figure(run, fixed, buffer)
        out[name] = buffer.getvalue()
    return out


def adaptive_settings(run: Run) -> Any:
    """The run's ``Adaptation`` (its variant's, or ``Adaptation()`` for "adaptive"), or None.

    Parameters
    ----------
    run : Run

    Returns
    -------
    Adaptation or None
    """
    name = run.variant or ("full" if run.controller == "adaptive" else "")
    v = VARIANTS.get(name)
    return v.adaptation if v is not None else None


def criterion_figure(
    runs: dict[str, Run], labels: dict[str, str], ks: tuple[float, ...], path: Path
) -> None:
    """y, pcf and a of several variants of one scenario (the criterion at work).

    Parameters
    ----------
    runs : dict of str to Run
        Variant name -> run, all of one scenario.
    labels : dict of str to str
        Variant name -> legend text.
    ks : tuple of float
        The values of K whose thresholds 1/K are drawn on the pcf panel.
    path : pathlib.Path
    """
    import matplotlib.pyplot as plt

    first = next(iter(runs.values()))
    plant = first.scenario.plant_name
    name = first.result.outputs[0]
    b = band(summary_plant(first.scenario))
    fig, (ax_y, ax_p, ax_a) = plt.subplots(3, 1, figsize=(10, 9), sharex=True)
    ax_y.plot(first.result.t, first.result.y_d[:, 0], "--", color="0.4", label="$y_d$")
    for i, (v, run) in enumerate(runs.items()):
        res = run.result
        end = f"unstable at {res.t_diverged:.2f} s" if res.diverged else f"MSE {res.mse[0]:.3g}"
        ax_y.plot(res.t, res.y[:, 0], color=f"C{i}", label=f"{labels[v]}: {end}")
        if "pcf" in res.signals:
            ax_p.plot(res.t[1:], np.maximum(res.signals["pcf"], 1e-12), color=f"C{i}")
        ax_a.plot(res.t, res.a, color=f"C{i}", label=labels[v])
        stab = res.signals["event_time"][res.signals["event_kind"] == 1]
        if stab.size:
            ax_a.plot(stab, np.interp(stab, res.t, res.a), "v", color=f"C{i}")
    m, w = b.middle[0], b.half_width[0]
    u = unit(plant, name)
    ax_y.axhspan(
        m - w, m + w, color="0.93", zorder=0, label=f"band ±{w:.3g}" + (f" {u}" if u != "-" else "")
    )
    ax_y.set_ylim(m - 1.1 * w, m + 1.1 * w)
    ax_y.set_ylabel(f"{name} ({unit(plant, name)})")
    ax_y.legend(loc="best", fontsize=LEGEND_PT)
    for k, ls in zip(ks, ("--", ":", "-."), strict=False):
        ax_p.axhline(1 / k, color="0.3", ls=ls, label=f"1/K = {1 / k:.3g} (K = {k:g})")
    ax_p.set_yscale("log")
    ax_p.set_ylabel("pcf (-)")
    ax_p.legend(loc="lower right", fontsize=LEGEND_PT)
    ax_a.set_ylabel("a (-)")
    ax_a.set_ylim(-0.05, 1.05)
    ax_a.set_xlabel("time (s)")
    ax_a.legend(loc="lower left", fontsize=LEGEND_PT)
    for ax in (ax_y, ax_p, ax_a):
        ax.grid(True, alpha=0.3)
    ax_y.set_title(
        f"{first.setting} setting, Table {first.scenario.table}, {plant}: "
        "eq 3.33 at work (triangles: eq 3.33 fails, a reduced by eq 3.34)"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def _poly(coefs: np.ndarray) -> str:
    n = len(coefs) - 1
    terms = []
    for i, c in enumerate(coefs):
        p = n - i
        if c == 0:
            continue
        s = "" if (c == 1 and p) else f"{c:.4g}"
        terms.append(s + ("" if p == 0 else ("s" if p == 1 else f"s^{p}")))
    return " + ".join(terms)


def filter_title(tf: Any) -> str:
    """``"num/(den)"`` of a SISO transfer function, from its coefficients.

    Parameters
    ----------
    tf : control.TransferFunction

    Returns
    -------
    str
    """
    num = np.ravel(tf.num[0][0])
    den = np.ravel(tf.den[0][0])
    return f"{_poly(num)}/({_poly(den)})"


STATIC_FIGURES = {
    "fig_4_3_filter.png": "Fig. 4.3: the filters' step responses",
    "fig_4_4_membership.png": "Fig. 4.4: membership functions of the fitted FBF inputs",
    "fig_4_6_4_7_van_der_pol.png": "Fig. 4.6-4.7: Van der Pol oscillation and phase plane",
}
"""The chapter-4 figures of the report: file name -> caption."""

STATIC_UNRUN = ("fig_4_3_filter.png", "fig_4_6_4_7_van_der_pol.png")
"""The chapter-4 figures that need no run: ``nimc reproduce`` on several processes
renders them while a lane still runs (:func:`render_static_figures`)."""


def render_static_figures() -> dict[str, bytes]:
    """The figures of :data:`STATIC_UNRUN` as PNG bytes, by file name.

    Returns
    -------
    dict of str to bytes
    """
    import matplotlib

    matplotlib.use("Agg")
    out = {}
    for name, draw in (("fig_4_3_filter.png", _fig_4_3), ("fig_4_6_4_7_van_der_pol.png", _fig_4_6)):
        buffer = io.BytesIO()
        draw(buffer)
        out[name] = buffer.getvalue()
    return out


def static_figures(
    fig_dir: Path,
    identification: dict[str, dict[str, Any]],
    rendered: dict[str, bytes] | None = None,
) -> dict[str, str]:
    """Fig. 4.3 (filters), 4.4 (membership functions), 4.6-4.7 (Van der Pol).

    Parameters
    ----------
    fig_dir : pathlib.Path
    identification : dict
        The reproduction's identification records; Fig. 4.4 draws the terms of the
        first one's first FBF input (its ``centres`` and ``sigma``).
    rendered : dict of str to bytes, optional
        PNG bytes of figures already drawn, by file name (:func:`render_static_figures`):
        written as they are.

    Returns
    -------
    dict of str to str
        Caption -> file name.
    """
    rendered = rendered or {}
    out = {}
    for name, draw in (
        ("fig_4_3_filter.png", _fig_4_3),
        ("fig_4_4_membership.png", lambda target: _fig_4_4(target, identification)),
        ("fig_4_6_4_7_van_der_pol.png", _fig_4_6),
    ):
        if name in rendered:
            (fig_dir / name).write_bytes(rendered[name])
        elif name == "fig_4_4_membership.png" and not identification:
            continue
        else:
            draw(fig_dir / name)
        out[STATIC_FIGURES[name]] = name
    return out


def _fig_4_3(target: Path | io.BytesIO) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    drawn = {}
    for name in ("inverted_pendulum", "cylindrical_robot"):
        tf = plant_spec(name).filter
        drawn.setdefault(filter_title(tf), tf)
    for i, (title, tf) in enumerate(drawn.items()):
        # 8,001 points, not 40,001: python-control steps the response in a Python loop
        # (0.5 s of CPU less); 1242 of 381,150 pixels differ from the finer curve's, by
        # at most 4 of 255 (the settling time is computed apart, the same)
        rep = filter_report(tf, n_grid=8001)
        ax.plot(
            rep.time,
            rep.response,
            color=f"C{i}",
            label=f"{title}: settles {rep.settling_time:.3f} s",
        )
    ax.axhspan(0.98, 1.02, color="0.88", label="2 % band")
    ax.set(xlabel="time (s)", ylabel="v for a unit step of e (-)")
    ax.set_title("Fig. 4.3: step responses of the filters the runs use", fontsize="medium")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize=LEGEND_PT)
    fig.tight_layout()
    fig.savefig(target, dpi=DPI, format="png")
    plt.close(fig)


def _fig_4_4(target: Path | io.BytesIO, identification: dict[str, dict[str, Any]]) -> None:
    import matplotlib.pyplot as plt

    key, rec = next(iter(identification.items()))
    centres, sigma = rec["centres"], rec["sigma"]
    labels = ["NB", "NS", "ZE", "PS", "PB"] if len(centres) == 5 else None
    labels = labels or [f"T{i}" for i in range(len(centres))]
    terms = {lab: Gaussian(c, sigma) for lab, c in zip(labels, centres, strict=True)}
    fig = plt.figure(figsize=(8.0, 4.4))
    ax = plot_membership_functions(
        terms,
        (min(centres), max(centres)),
        ax=fig.add_subplot(),
        xlabel="normalised input z (-)",
        title=f"Fig. 4.4: the terms of every FBF input ({key})\ncentres "
        f"{', '.join(f'{c:g}' for c in centres)}, σ = {sigma:g} (exp(-((z - c)/σ)²))",
    )
    ax.title.set_fontsize("medium")
    ax.set_ylabel("membership (-)")
    ax.legend(loc="upper right", ncol=len(terms), fontsize=LEGEND_PT)
    ax.figure.tight_layout()
    ax.figure.savefig(target, dpi=DPI, format="png")
    plt.close(ax.figure)


def _fig_4_6(target: Path | io.BytesIO) -> None:
    import matplotlib.pyplot as plt

    vdp = van_der_pol(a=1.0, b=1.0, c=1.0)
    x0 = [0.0, 2.0]
    Y, X = make_stepper(vdp, 0.01, "cvodes").run(np.zeros((3000, 1)), x0)
    t = np.arange(3001) * 0.01
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
    a1.plot(t, Y[:, 0])
    a1.set(xlabel="time (s)", ylabel="y (-)")
    a1.set_title(
        f"Fig. 4.6: Van der Pol, a = b = c = 1, u = 0, (y, y')(0) = ({x0[0]:g}, {x0[1]:g})"
    )
    a2.plot(X[:, 0], X[:, 1])
    a2.set(xlabel="y (-)", ylabel="y' (1/s)", title="Fig. 4.7: its phase plane")
    for ax in (a1, a2):
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(target, dpi=DPI, format="png")
    plt.close(fig)
