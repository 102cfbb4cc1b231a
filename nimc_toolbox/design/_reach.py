"""How far the NIMC will ask a learned inverse: the filter's derivatives over the logged span.

An inverse learned from a log knows u only where the log's features (y, y', ...,
y^(n)) went. The NIMC asks it about the filter's output v and its derivatives (§3.7),
and a step of the reference across the logged output span S makes the filter's i-th
derivative peak at S max_t |f_i(t)|, f_i the step response of s^i F(s) (for the
highest level of a filter of the plant's order that peak is at t = 0+: the step's
jump in v^(n)). A closed-loop log of a slower controller holds much smaller
derivatives, so those requests fall outside the FBF's rule grid, where a normalised
Gaussian expansion goes flat (or follows a rule the data never fired).
:func:`filter_reach` gives these peaks, in the output's own units per time unit^i,
from the filter alone; :func:`~nimc_toolbox.design.identify_from_data` widens each
derivative feature's domain to ``reach`` times them (and shrinks the consequents of
the rules there toward the data's affine trend).
"""

from __future__ import annotations

import control
import numpy as np

from ..exceptions import InvalidParameterError
from ..filters import FilterSpec, design_filter, settling_time, transfer_functions

__all__ = ["REACH", "filter_reach", "loop_filter"]

REACH = 2.0
"""Default multiple of the filter's peak derivatives that the derivative features'
domain spans (the robust NIMC's inner loop adds to the filter's own derivatives)."""


def loop_filter(filter: FilterSpec, order: int, q: int = 1) -> list[control.TransferFunction]:
    """The filter the NIMC of a plant of ``order`` runs with, per channel.

    A channel whose filter already has the plant's order is kept; one of higher order
    (as given to :func:`identify_from_data` while the order is unknown) is replaced by
    the filter of the plant's order with its settling time (damping 0.9 above order
    1), as ``nimc_toolbox.design._loop_selection`` does.

    Parameters
    ----------
    filter : FilterSpec
    order : int
        The plant order, >= 1.
    q : int, default 1
        Number of channels.

    Returns
    -------
    list of control.TransferFunction
    """
    out = []
    for tf in transfer_functions(filter, q):
        den = np.atleast_1d(np.squeeze(tf.den[0][0]))
        if len(den) - 1 == order:
            out.append(tf)
        else:
            out.append(design_filter(settling_time(tf), None if order == 1 else 0.9, order=order))
    return out


def filter_reach(filter: FilterSpec, order: int, span: float, q: int = 1) -> np.ndarray:
    """Peak |i-th derivative| of the filter's response to a step of size ``span``.

    Parameters
    ----------
    filter : FilterSpec
        One transfer function or one per channel (the largest peak is taken).
    order : int
        Highest derivative, >= 0.
    span : float
        The step's size (the logged output span), >= 0.
    q : int, default 1
        Number of channels.

    Returns
    -------
    numpy.ndarray of shape (order + 1,)
        Entry i: max over t of |d^i v / dt^i| for v the step response times ``span``.

    Raises
    ------
    InvalidParameterError
        For a negative or non-finite ``span``, an ``order`` < 0, or a filter whose
        relative degree is below ``order`` (s^order F(s) improper: its step response
        would hold an impulse).
    """
    if not (isinstance(order, int) and order >= 0):
        raise InvalidParameterError(f"order must be an integer >= 0, got {order!r}")
    if not (np.isfinite(span) and span >= 0):
        raise InvalidParameterError(f"span must be a finite number >= 0, got {span!r}")
    peaks = np.zeros(order + 1)
    for tf in transfer_functions(filter, q):
        num = np.atleast_1d(np.squeeze(tf.num[0][0])).astype(float)
        den = np.atleast_1d(np.squeeze(tf.den[0][0])).astype(float)
        num = np.trim_zeros(num, "f")
        if len(den) - len(num) < order:
            raise InvalidParameterError(
                f"the filter's relative degree is {len(den) - len(num)}, below order "
                f"{order}: its {order}-th derivative of a step is not bounded"
            )
        T = np.linspace(0.0, 3.0 * settling_time(tf), 4001)
        for i in range(order + 1):
            G = control.tf(np.polymul(num, np.r_[1.0, np.zeros(i)]), den)
            y = np.asarray(control.step_response(G, T).outputs, dtype=float).ravel()
            peaks[i] = max(peaks[i], float(np.max(np.abs(y))))
    return peaks * float(span)
