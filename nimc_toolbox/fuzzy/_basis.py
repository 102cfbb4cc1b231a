"""Fuzzy basis functions of a grid rule base (§2.4, eq 2.22-2.24 and 2.31): pure kernels.

A grid rule base has one Gaussian term per (input, centre) pair and one rule for
every combination of terms, so L = m_1 * m_2 * ... * m_n rules. For such a rule
base the denominator of eq 2.31 factorises,

    sum_j prod_i mu_ij(x_i) = prod_i sum_k mu_ik(x_i),

so the basis vector is the Kronecker product of the per-input *normalised*
memberships ``w_i = mu_i / sum(mu_i)``. Where the plain formula would lose precision
(every Gaussian of an input underflows, and eq 2.31 is 0/0) each ``w_i`` is computed
from exponents relative to the nearest centre ``c_j``,
``(z - c_j)^2 - (z - c_k)^2 = (c_k - c_j)((z - c_j) + (z - c_k))``, which is exact for
every finite ``z`` (and gives the limit for ``z = +-inf``): far outside the domain the
weight goes to the nearest (edge) centre, so an FBF expansion extrapolates flat, with
the value of the rules at the domain's edge. (A log-sum-exp of the squares would not
do: beyond ``|z| ~ 1e17`` the squares round to one value for every centre.)

Rules are numbered in C order over the per-input term indices: rule ``j`` of a
3-input base with 5 terms each combines terms ``np.unravel_index(j, (5, 5, 5))``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

__all__ = [
    "SAFE_ABS",
    "TINY",
    "fbf_basis",
    "fbf_basis_symbolic",
    "fbf_expansion_symbolic",
    "fbf_predict",
    "fbf_predict_symbolic",
    "grid_centres",
    "normalized_memberships",
]

TINY = 1e-200
"""Below this sum of memberships the plain formula loses precision (or every term
underflowed) and the weights are recomputed exactly from exponent differences."""

SAFE_ABS = 1e100
"""Inputs beyond this (normalised units) skip the plain formula, whose square would overflow."""


def grid_centres(n_mf: int, domain: tuple[float, float]) -> np.ndarray:
    """Evenly spaced centres of ``n_mf`` terms over ``domain`` (Fig. 4.4: -6, -3, 0, 3, 6).

    Parameters
    ----------
    n_mf : int
        Number of terms, >= 1 (one term sits at the domain's middle).
    domain : (float, float)
        Lower and upper end of the normalised domain.

    Returns
    -------
    numpy.ndarray of shape (n_mf,)
    """
    lo, hi = domain
    if n_mf == 1:
        return np.array([0.5 * (lo + hi)])
    return np.linspace(lo, hi, n_mf)


def normalized_memberships(z: np.ndarray, centres: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """Per-input Gaussian memberships (eq 2.16) normalised to sum to one, computed stably.

    Parameters
    ----------
    z : numpy.ndarray of shape (n_samples, n_inputs)
        Inputs on the normalised domain.
    centres : numpy.ndarray of shape (n_inputs, n_mf)
        Term centres of each input.
    sigma : numpy.ndarray of shape (n_inputs,)
        Gaussian width of each input's terms (eq 2.16's form, no factor 1/2).

    Returns
    -------
    numpy.ndarray of shape (n_samples, n_inputs, n_mf)
        ``w[s, i, k] = mu_ik(z[s, i]) / sum_k mu_ik(z[s, i])``, to a few ulps for every
        finite ``z`` (and the limit, all weight on the outermost centre, for ``+-inf``;
        NaN is not allowed).
    """
    if np.abs(z).max(initial=0.0) < SAFE_ABS:
        t = (z[:, :, None] - centres[None, :, :]) / sigma[None, :, None]
        t *= t
        np.negative(t, out=t)
        w = np.exp(t)
        total = w.sum(axis=2, keepdims=True)
        if total.min(initial=np.inf) >= TINY:
            w /= total
            return w
    # Some input is far outside (or the terms are much narrower than their spacing):
    # every Gaussian of it may underflow, and for |z| > ~1e17 (z - c)^2 rounds to the
    # same value for every centre, so neither eq 2.31 nor a log-sum-exp of the squares
    # tells the terms apart. Exponents relative to the nearest centre j are exact:
    # (z - c_j)^2 - (z - c_k)^2 = (c_k - c_j) ((z - c_j) + (z - c_k)).
    return _far_memberships(z, centres, sigma)


def _far_memberships(z: np.ndarray, centres: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """:func:`normalized_memberships` for any z, +-inf included, by exponent differences."""
    # the nearest centre of z is the nearest of z clipped to the centres' span
    zc = np.clip(z, centres.min(axis=1), centres.max(axis=1))
    j = np.argmin(np.abs(zc[:, :, None] - centres[None, :, :]), axis=2)
    cj = np.take_along_axis(centres[None, :, :], j[:, :, None], axis=2)  # (n, n_in, 1)
    s = sigma[None, :, None]
    with np.errstate(over="ignore", invalid="ignore"):
        # log(w_k / w_j) = ((c_k - c_j) / s) ((z - c_j) / s + (z - c_k) / s) <= 0; an
        # overflow gives -inf, a zero weight, which is the limit; the nearest term is set
        # to 0 below (for z = +-inf the product is 0 * inf there).
        zz = z[:, :, None]
        d = ((centres[None, :, :] - cj) / s) * ((zz - cj) / s + (zz - centres[None, :, :]) / s)
    d[centres[None, :, :] == cj] = 0.0
    w = np.exp(d)
    w /= w.sum(axis=2, keepdims=True)
    return w


def fbf_basis(z: np.ndarray, centres: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """Fuzzy basis functions p_j(x) of eq 2.31 for a grid rule base.

    Parameters
    ----------
    z : numpy.ndarray of shape (n_samples, n_inputs)
        Inputs on the normalised domain.
    centres : numpy.ndarray of shape (n_inputs, n_mf)
        Term centres of each input.
    sigma : numpy.ndarray of shape (n_inputs,)
        Gaussian width of each input's terms.

    Returns
    -------
    numpy.ndarray of shape (n_samples, n_mf ** n_inputs)
        Row ``s`` is the basis vector at ``z[s]``; each row sums to one.
    """
    w = normalized_memberships(z, centres, sigma)
    n = w.shape[0]
    p = w[:, 0, :]
    for i in range(1, w.shape[1]):
        p = (p[:, :, None] * w[:, i, None, :]).reshape(n, -1)
    return p


def fbf_predict(
    z: np.ndarray, centres: np.ndarray, sigma: np.ndarray, theta: np.ndarray
) -> np.ndarray:
    """FBF expansion y(x) = sum_j theta_j p_j(x) (eq 2.24) without forming the basis matrix.

    The parameter tensor is contracted with one input's weights at a time, which costs
    O(L) per sample instead of the O(L) memory traffic of two Kronecker products and
    a dot product; the result equals ``fbf_basis(z, centres, sigma) @ theta``.

    Parameters
    ----------
    z : numpy.ndarray of shape (n_samples, n_inputs)
    centres : numpy.ndarray of shape (n_inputs, n_mf)
    sigma : numpy.ndarray of shape (n_inputs,)
    theta : numpy.ndarray of shape (n_mf ** n_inputs,)
        Rule consequents (the centres y-bar of eq 2.22).

    Returns
    -------
    numpy.ndarray of shape (n_samples,)
    """
    w = normalized_memberships(z, centres, sigma)
    n, n_in, m = w.shape
    a = w[:, -1, :] @ theta.reshape(-1, m).T  # (n, m ** (n_in - 1))
    for i in range(n_in - 2, -1, -1):
        a = (a.reshape(n, -1, m) @ w[:, i, :, None]).reshape(n, -1)
    return a.reshape(n)


def fbf_predict_symbolic(z: Any, centres: np.ndarray, sigma: np.ndarray, theta: np.ndarray) -> Any:
    """:func:`fbf_predict` as a CasADi expression (the compiled loop and C export).

    The memberships of each input are normalised with the largest exponent subtracted
    (``exp(t_k - max t) / sum exp(t - max t)``), which equals eq 2.31's ratio and never
    underflows to 0/0 for finite inputs; the contraction is the one of
    :func:`fbf_predict`, so the expression has O(L) operations for L rules.

    Parameters
    ----------
    z : casadi.SX or casadi.MX of shape (n_inputs, 1)
        Inputs on the normalised domain.
    centres : numpy.ndarray of shape (n_inputs, n_mf)
    sigma : numpy.ndarray of shape (n_inputs,)
    theta : numpy.ndarray of shape (n_mf ** n_inputs,)

    Returns
    -------
    casadi.SX or casadi.MX of shape (1, 1)
        The FBF expansion at ``z``.
    """
    theta = [float(v) for v in np.asarray(theta, dtype=float).ravel()]
    return fbf_expansion_symbolic(z, *_floats(centres, sigma), theta)


def fbf_expansion_symbolic(
    z: Any, centres: Sequence[Sequence[Any]], sigma: Sequence[Any], theta: Sequence[Any]
) -> Any:
    """:func:`fbf_predict_symbolic` with every number a scalar of its own (or a symbol).

    The same operations in the same order, so a template whose centres, widths and
    weights are CasADi symbols (a compiled step that takes them as inputs) gives the
    constant expression's numbers bit for bit.

    Parameters
    ----------
    z : indexable of n_inputs CasADi scalars
        Inputs on the normalised domain.
    centres : sequence of n_inputs sequences of n_mf scalars
    sigma : sequence of n_inputs scalars
    theta : sequence of n_mf ** n_inputs scalars (C order over the term indices)

    Returns
    -------
    casadi.SX or casadi.MX scalar
        The FBF expansion at ``z``.
    """
    n_in, m = len(centres), len(centres[0])
    weights = _symbolic_weights(z, centres, sigma)
    # contract theta (C order over the term indices) with the last input first
    a = list(theta)
    for i in range(n_in - 1, -1, -1):
        w = weights[i]
        a = [
            sum((a[g * m + k] * w[k] for k in range(1, m)), a[g * m] * w[0])
            for g in range(len(a) // m)
        ]
    return a[0]


def _floats(centres: np.ndarray, sigma: np.ndarray) -> tuple[list[list[float]], list[float]]:
    """Centres and widths as Python floats (the constants of a symbolic expansion)."""
    return [[float(c) for c in row] for row in centres], [float(s) for s in sigma]


def _symbolic_weights(z: Any, centres: Sequence[Sequence[Any]], sigma: Sequence[Any]) -> list:
    """Normalised memberships of each input as CasADi expressions (largest exponent off)."""
    weights = []
    for i in range(len(centres)):
        t = [-(((z[i] - c) / sigma[i]) ** 2) for c in centres[i]]
        top = t[0]
        for tk in t[1:]:
            top = ca.fmax(top, tk)
        e = [ca.exp(tk - top) for tk in t]
        total = e[0]
        for ek in e[1:]:
            total = total + ek
        weights.append([ek / total for ek in e])
    return weights


def fbf_basis_symbolic(z: Any, centres: np.ndarray, sigma: np.ndarray) -> Any:
    """:func:`fbf_basis` at one point as a CasADi column (the compiled adaptive loop).

    The memberships are those of :func:`fbf_predict_symbolic`; the basis is their
    Kronecker product in rule order (C order over the term indices, the first input
    slowest), as :func:`fbf_basis` builds it.

    Parameters
    ----------
    z : casadi.SX or casadi.MX of shape (n_inputs, 1)
        Inputs on the normalised domain.
    centres : numpy.ndarray of shape (n_inputs, n_mf)
    sigma : numpy.ndarray of shape (n_inputs,)

    Returns
    -------
    casadi.SX or casadi.MX of shape (n_mf ** n_inputs, 1)
        The basis vector; it sums to one.
    """
    weights = _symbolic_weights(z, *_floats(centres, sigma))
    p = weights[0]
    for w in weights[1:]:
        p = [a * b for a in p for b in w]
    return ca.vertcat(*p)
