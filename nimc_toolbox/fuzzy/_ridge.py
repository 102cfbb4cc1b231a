"""Tikhonov (ridge) least squares for the FBF consequents, strength by GCV.

The batch fit of eq 2.40-2.42 leaves the consequents of rules the data never fire at
the minimum-norm value (zero), and those of rules fired by a handful of samples at
whatever those samples say. A ridge term pulls every consequent toward a prior:

    theta = argmin |P theta - y|^2 + lam |theta - theta0|^2,

with ``theta0`` zero or the value of an affine fit of the data at each rule's centre
(a normalised FBF's consequent is its output at the rule's centre, so the affine prior
makes an unexcited rule extrapolate the data's trend instead of falling to zero).
``lam`` is given, or chosen by generalised cross-validation (Golub, Heath and Wahba
1979): GCV(lam) = n |(I - H) r|^2 / (n - tr H)^2 over a log grid, from one SVD of P.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import InvalidParameterError

__all__ = ["PRIORS", "affine_prior", "ridge_fit", "rule_centres"]

PRIORS = ("zero", "affine")
"""What the ridge shrinks the consequents toward."""

GRID = np.logspace(-8, 1, 37)
"""Ridge strengths tried by GCV, as multiples of the largest squared singular value."""


def rule_centres(centres: np.ndarray, scale: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Each rule's centre in the inputs' own units, in rule order (first input slowest).

    Parameters
    ----------
    centres : numpy.ndarray of shape (n_inputs, n_mf)
        Term centres on the normalised domain.
    scale, offset : numpy.ndarray of shape (n_inputs,)
        The map z = x * scale + offset.

    Returns
    -------
    numpy.ndarray of shape (n_mf ** n_inputs, n_inputs)
    """
    grids = np.meshgrid(*centres, indexing="ij")
    z = np.stack([g.ravel() for g in grids], axis=1)
    return (z - offset) / scale


def affine_prior(X: np.ndarray, Y: np.ndarray, at: np.ndarray) -> np.ndarray:
    """An affine least-squares fit of ``Y`` on ``X`` evaluated at the points ``at``.

    Parameters
    ----------
    X : numpy.ndarray of shape (n_samples, n_inputs)
    Y : numpy.ndarray of shape (n_samples, n_outputs)
    at : numpy.ndarray of shape (n_points, n_inputs)

    Returns
    -------
    numpy.ndarray of shape (n_points, n_outputs)
    """
    A = np.hstack([np.ones((X.shape[0], 1)), X])
    coef, *_ = np.linalg.lstsq(A, Y, rcond=None)
    return np.hstack([np.ones((at.shape[0], 1)), at]) @ coef


def ridge_fit(
    P: np.ndarray, Y: np.ndarray, theta0: np.ndarray, ridge: float | str
) -> tuple[np.ndarray, np.ndarray]:
    """Ridge consequents toward ``theta0``, one strength per target column.

    Parameters
    ----------
    P : numpy.ndarray of shape (n_samples, n_params)
        Regressor (eq 2.36).
    Y : numpy.ndarray of shape (n_samples, n_outputs)
    theta0 : numpy.ndarray of shape (n_params, n_outputs)
        The prior.
    ridge : float > 0 or "gcv"
        The strength (in the units of ``P^T P``) or ``"gcv"`` to choose it per column.

    Returns
    -------
    theta : numpy.ndarray of shape (n_params, n_outputs)
    lam : numpy.ndarray of shape (n_outputs,)
        The strength used per column.

    Raises
    ------
    InvalidParameterError
        For a ``ridge`` that is neither a positive finite number nor ``"gcv"``.
    """
    U, s, Vt = np.linalg.svd(P, full_matrices=False)
    R = Y - P @ theta0  # shrink the correction toward zero
    B = U.T @ R  # (k, q)
    n = P.shape[0]
    out_norm = np.sum(R * R, axis=0) - np.sum(B * B, axis=0)  # outside P's range
    if isinstance(ridge, str):
        if ridge != "gcv":
            raise InvalidParameterError(f"ridge must be a number > 0 or 'gcv', got {ridge!r}")
        lams = GRID * (s[0] ** 2 if s.size else 1.0)
        s2 = s * s
        f = s2[None, :] / (s2[None, :] + lams[:, None])  # (G, k) filter factors
        resid = np.maximum(out_norm[None, :] + ((1 - f) ** 2) @ (B * B), 0.0)  # (G, q)
        dof = np.maximum(n - f.sum(axis=1), 1e-12)
        gcv = n * resid / dof[:, None] ** 2
        lam = lams[np.argmin(gcv, axis=0)]
    else:
        if not (isinstance(ridge, int | float) and np.isfinite(ridge) and ridge > 0):
            raise InvalidParameterError(f"ridge must be a number > 0 or 'gcv', got {ridge!r}")
        lam = np.full(Y.shape[1], float(ridge))
    d = s[:, None] / (s[:, None] ** 2 + lam[None, :])  # (k, q)
    theta = theta0 + Vt.T @ (d * B)
    return theta, lam
