"""The result of a closed-loop run: :class:`SimResult`."""

from __future__ import annotations

import dataclasses
import os
import re
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import control
import numpy as np

from ..controllers import DomainEvent, EventKind
from ._io import load_result, save_result
from ._metrics import CHATTERING, effort_metrics, range_excess, step_metrics
from ._plotting import plot_run
from ._sensor_note import sensor_note
from ._tables import to_dataframe, to_timeresponse
from ._verdict import Verdict, judge

_FEATURE = re.compile(r"^y(\d+)('*)$")


def named_feature(feature: str, outputs: list[str]) -> str:
    """``"y0''"`` -> ``"x''"`` for output 0 named ``x`` (unchanged when not of that form)."""
    m = _FEATURE.match(feature)
    if m is None or int(m.group(1)) >= len(outputs):
        return feature
    return outputs[int(m.group(1))] + m.group(2)


__all__ = ["SimResult"]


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
        The controller's other signals (one row per sample k = 1 ... N), recorded by
        the runner; ``event_time`` and ``event_kind`` (codes of
        :class:`~nimc_toolbox.controllers.EventKind`) are always present (empty
        without adaptation).
    meta : dict
        Plant, controller, integrator, dt, channel names, the plant's
        ``operating_range`` (None where the plant has the default one) and the stop
        rule in force (``bound``).
    verdict : Verdict
        What the run did, judged against the operating range (computed on first use;
        :func:`~nimc_toolbox.simulation.judge`).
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

    @property
    def inputs(self) -> list[str]:
        """Input channel names."""
        return list(self.meta.get("inputs", [f"u{j}" for j in range(self.u.shape[1])]))

    def metrics(self) -> dict[str, dict[str, Any]]:
        """Step metrics of y and y_d on the first reference step, effort, MSE, per channel.

        Returns
        -------
        dict
            ``{output channel: {"mse", "settling_time", "overshoot", "rise_time",
            "step", "settling_time_desired", "overshoot_desired", "u_peak", "u_rms",
            "u_tv", "chatter", "saturated", "effort_rms", "effort_max"}}``; the effort
            entries are those of the input with the same index (``saturated``: the
            fraction of samples where the controller's input limits acted; see
            :func:`~nimc_toolbox.simulation._metrics.effort_metrics`; ``effort_rms`` and
            ``effort_max`` are the first release's names of ``u_rms`` and ``u_peak``).
            ``step`` is "none" where the reference does not step (step metrics NaN)
            and "unsettled" where y does not settle before r changes (settling time
            ``inf``).
        """
        out = {}
        limited = self.signals.get("saturated")
        for j, name in enumerate(self.outputs):
            m = step_metrics(self.t, self.y[:, j], self.r[:, j])
            md = step_metrics(self.t, self.y_d[:, j], self.r[:, j])
            eff = effort_metrics(self.u[1:, j])
            out[name] = {
                "mse": float(self.mse[j]),
                "settling_time": m["settling_time"],
                "overshoot": m["overshoot"],
                "rise_time": m["rise_time"],
                "step": m["step"],
                "settling_time_desired": md["settling_time"],
                "overshoot_desired": md["overshoot"],
                **eff,
                "saturated": float(np.mean(limited[:, j]))
                if limited is not None and len(limited)
                else 0.0,
                "effort_rms": eff["u_rms"],
                "effort_max": eff["u_peak"],
            }
        return out

    def events(self) -> list[tuple[float, str]]:
        """The adaptation law's recorded decisions as (time, kind) pairs, in order."""
        from_codes = {kind.code: kind.value for kind in EventKind}
        times = self.signals.get("event_time", np.array([]))
        kinds = self.signals.get("event_kind", np.array([], dtype=int))
        return [(float(t), from_codes[int(k)]) for t, k in zip(times, kinds, strict=True)]

    def to_timeresponse(self) -> control.TimeResponseData:
        """The run as python-control's ``TimeResponseData`` (outputs y, inputs u).

        In python-control's convention: ``inputs[:, k]`` is the input applied from t_k
        on, ``u[k + 1]`` here (the last column repeats ``u[N]``), so
        ``control.combine_time_responses``, ``control.time_response_plot`` and
        ``to_pandas()`` work on it and ``control.forced_response`` of the sampled plant
        with these inputs gives y back. See :mod:`nimc_toolbox.simulation._tables`.
        """
        return to_timeresponse(self)

    def to_pandas(self) -> Any:
        """Every recorded signal as a ``pandas.DataFrame`` (pandas: ``nimc_toolbox[pandas]``).

        Columns ``time``, the inputs (python-control's convention, as
        :meth:`to_timeresponse`), the outputs, ``NAME.r``, ``NAME.y_d``, ``NAME.v``,
        ``NAME.d`` per output and ``a``; see
        :func:`~nimc_toolbox.simulation._tables.to_dataframe`.
        """
        return to_dataframe(self)

    def plot(
        self,
        *,
        ax: Any = None,
        axes: Any = None,
        show_a: bool | None = None,
        path: str | os.PathLike[str] | None = None,
        layout: bool = True,
    ) -> Any:
        """Plot the run Fig. 4.10-style, with the input and d panels.

        Parameters
        ----------
        ax : array of matplotlib Axes, optional
            Shape (rows, 2), rows = 2 q (+ 1 with ``show_a``); default a new figure.
        axes : array of matplotlib Axes, optional
            The first release's name of ``ax``.
        show_a : bool, optional
            Add a row with a(t) and the pseudo gain (default: when ``a`` varies).
        path : str or path-like, optional
            Also write the figure there (PNG, PDF, ... by the suffix).
        layout : bool, default True
            Fit the layout (``tight_layout``); False for a caller that adds to the
            figure and lays it out once itself.

        Returns
        -------
        matplotlib.figure.Figure

        See Also
        --------
        nimc_toolbox.simulation._plotting.plot_run
        """
        return plot_run(self, ax=ax, axes=axes, show_a=show_a, path=path, layout=layout)

    def save(self, path: str | os.PathLike[str], *, overwrite: bool = False) -> Path:
        """Write the run to a ``.npz`` file (no pickle); :meth:`load` restores it exactly.

        Parameters
        ----------
        path : str or path-like
            Destination; ``.npz`` is appended when missing.
        overwrite : bool, default False
            Replace an existing file (otherwise an existing file is an error).

        Returns
        -------
        pathlib.Path
            The file written.

        Raises
        ------
        InvalidParameterError
            If the file exists and ``overwrite`` is False.
        """
        return save_result(self, path, overwrite=overwrite)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> SimResult:
        """Read a run written by :meth:`save`.

        Parameters
        ----------
        path : str or path-like
            The ``.npz`` file.

        Returns
        -------
        SimResult

        Raises
        ------
        InvalidParameterError
            If the file is not a saved SimResult.
        FileNotFoundError
            If there is no such file.
        """
        return load_result(cls, path)

    @property
    def finite(self) -> bool:
        """True when every recorded output and input is finite."""
        return bool(np.all(np.isfinite(self.y)) and np.all(np.isfinite(self.u)))

    @cached_property
    def verdict(self) -> Verdict:
        """What the run did: tracking, stuck, saturated, growing, left_region or diverged.

        Judged against the plant's ``operating_range`` recorded in :attr:`meta` (else
        the span of the reference and y_d), never against an absolute bound; NaN or
        infinite outputs are ``diverged``. See
        :mod:`~nimc_toolbox.simulation._verdict` for the rules and thresholds.

        Returns
        -------
        Verdict
        """
        meta = self.meta if isinstance(self.meta, dict) else {}
        return judge(
            self.t,
            self.y,
            self.y_d,
            operating_range=meta.get("operating_range"),
            r=self.r,
            u=self.u,
            saturated=self.signals.get("saturated"),
            diverged=self.diverged,
            t_diverged=self.t_diverged,
            cause=self.cause,
            outputs=self.outputs,
            input_scale=meta.get("input_scale"),
            inputs=meta.get("inputs"),
            time_unit=meta.get("time_unit"),
        )

    def _input_excess(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The recorded ``input_range`` (m, 2) and :func:`range_excess` of the applied input."""
        meta = self.meta if isinstance(self.meta, dict) else {}
        rng = meta.get("input_range")
        u = np.asarray(self.u, dtype=float)[1:]
        if rng is None or not u.size:
            return None
        r = np.array(
            [[-np.inf if a is None else a, np.inf if b is None else b] for a, b in rng], dtype=float
        ).reshape(-1, 2)
        if r.shape[0] != u.shape[1]:
            return None
        return (r, *range_excess(u, r[:, 0], r[:, 1]))

    def input_range_excess(self) -> tuple[np.ndarray, np.ndarray] | None:
        """How far the applied input left the plant's ``input_range``, per input.

        Returns
        -------
        tuple of two numpy.ndarray of shape (m,), or None
            The share of the samples (after the first) at which each input was outside
            its range, and its largest excess there (0 where it never left); None
            where the run records no ``input_range`` (or one of another width).
        """
        measured = self._input_excess()
        if measured is None:
            return None
        _, excess, beyond = measured
        largest = np.where(beyond, excess, 0.0).max(axis=0)
        return beyond.mean(axis=0), largest

    def outside_input_range(self) -> str | None:
        """Where the applied input left the plant's ``input_range``, as a clause, or None.

        The plant integrates whatever input it is given; a controller without a
        ``u_limit`` may command inputs the actuator cannot give (a negative inflow, a
        negative current). The share of samples and the largest excess are said, with
        what to do.
        """
        measured = self._input_excess()
        if measured is None or not measured[2].any():
            return None
        r, excess, beyond = measured
        meta = self.meta if isinstance(self.meta, dict) else {}
        j = int(np.argmax(beyond.mean(axis=0)))
        names = list(meta.get("inputs") or [])
        name = names[j] if j < len(names) else f"u{j}"
        return (
            f"; {name} left the plant's input_range [{r[j, 0]:.4g}, {r[j, 1]:.4g}] at "
            f"{beyond.any(axis=1).mean():.1%} of the samples (by up to "
            f"{float(excess.max()):.3g}): give the controller a u_limit"
        )

    def domain_events(self) -> list[DomainEvent]:
        """Where a learned inverse's inputs left the region its model was fitted on.

        One :class:`~nimc_toolbox.controllers.DomainEvent` per excursion of a feature
        outside its FBF's ``input_range_`` (the normalised domain), with the time it
        left and came back, the model, the feature by the plant's output name (e.g.
        ``"T'"`` for the first derivative of an output ``T``; ``"y0'"`` unnamed) and the value
        furthest outside. Empty for controllers without a learned inverse.

        Returns
        -------
        list of DomainEvent
        """
        meta = self.meta if isinstance(self.meta, dict) else {}
        events = [DomainEvent.from_dict(e) for e in meta.get("domain_events", [])]
        return [
            dataclasses.replace(e, feature=named_feature(e.feature, self.outputs)) for e in events
        ]

    def summary(self) -> str:
        """One line: MSE per channel and the :attr:`verdict`."""
        mse = ", ".join(f"{n} {m:.3g}" for n, m in zip(self.outputs, self.mse, strict=True))
        v = self.verdict
        if self.diverged:
            unit = self.meta.get("time_unit") or "s"
            status = f"diverged at {self.t_diverged:.3g} {unit} ({self.cause})"
        else:
            status = str(v)
        outside = self.outside_input_range()
        if outside is not None:
            status += outside
        unit = self.meta.get("time_unit") or "s"
        events = self.domain_events()
        if events:
            e = events[0]
            status += (
                f"; the learned inverse's inputs left its region {len(events)} times "
                f"(first {e.feature} = {e.peak:.4g} outside [{e.low:.4g}, {e.high:.4g}] at "
                f"t = {e.t_start:.4g} {unit})"
            )
        adaptation = self.meta.get("adaptation") if isinstance(self.meta, dict) else None
        if isinstance(adaptation, dict) and adaptation.get("reason"):  # adaptive, no RLS step
            status += f"; adaptation: {adaptation['reason']}"
        effort = [effort_metrics(self.u[1:, i]) for i in range(self.u.shape[1])]
        note = sensor_note(
            self.meta if isinstance(self.meta, dict) else {},
            [m["u_tv"] for m in effort],
            [m["chatter"] for m in effort],
        )
        if note is not None:
            status += f"; {note}"
        elif not self.diverged and max(m["chatter"] for m in effort) > CHATTERING:
            j = int(np.argmax([m["chatter"] for m in effort]))
            names = list(self.inputs)
            status += (
                f"; the input {names[j]} chatters: its rate reverses at "
                f"{effort[j]['chatter']:.0%} of the samples (a NIMC rings less with a lower "
                "inner_bandwidth)"
            )
        return f"MSE {mse}; {status}"
