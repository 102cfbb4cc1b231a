"""The filter's discrete matrices and its fastest pole, written out (no python-control call).

A new filter used to cost 3-5 ms in python-control / scipy before its first sample
(``scipy.signal.cont2discrete`` of the phase-variable system and ``control.poles``),
more than a 2,000-sample compiled run's whole step. The same numbers come from a few
numpy calls:

* backward differences (eq 3.31) and Tustin are the generalised bilinear transform
  with alpha = 1 and 1/2: ad = (I - alpha dt A)^-1 (I + (1 - alpha) dt A),
  bd = (I - alpha dt A)^-1 dt B, solved as scipy's ``cont2discrete`` solves them;
* the zero-order hold is the block exponential expm(dt [[A, B], [0, 0]]);
* the fastest pole is ``control.poles``' value for a SISO transfer function: the roots
  of the normalised denominator, those with |imag| below 2 sqrt(eps) taken as real,
  multiplied out and their roots taken again (python-control's common-denominator
  path, which moves repeated poles in their last digits).

``tests/filters/test_discrete_closed.py`` checks every matrix against python-control's
``c2d`` and the pole against ``control.poles``, bit for bit.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import expm

__all__ = ["discretise", "fastest_pole", "poly_roots"]

_ALPHA = {"backward_diff": 1.0, "tustin": 0.5}


def discretise(A: np.ndarray, B: np.ndarray, dt: float, method: str) -> tuple[np.ndarray, ...]:
    """The discrete (ad, bd) of x' = A x + B e sampled every ``dt``.

    Parameters
    ----------
    A : numpy.ndarray of shape (n, n)
    B : numpy.ndarray of shape (n, m)
    dt : float
        Sampling period, > 0.
    method : {"backward_diff", "tustin", "zoh"}

    Returns
    -------
    ad : numpy.ndarray of shape (n, n)
    bd : numpy.ndarray of shape (n, m)
        What python-control's ``c2d(ss(A, B, C, 0), dt, method)`` gives.
    """
    n = A.shape[0]
    if method == "zoh":
        em = np.zeros((n + B.shape[1], n + B.shape[1]))
        em[:n, :n], em[:n, n:] = A, B
        ms = expm(dt * em)[:n, :]
        return ms[:, :n], ms[:, n:]
    alpha = _ALPHA[method]
    eye = np.eye(n)
    ima = eye - alpha * dt * A
    ad = np.linalg.solve(ima, eye + (1.0 - alpha) * dt * A)
    bd = np.linalg.solve(ima, dt * B)
    return ad, bd


def fastest_pole(den: ArrayLike) -> float:
    """The largest |p| of an all-pole filter's poles, as ``control.poles`` computes them.

    Parameters
    ----------
    den : array_like of shape (n + 1,)
        Denominator coefficients, highest power first (``tf.den[0][0]``).

    Returns
    -------
    float
        max |p| (rad/s).
    """
    a = np.trim_zeros(np.atleast_1d(np.asarray(den, dtype=float)), "f")
    p = poly_roots(a / a[0])
    tol = 2.0 * np.sqrt(np.finfo(float).eps)
    poles = [c.real if abs(c.imag) < tol else c for c in p]
    again = poly_roots(np.poly(poles).real)
    return float(np.max(np.abs(np.array(again).astype(complex))))


def poly_roots(p: np.ndarray) -> np.ndarray:
    """``numpy.roots(p)``, with a first-order polynomial's root written out.

    For p = (p0, p1) numpy takes the eigenvalue of the 1 x 1 companion matrix
    [[-p1 / p0]], which is that number: the same value without the eigenvalue call.
    """
    if p.size == 2 and p[0] != 0 and p[1] != 0:
        return np.array([-p[1] / p[0]])
    return np.roots(p)
