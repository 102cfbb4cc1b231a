"""Fuzzy basis functions of a grid rule base (§2.4, eq 2.22-2.24 and 2.31): pure kernels.

A grid rule base has one Gaussian term per (input, centre) pair and one rule for
every combination of terms, so L = m_1 * m_2 * ... * m_n rules. For such a rule
base the denominator of eq 2.31 factorises,

    sum_j prod_i mu_ij(x_i) = prod_i sum_k mu_ik(x_i),

so the basis vector is the Kronecker product of the per-input *normalised*
memberships ``w_i = mu_i / sum(mu_i)``. Computing each ``w_i`` in the log domain
(subtracting the largest exponent before ``exp``) makes it exact where eq 2.31 is
defined and finite everywhere else: far outside the domain, where every Gaussian
underflows to zero and eq 2.31 is 0/0, the weight goes to the nearest centre, so an
FBF expansion extrapolates flat, with the value of the rules at the domain's edge.

Rules are numbered in C order over the per-input term indices: rule ``j`` of a
3-input base with 5 terms each combines terms ``np.unravel_index(j, (5, 5, 5))``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["fbf_basis", "fbf_predict", "grid_centres", "normalized_memberships"]

# Inputs are clipped this many widths beyond the outermost centres before squaring: there
# the weights are already one-hot to double precision, and squaring cannot overflow.
_CLIP_WIDTHS = 1e4
# Below this sum of memberships the plain formula loses precision and is recomputed
# stably; inputs beyond _SAFE_ABS (normalised units) are clipped before squaring.
_TINY = 1e-200
_SAFE_ABS = 1e100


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
        ``w[s, i, k] = mu_ik(z[s, i]) / sum_k mu_ik(z[s, i])``.
    """
    if not np.abs(z).max(initial=0.0) < _SAFE_ABS:  # huge or non-finite: clip first
        lo = centres[:, :1].T - _CLIP_WIDTHS * sigma
        hi = centres[:, -1:].T + _CLIP_WIDTHS * sigma
        z = np.clip(z, lo, hi)
    t = (z[:, :, None] - centres[None, :, :]) / sigma[None, :, None]
    t *= t
    np.negative(t, out=t)
    w = np.exp(t)
    total = w.sum(axis=2, keepdims=True)
    if not total.min(initial=np.inf) >= _TINY:
        # every term of some input underflowed (far outside, or widths much below the
        # spacing): shift each exponent so the largest is 0 (log-sum-exp), then normalise
        t -= t.max(axis=2, keepdims=True)
        np.exp(t, out=w)
        total = w.sum(axis=2, keepdims=True)
    w /= total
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
