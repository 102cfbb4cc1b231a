"""The C text of one RLS step in place: :func:`~nimc_toolbox.fuzzy.rls_update` for C.

An adaptive NIMC's state holds an L x L covariance per FBF model (125 x 125 for the
inverted pendulum's inverse): a step that copies it, as CasADi's generated code does
(its functions never write their inputs), moves about 1 MB per sample. The exported
controller and the compiled adaptive loop therefore update it in place with this
hand-written function, between the CasADi functions of the step's
:class:`~nimc_toolbox.controllers._step_function.StagedStep`.

It is eq 2.51 with the wind-up safeguard, in the order of operations of
:func:`~nimc_toolbox.fuzzy.rls_update` (``Q p``, ``r = p^T Q p``, the constant-trace
forgetting factor, ``theta += Q p e / (lam + r)``, ``a = Q p / sqrt(lam + r)``,
``Q <- (Q - a a^T) / lam``): only the summation order of ``Q p`` differs from BLAS
(round-off). The covariance is stored column by column (L x L); it is symmetric, so
only its upper triangle is read and kept up to date (rows 0 ... j of column j): half the
memory traffic of the full matrix, which is what the step's time is made of (measured:
``benchmarks/bench_codegen.py``). Whoever reads the covariance back mirrors the upper
triangle (:func:`symmetric_from_upper`). Loops are plain and unit-stride, so ``-O3``
(with ``-march=native``) vectorises them.
"""

from __future__ import annotations

import math

import numpy as np

from ..controllers import RLSBlock

__all__ = ["rls_call", "rls_kernel", "symmetric_from_upper"]


def rls_kernel(name: str) -> str:
    """The C definition of ``<name>_rls_update`` (static, C89 with an optional C99 ``restrict``).

    Parameters
    ----------
    name : str
        The exported names' prefix.

    Returns
    -------
    str
    """
    up = name.upper()
    return f"""
#if defined(__STDC_VERSION__) && __STDC_VERSION__ >= 199901L
#define {up}_RESTRICT restrict
#else
#define {up}_RESTRICT
#endif

/* One RLS step in place (eq 2.51 with the constant-trace wind-up safeguard; the order of
 * operations of nimc_toolbox.fuzzy.rls_update): theta (L), Q (L x L, symmetric, column by
 * column; only its upper triangle, rows 0..j of column j, is read and kept), counts
 * (n_updates, n_windup), from the regressor p (L) and the target y; qp is work (L).
 * Returns 1, changing nothing, if p^T Q p is negative or not finite (Q is no longer
 * positive definite), else 0. */
static int {name}_rls_update(double* {up}_RESTRICT theta, double* {up}_RESTRICT Q,
                             double* {up}_RESTRICT counts, const double* {up}_RESTRICT p,
                             double y, int L, double lam, int windup, double max_trace,
                             double* {up}_RESTRICT qp) {{
  int i, j, acted = 0;
  double r = 0.0, pt = 0.0, den, gain, scale, inv_lam;
  /* qp = Q p from the upper triangle: column j's entries above the diagonal count as
   * column j (axpy) and as row j (a dot product, in four partial sums) */
  for (i = 0; i < L; ++i) qp[i] = 0.0;
  for (j = 0; j < L; ++j) {{
    const double* c = Q + (long)j * L;
    double pj = p[j], d0 = 0.0, d1 = 0.0, d2 = 0.0, d3 = 0.0;
    for (i = 0; i + 4 <= j; i += 4) {{
      qp[i] += c[i] * pj;
      qp[i + 1] += c[i + 1] * pj;
      qp[i + 2] += c[i + 2] * pj;
      qp[i + 3] += c[i + 3] * pj;
      d0 += c[i] * p[i];
      d1 += c[i + 1] * p[i + 1];
      d2 += c[i + 2] * p[i + 2];
      d3 += c[i + 3] * p[i + 3];
    }}
    for (; i < j; ++i) {{
      qp[i] += c[i] * pj;
      d0 += c[i] * p[i];
    }}
    qp[j] += ((d0 + d1) + (d2 + d3)) + c[j] * pj;
  }}
  for (i = 0; i < L; ++i) r += p[i] * qp[i];
  if (!(r >= 0.0) || !(r - r == 0.0)) return 1; /* negative, NaN or infinite */
  if (windup) {{ /* the forgetting factor that keeps trace(Q) at max_trace */
    double tr = 0.0, qq = 0.0;
    for (i = 0; i < L; ++i) tr += Q[(long)i * L + i];
    for (i = 0; i < L; ++i) qq += qp[i] * qp[i];
    if ((tr - qq / (lam + r)) / lam > max_trace) {{
      double b = max_trace * r - tr;
      double disc = b * b - 4.0 * max_trace * (qq - tr * r);
      double root = (-b + sqrt(disc > 0.0 ? disc : 0.0)) / (2.0 * max_trace);
      lam = root > lam ? root : lam;
      lam = lam < 1.0 ? lam : 1.0;
      acted = 1;
    }}
  }}
  den = lam + r;
  for (i = 0; i < L; ++i) pt += p[i] * theta[i];
  gain = (y - pt) / den;
  for (i = 0; i < L; ++i) theta[i] += qp[i] * gain;
  scale = 1.0 / sqrt(den);
  for (i = 0; i < L; ++i) qp[i] *= scale; /* a = Q p / sqrt(lam + r) */
  inv_lam = 1.0 / lam;
  for (j = 0; j < L; ++j) {{ /* Q <- (Q - a a^T) / lam, on the upper triangle */
    double* c = Q + (long)j * L;
    double aj = qp[j];
    for (i = 0; i <= j; ++i) c[i] = (c[i] - qp[i] * aj) * inv_lam;
  }}
  counts[0] += 1.0;
  counts[1] += (double)acted;
  return 0;
}}
"""


