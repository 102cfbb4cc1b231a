"""Lie derivatives, relative degree and zero dynamics of x' = f(x, u), y = h(x).

Pure functions on CasADi SX expressions and numpy arrays; :class:`StateSpacePlant`
(:mod:`._state_space`) calls them.

* The output derivatives phi_0 = h, phi_{i+1} = (d phi_i / dx) f(x, u): as long as
  phi_i does not contain u it is the Lie derivative L_f^i h (for an input-affine f = a
  + b u, phi_r = L_a^r h + L_b L_a^(r-1) h u).
* The relative degree r_j of output j is the first i whose phi_i[j] contains u; the
  decoupling matrix is d phi_r / du (row j at level r_j). The input-output inverse
  solves phi_r(x, u) = w for u: closed form when phi_r is affine in u, a root solve
  otherwise.
* The zeros of the plant linearised at an equilibrium are the eigenvalues of its
  zero dynamics there: the input u = -B_r^-1 C_r A x that holds every y^(r_j) at zero
  leaves A - B B_r^-1 C_r A, whose restriction to {x : c_j A^i x = 0, i < r_j} has the
  n - sum(r) zeros as eigenvalues (Isidori, *Nonlinear Control Systems*, §4.3 and §5.1).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.linalg

__all__ = [
    "ZeroDynamics",
    "lie_derivative",
    "linear_zeros",
    "output_derivatives",
]


def lie_derivative(phi: ca.SX, x: ca.SX, f: ca.SX) -> ca.SX:
    """L_f phi = (d phi / dx) f.

    Parameters
    ----------
    phi : casadi.SX of shape (m, 1)
    x : casadi.SX of shape (n, 1)
        The state symbols.
    f : casadi.SX of shape (n, 1)
        The vector field (may contain other symbols, e.g. the input).

    Returns
    -------
    casadi.SX of shape (m, 1)
    """
    return ca.densify(ca.mtimes(ca.jacobian(phi, x), f))


def output_derivatives(
    h: ca.SX,
    f: ca.SX,
    x: ca.SX,
    u: ca.SX,
    negligible: Callable[[ca.SX], bool] | None = None,
) -> tuple[list[list[ca.SX]], list[int | None]]:
    """Differentiate every output along x' = f(x, u) until the input appears.

    Parameters
    ----------
    h : casadi.SX of shape (q, 1)
        The outputs h(x).
    f : casadi.SX of shape (n, 1)
        The dynamics f(x, u).
    x, u : casadi.SX
        State (n, 1) and input (m, 1) symbols.
    negligible : callable, optional
        ``negligible(phi)``: whether a derivative that contains u structurally depends
        on it only through round-off (a coefficient like 1e-17 from numeric matrices);
        such a derivative is taken at u = 0 and differentiated further.

    Returns
    -------
    phis : list of q lists
        ``phis[j][i]`` is the i-th time derivative of output j as an SX scalar, for
        i = 0 ... r_j (the last one contains u), or i = 0 ... n when u never appears.
    degrees : list of int or None
        The relative degree r_j of each output, None when u does not appear in its
        first n + 1 derivatives (the input does not reach the output).
    """
    n = x.numel()
    phis: list[list[ca.SX]] = []
    degrees: list[int | None] = []
    for j in range(h.numel()):
        chain = [h[j]]
        degree = None
        for i in range(n + 1):
            if ca.depends_on(chain[i], u):
                if negligible is None or not negligible(chain[i]):
                    degree = i
                    break
                chain[i] = ca.substitute(chain[i], u, ca.DM.zeros(u.numel()))
            if i < n:
                chain.append(lie_derivative(chain[i], x, f)[0])
        phis.append(chain)
        degrees.append(degree)
    return phis, degrees


@dataclass(frozen=True, eq=False)
class ZeroDynamics:
    """The zero dynamics of a plant linearised at one equilibrium.

    Attributes
    ----------
    y : numpy.ndarray of shape (q,)
        The equilibrium's outputs.
    x : numpy.ndarray of shape (n,)
        Its state.
    u : numpy.ndarray of shape (q,)
        Its input.
    zeros : numpy.ndarray of shape (n - sum(r),), complex
        The zeros of the linearisation, the eigenvalues of the zero dynamics (in 1/time
        unit of the plant).
    """

    y: np.ndarray
    x: np.ndarray
    u: np.ndarray
    zeros: np.ndarray

    @property
    def stable(self) -> bool:
        """Every zero in the open left half-plane (no zero dynamics at all counts as stable)."""
        return bool(np.all(self.zeros.real < 0.0))

    @property
    def largest_real_part(self) -> float:
        """The largest real part of the zeros (-inf when there are none)."""
        return float(self.zeros.real.max()) if self.zeros.size else -np.inf


def linear_zeros(A: np.ndarray, B: np.ndarray, C: np.ndarray, degrees: list[int]) -> np.ndarray:
    """Zeros of the square system (A, B, C, 0) of vector relative degree ``degrees``.

    The eigenvalues of A - B B_r^-1 C_r A restricted to the kernel of the stacked rows
    c_j A^i (i < r_j), with C_r A the rows c_j A^(r_j) and B_r the decoupling matrix
    rows c_j A^(r_j - 1) B (module docstring).

    Parameters
    ----------
    A : numpy.ndarray of shape (n, n)
    B : numpy.ndarray of shape (n, q)
    C : numpy.ndarray of shape (q, n)
    degrees : list of int
        r_j >= 1 per output, with B_r nonsingular.

    Returns
    -------
    numpy.ndarray of shape (n - sum(degrees),), complex, sorted by real part
    """
    n = A.shape[0]
    rows, top, dec = [], [], []
    for j, r in enumerate(degrees):
        c = C[j]
        for _ in range(r):
            rows.append(c)
            c = c @ A
        top.append(c)
        dec.append(rows[-1] @ B)
    if sum(degrees) >= n:
        return np.zeros(0, dtype=complex)
    K = scipy.linalg.null_space(np.array(rows))  # orthonormal basis of the zero-dynamics subspace
    Acl = A - B @ np.linalg.solve(np.array(dec), np.array(top))
    Z = K.T @ Acl @ K
    z = np.linalg.eigvals(Z).astype(complex)
    return z[np.lexsort((z.imag, z.real))]
