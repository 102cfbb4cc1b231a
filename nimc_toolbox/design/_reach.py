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
import scipy.linalg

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


def _step_derivative_peaks(tf: control.TransferFunction, order: int) -> np.ndarray:
    """max_t |d^i/dt^i| of the unit step response, i = 0 ... order (order <= rel. degree).

    With a state-space realisation (A, B, C, D): y(t) = C A^-1 (e^(At) - I) B + D and,
    for 1 <= i <= the relative degree, y^(i)(t) = C A^(i-1) e^(At) B (C A^k B = 0 for
    k < i - 1), on a grid of 4000 steps over 12 time constants of the slowest pole.
    """
    ss = control.tf2ss(tf)
    A, B, C, D = (np.asarray(m, dtype=float) for m in (ss.A, ss.B, ss.C, ss.D))
    h = 12.0 / float(np.min(np.abs(np.linalg.eigvals(A).real))) / 4000
    Phi = scipy.linalg.expm(A * h)
    X = np.empty((4001, A.shape[0]))
    x = B[:, 0]
    for k in range(4001):  # e^(A t_k) B
        X[k] = x
        x = Phi @ x
    rows = [C @ np.linalg.solve(A, (X - B[:, 0]).T) + D]
    Ak = np.eye(A.shape[0])
    for _ in range(order):
        rows.append(C @ Ak @ X.T)
        Ak = Ak @ A
    return np.array([float(np.max(np.abs(r))) for r in rows])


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
        peaks = np.maximum(peaks, _step_derivative_peaks(tf, order))
    return peaks * float(span)