def rls_call(name: str, block: RLSBlock, state: str) -> str:
    """The C statement that runs one block's update when its request flag is set.

    Parameters
    ----------
    name : str
        The exported names' prefix.
    block : RLSBlock
    state : str
        The C expression of the state struct pointer.

    Returns
    -------
    str
        Sets ``rls_fault = 1.0`` where the update broke down.
    """
    s, b = state, block
    limit = repr(float(b.max_trace)) if math.isfinite(b.max_trace) else "0.0"
    return (
        f"  if ({s}->request[{b.request_at}] != 0.0 &&\n"
        f"      {name}_rls_update({s}->x_mid + {b.theta_at}, {s}->cov + {b.cov_at}, "
        f"{s}->x_mid + {b.counts_at},\n"
        f"                       {s}->request + {b.request_at + 2}, "
        f"{s}->request[{b.request_at + 1}], {b.n_params}, {float(b.forgetting)!r}, "
        f"{int(b.windup)}, {limit}, {s}->qp))\n"
        f"    rls_fault = 1.0;\n"
    )


def symmetric_from_upper(cov: np.ndarray, blocks: tuple[RLSBlock, ...]) -> np.ndarray:
    """The covariance vector with each block's lower triangle mirrored from its upper one.

    Parameters
    ----------
    cov : numpy.ndarray of shape (n_cov,)
        Covariances as ``<name>_rls_update`` leaves them (column by column).
    blocks : tuple of RLSBlock

    Returns
    -------
    numpy.ndarray of shape (n_cov,)
        A new vector.
    """
    out = np.array(cov, dtype=float)
    for b in blocks:
        L = b.n_params
        Q = out[b.cov_at : b.cov_at + L * L].reshape(L, L, order="F")
        out[b.cov_at : b.cov_at + L * L] = (np.triu(Q) + np.triu(Q, 1).T).ravel(order="F")
    return out
