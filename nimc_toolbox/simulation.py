"""Closed-loop runs: :func:`simulate` and its result, :class:`SimResult`.

Timing (DESIGN.md): sample k is at t_k = k dt; at sample k the controller computes u_k
from r_k and y_0 ... y_{k-1}; the plant holds u_k over (t_{k-1}, t_k] and produces y_k.
y_d is the controller's own discretised filter applied to r (started at rest at y_0).
MSE is the mean of (y_k - y_d,k)^2 over k = 1 ... N, per output channel.

A run that goes bad (the integrator fails, the inverse hits a singular point, an
output leaves ``bound`` or stops being finite) ends there: the result keeps every
sample up to the last good one, with ``diverged=True``, the time and the cause, and
``mse`` is infinite (``mse_until`` has the value over the samples it has).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import control
import numpy as np

from ._validation import check_positive
from .controllers.protocols import Controller
from .exceptions import (
    IntegrationError,
    InvalidParameterError,
    NotInvertibleError,
    NumericalError,
)
from .filters import DiscreteFilter
from .plants import Plant, make_stepper
from .references import reference_signal

__all__ = ["SimResult", "simulate", "step_metrics"]

_FORMAT = "nimc_toolbox.SimResult/1"


@dataclass(frozen=True)
class SimResult:
    """One closed-loop run.

    Arrays are over the time grid t_0 ... t_N (rows) and the q output channels
    (columns); ``u[0]`` is zero (no input acts before the first sample).

    Attributes
    ----------
    t : numpy.ndarray of shape (N + 1,)
    r, y_d, v, y, u, d : numpy.ndarray of shape (N + 1, q)
        Reference, desired response F(r), filter output, measured output, input and
        the feedback signal d (y - v in the modified structure). Controllers without a
        filter output report v = y_d and d = y - y_d.
    a : numpy.ndarray of shape (N + 1,)
        The feedback gain of Fig. 3.6 at each sample.
    mse : numpy.ndarray of shape (q,)
        Mean of (y - y_d)^2 over k = 1 ... N; ``inf`` when the run diverged.
    mse_until : numpy.ndarray of shape (q,)
        The same over the samples the run has (equal to ``mse`` when it did not diverge).
    diverged : bool
    t_diverged : float or None
        Time of the first bad sample.
    cause : str
        Why the run ended early ("" if it did not).
    signals : dict of str to numpy.ndarray
        The controller's other signals (one row per sample k = 1 ... N).
    meta : dict
        Plant, controller, integrator, dt and channel names.
    """

    t: np.ndarray
    r: np.ndarray
    y_d: np.ndarray
    v: np.ndarray
    y: np.ndarray
    u: np.ndarray
    d: np.ndarray
    a: np.ndarray
    mse: np.ndarray
    mse_until: np.ndarray
    diverged: bool = False
    t_diverged: float | None = None
    cause: str = ""
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def outputs(self) -> list[str]:
        """Output channel names."""
        return list(self.meta.get("outputs", [f"y{j}" for j in range(self.y.shape[1])]))

    def metrics(self) -> dict[str, dict[str, float]]:
        """Step metrics of y and y_d on the first reference step, effort, MSE, per channel.

        Returns
        -------
        dict
            ``{channel: {"mse", "settling_time", "overshoot", "rise_time",
            "settling_time_desired", "overshoot_desired", "effort_rms", "effort_max"}}``;
            step metrics are NaN where the reference does not step.
        """
        out = {}
        for j, name in enumerate(self.outputs):
            m = step_metrics(self.t, self.y[:, j], self.r[:, j])
            md = step_metrics(self.t, self.y_d[:, j], self.r[:, j])
            u = self.u[1:, j]
            out[name] = {
                "mse": float(self.mse[j]),
                "settling_time": m["settling_time"],
                "overshoot": m["overshoot"],
                "rise_time": m["rise_time"],
                "settling_time_desired": md["settling_time"],
                "overshoot_desired": md["overshoot"],
                "effort_rms": float(np.sqrt(np.mean(u * u))) if u.size else math.nan,
                "effort_max": float(np.max(np.abs(u))) if u.size else math.nan,
            }
        return out

    def to_timeresponse(self) -> control.TimeResponseData:
        """The run as python-control's ``TimeResponseData`` (outputs y, inputs u)."""
        return control.TimeResponseData(
            time=self.t,
            outputs=self.y.T,
            inputs=self.u.T,
            output_labels=self.outputs,
            input_labels=list(self.meta.get("inputs", [f"u{j}" for j in range(self.u.shape[1])])),
            title=self.meta.get("title", "NIMC run"),
            sysname=self.meta.get("plant", "plant"),
        )

    # ------------------------------------------------------------------ plots
    def plot(self, *, axes: Any = None, show_a: bool | None = None) -> Any:
        """Fig. 4.10-style plots: per channel (a) r, y_d and y, (b) v and y; then a(t).

        Parameters
        ----------
        axes : array of matplotlib Axes, optional
            Shape (rows, 2); default a new figure.
        show_a : bool, optional
            Add a row with a(t) (default: when a varies during the run).

        Returns
        -------
        matplotlib.figure.Figure
        """
        import matplotlib.pyplot as plt

        q = self.y.shape[1]
        if show_a is None:
            show_a = bool(np.ptp(self.a) > 0)
        rows = q + int(show_a)
        if axes is None:
            fig, axes = plt.subplots(rows, 2, figsize=(11, 3.0 * rows), squeeze=False)
        else:
            axes = np.atleast_2d(axes)
            fig = axes[0, 0].figure
        for j, name in enumerate(self.outputs):
            ax1, ax2 = axes[j]
            ax1.plot(self.t, self.r[:, j], "-.", color="0.4", label="r")
            ax1.plot(self.t, self.y_d[:, j], "--", color="C1", label="$y_d$")
            ax1.plot(self.t, self.y[:, j], "-", color="C0", label=name)
            ax2.plot(self.t, self.v[:, j], "--", color="C2", label="v")
            ax2.plot(self.t, self.y[:, j], "-", color="C0", label=name)
            for ax in (ax1, ax2):
                ax.grid(True, alpha=0.3)
                ax.legend(loc="best", fontsize="small")
                if self.diverged and self.t_diverged is not None:
                    ax.axvline(self.t_diverged, color="red", ls=":", label="diverged")
            ax1.set_title(f"{name}: r, $y_d$, y (MSE {self.mse[j]:.3g})")
            ax2.set_title(f"{name}: filter output v and y")
        if show_a:
            ax_a, ax_b = axes[q]
            ax_a.plot(self.t, self.a, color="C3")
            ax_a.set_title("a(t)")
            ax_a.grid(True, alpha=0.3)
            if "pcf" in self.signals:
                ax_b.plot(self.t[1:], self.signals["pcf"], color="C4")
                ax_b.set_title("pseudo gain pcf(t)")
                ax_b.grid(True, alpha=0.3)
            else:
                ax_b.axis("off")
        for ax in axes[-1]:
            ax.set_xlabel("time (s)")
        fig.tight_layout()
        if self.diverged:
            fig.suptitle(
                f"diverged at t = {self.t_diverged:.3g} s: {self.cause[:90]}",
                color="red",
                fontsize="medium",
            )
            fig.tight_layout(rect=(0, 0, 1, 0.95))
        return fig

    # ------------------------------------------------------------------ persistence
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the run to a ``.npz`` file (no pickle); :meth:`load` restores it exactly."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        arrays = {f.name: getattr(self, f.name) for f in fields(self) if f.name in _ARRAYS}
        arrays.update({f"signal__{k}": v for k, v in self.signals.items()})
        meta = {
            "format": _FORMAT,
            "diverged": self.diverged,
            "t_diverged": self.t_diverged,
            "cause": self.cause,
            "meta": self.meta,
        }
        np.savez(path, __meta__=np.array(json.dumps(meta)), **arrays)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> SimResult:
        """Read a run written by :meth:`save`."""
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["__meta__"]))
            if meta.get("format") != _FORMAT:
                raise InvalidParameterError(f"{path} is not a saved SimResult")
            arrays = {k: np.array(data[k]) for k in _ARRAYS}
            signals = {k[8:]: np.array(data[k]) for k in data.files if k.startswith("signal__")}
        return cls(
            **arrays,
            diverged=meta["diverged"],
            t_diverged=meta["t_diverged"],
            cause=meta["cause"],
            signals=signals,
            meta=meta["meta"],
        )


