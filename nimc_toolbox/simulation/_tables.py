"""A run as python-control's ``TimeResponseData`` and as a pandas table.

The toolbox records ``u[k]`` as the input that acted over (t_{k-1}, t_k] (``u[0] = 0``:
nothing acts before the first sample). python-control's convention is the other way
round: ``inputs[:, k]`` is the input applied from t_k on (a zero-order hold starting at
the sample). :func:`to_timeresponse` shifts the inputs one sample back so that the two
agree: ``inputs[:, k] = u[k + 1]``, and the last column, which no run computes, holds
``u[N]``. ``control.forced_response`` of the sampled plant with these inputs gives the
recorded outputs back, and ``control.combine_time_responses``,
``control.time_response_plot`` and ``TimeResponseData.to_pandas`` work on the result.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import control
import numpy as np

from .._validation import require_extra

if TYPE_CHECKING:
    from ._result import SimResult

__all__ = ["held_inputs", "to_dataframe", "to_timeresponse"]


def held_inputs(u: np.ndarray) -> np.ndarray:
    """python-control's input samples from the toolbox's.

    Parameters
    ----------
    u : numpy.ndarray of shape (N + 1, p)
        ``u[k]`` acted over (t_{k-1}, t_k]; ``u[0]`` is the placeholder 0.

    Returns
    -------
    numpy.ndarray of shape (N + 1, p)
        Row k is the input applied from t_k on: ``u[k + 1]``, the last row ``u[N]``.
    """
    u = np.asarray(u, dtype=float)
    if len(u) < 2:
        return u.copy()
    return np.concatenate([u[1:], u[-1:]], axis=0)


def to_timeresponse(res: SimResult) -> control.TimeResponseData:
    """The run as ``TimeResponseData`` with python-control's input convention.

    Parameters
    ----------
    res : SimResult

    Returns
    -------
    control.TimeResponseData
        ``time`` of shape (N + 1,), ``outputs`` (q, N + 1) = y, ``inputs`` (p, N + 1)
        from :func:`held_inputs`, labelled with the plant's channel names; ``title``
        and ``sysname`` from the run's meta (the trace's label in
        ``combine_time_responses``).
    """
    return control.TimeResponseData(
        time=res.t,
        outputs=res.y.T,
        inputs=held_inputs(res.u).T,
        output_labels=res.outputs,
        input_labels=res.inputs,
        title=res.meta.get("title", "NIMC run"),
        sysname=res.meta.get("plant", "plant"),
    )


def to_dataframe(res: SimResult) -> Any:
    """Every recorded signal of a run as a ``pandas.DataFrame``, one row per sample.

    Parameters
    ----------
    res : SimResult

    Returns
    -------
    pandas.DataFrame of shape (N + 1, 1 + 5 q + p + 1)
        Columns ``time``; the inputs by name (python-control's convention, as
        :func:`to_timeresponse`: the input applied from that sample on); the outputs by
        name (y); per output ``NAME.r``, ``NAME.y_d``, ``NAME.v``, ``NAME.d``; and ``a``.
        The first ``1 + p + q`` columns equal ``res.to_timeresponse().to_pandas()``'s.

    Raises
    ------
    MissingDependencyError
        If pandas is not installed (``pip install nimc_toolbox[pandas]``).
    """
    pd = require_extra("pandas", "pandas", "SimResult.to_pandas")
    held = held_inputs(res.u)
    columns: dict[str, np.ndarray] = {"time": np.asarray(res.t, dtype=float)}
    for j, name in enumerate(res.inputs):
        columns[name] = held[:, j]
    for j, name in enumerate(res.outputs):
        columns[name] = res.y[:, j]
    for j, name in enumerate(res.outputs):
        for signal in ("r", "y_d", "v", "d"):
            columns[f"{name}.{signal}"] = getattr(res, signal)[:, j]
    columns["a"] = res.a
    return pd.DataFrame(columns)