_ARRAYS = ("t", "r", "y_d", "v", "y", "u", "d", "a", "mse", "mse_until")


def step_metrics(t: np.ndarray, y: np.ndarray, r: np.ndarray) -> dict[str, float]:
    """Rise time, 2 % settling time and overshoot of ``y`` on the first step of ``r``.

    The segment runs from t_0 to the sample before ``r`` next changes; the step is
    measured from y_0 to the reference level (python-control ``step_info`` with
    ``yfinal``). NaN where ``r`` does not step away from y_0.
    """
    nan = {"settling_time": math.nan, "overshoot": math.nan, "rise_time": math.nan}
    if len(t) < 3:
        return nan
    level = r[1]
    change = np.flatnonzero(np.abs(r[1:] - level) > 1e-12)
    end = int(change[0]) + 1 if change.size else len(t)
    if end < 3 or abs(level - y[0]) < 1e-12 or not np.all(np.isfinite(y[:end])):
        return nan
    try:
        info = control.step_info(y[:end] - y[0], T=t[:end] - t[0], yfinal=level - y[0])
    except (IndexError, ValueError):  # the response never reaches the rise-time band
        return nan
    return {
        "settling_time": float(info["SettlingTime"]),
        "overshoot": float(info["Overshoot"]),
        "rise_time": float(info["RiseTime"]),
    }


def simulate(
    plant: Plant,
    controller: Controller,
    reference: str | np.ndarray | Callable[[float], Any],
    dt: float,
    t_final: float,
    integrator: str = "cvodes",
    *,
    x0: np.ndarray | None = None,
    output_disturbance: np.ndarray | Callable[[float], Any] | None = None,
    bound: float = 1e6,
    progress: bool = False,
    **integrator_options: Any,
) -> SimResult:
    """Run a controller against a plant in closed loop.

    Parameters
    ----------
    plant : Plant
        The simulated plant (the "true" one; the controller may be designed for another).
    controller : Controller
        E.g. :class:`~nimc_toolbox.controllers.NIMC`.
    reference : str, array or callable
        A standard reference's name (:mod:`nimc_toolbox.references`), an array over the
        time grid of shape (N + 1,) or (N + 1, q), or a callable of t.
    dt : float
        Sampling period (s), handed to the controller through ``reset``.
    t_final : float
        Horizon (s); N = round(t_final / dt) samples.
    integrator : str, default "cvodes"
        How the plant is advanced (see :func:`~nimc_toolbox.plants.make_stepper`); the
        default pairs with NIMC's default "robust" formulation.
    x0 : array_like of shape (n_states,), optional
        Initial plant state; default rest at the named reference's start
        (:func:`~nimc_toolbox.references.initial_state`) or at zero.
    output_disturbance : array or callable, optional
        Added to the measured output (shape (N + 1,) / (N + 1, q), or a callable of t).
    bound : float, default 1e6
        A run whose output leaves ``|y| <= bound`` is stopped as diverged.
    progress : bool, default False
        Show a progress bar (tqdm).
    **integrator_options
        Passed to the plant's CasADi integrator.

    Returns
    -------
    SimResult
    """
    dt = check_positive(dt, "dt")
    t_final = check_positive(t_final, "t_final")
    N = round(t_final / dt)
    if N < 1:
        raise InvalidParameterError(f"t_final = {t_final} is shorter than one sample dt = {dt}")
    t = np.arange(N + 1) * dt
    q = plant.n_outputs
    r = reference_signal(reference, plant, t)
    if x0 is None:
        from .references import initial_state

        x0 = initial_state(plant) if isinstance(reference, str) else np.zeros(plant.n_states)
    dist = (
        np.zeros((N + 1, q))
        if output_disturbance is None
        else reference_signal(output_disturbance, plant, t)
    )
    stepper = make_stepper(plant, dt, integrator, **integrator_options)
    y = np.zeros((N + 1, q))
    u = np.zeros((N + 1, q))
    y[0] = stepper.reset(x0) + dist[0]
    controller.reset(dt, y[0].copy())
    last, cause, t_bad = N, "", None
    steps = range(1, N + 1)
    if progress:
        from tqdm.auto import tqdm

        steps = tqdm(steps, desc=f"{plant.name}", unit="step", leave=False)
    for k in steps:
        try:
            u[k] = controller.step(r[k], y[k - 1])
            y[k] = stepper.step(u[k]) + dist[k]
        except (IntegrationError, NotInvertibleError, NumericalError) as exc:
            last, cause, t_bad = k - 1, f"{type(exc).__name__}: {exc}", k * dt
            break
        if not np.all(np.abs(y[k]) <= bound):
            last, t_bad = k, k * dt
            cause = f"output left the bound |y| <= {bound:g}: y = {y[k].tolist()}"
            break
    diverged = bool(cause)
    signals = controller.finish(y[last].copy())
    keep = last + 1
    t, r, y, u = t[:keep], r[:keep], y[:keep], u[:keep]
    filt = getattr(controller, "discrete_filter", None)
    if isinstance(filt, DiscreteFilter):
        fresh = DiscreteFilter(filt.continuous, filt.dt, method=filt.method)
        fresh.reset(y[0])
        y_d = np.vstack([y[0], fresh.run(r[1:], from_rest=False)[:, :, 0]]) if keep > 1 else y[:1]
    else:
        y_d = r.copy()
    v = _signal(signals, "v", y[0], y_d, keep)
    d = _signal(signals, "d", np.zeros(q), y - y_d, keep)
    a_sig = signals.get("a")
    a = np.ones(keep) if a_sig is None else np.concatenate([[a_sig[0]], a_sig[: keep - 1]])
    err = (y[1:] - y_d[1:]) ** 2
    mse_until = err.mean(axis=0) if keep > 1 else np.zeros(q)
    mse = np.full(q, math.inf) if diverged else mse_until
    meta = {
        "plant": plant.name,
        "parameters": plant.values,
        "controller": repr(controller),
        "integrator": str(integrator),
        "dt": dt,
        "t_final": t_final,
        "outputs": list(plant.outputs),
        "inputs": list(plant.inputs),
    }
    return SimResult(
        t=t,
        r=r,
        y_d=y_d,
        v=v,
        y=y,
        u=u,
        d=d,
        a=a,
        mse=mse,
        mse_until=mse_until,
        diverged=diverged,
        t_diverged=t_bad,
        cause=cause,
        signals={k: s[: keep - 1] for k, s in signals.items()},
        meta=meta,
    )


def _signal(
    signals: dict[str, np.ndarray], key: str, first: np.ndarray, fallback: np.ndarray, keep: int
) -> np.ndarray:
    """A controller signal over k = 1..N as a full (N + 1, q) array, or the fallback."""
    s = signals.get(key)
    if s is None:
        return fallback
    return np.vstack([first[None, :], s[: keep - 1]])
