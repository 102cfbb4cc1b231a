"""The hand-written in-place RLS update in C against rls_update (numpy and BLAS).

``rls_update`` is the independent reference: scipy's dgemv/dger on the full matrix,
where the C function reads and writes only the upper triangle, with its own loops.
"""

import ctypes
import math
import shutil
import subprocess
import warnings

import numpy as np
import pytest

from nimc_toolbox.controllers._step_function import RLSBlock
from nimc_toolbox.exceptions import NumericalError, RLSWindupWarning
from nimc_toolbox.fuzzy import rls_update
from nimc_toolbox.simulation._rls_kernel import rls_kernel, symmetric_from_upper

CC = shutil.which("gcc") or shutil.which("cc")
pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (gcc or cc) on PATH")

WRAPPER = """
int t_rls(double* theta, double* Q, double* counts, const double* p, double y, int L,
          double lam, int windup, double max_trace, double* qp) {
  return t_rls_update(theta, Q, counts, p, y, L, lam, windup, max_trace, qp);
}
"""


@pytest.fixture(scope="module")
def kernel(tmp_path_factory):
    folder = tmp_path_factory.mktemp("rls")
    src = folder / "rls.c"
    src.write_text("#include <math.h>\n" + rls_kernel("t") + WRAPPER)
    lib = folder / "librls.so"
    flags = ["-O2", "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-ffp-contract=off"]
    done = subprocess.run(
        [CC, *flags, "-fPIC", "-shared", "-o", str(lib), str(src), "-lm"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    f = ctypes.CDLL(str(lib)).t_rls
    dp = ctypes.POINTER(ctypes.c_double)
    f.argtypes = [dp, dp, dp, dp, ctypes.c_double, ctypes.c_int, ctypes.c_double]
    f.argtypes += [ctypes.c_int, ctypes.c_double, dp]

    def run(theta, Q, p, y, lam=1.0, max_trace=math.inf):
        """The C step on copies: (code, theta, Q as column-major storage, counts)."""
        L = theta.size
        theta, p = theta.copy(), np.ascontiguousarray(p, dtype=float)
        Qc = np.asfortranarray(Q).ravel(order="F").copy()
        counts, qp = np.zeros(2), np.zeros(L)
        ptr = lambda a: a.ctypes.data_as(dp)  # noqa: E731
        windup = int(lam < 1.0 and math.isfinite(max_trace))
        limit = max_trace if windup else 0.0
        code = f(ptr(theta), ptr(Qc), ptr(counts), ptr(p), y, L, lam, windup, limit, ptr(qp))
        return code, theta, Qc, counts

    return run


def problem(L, seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(L, L))
    Q = A @ A.T / L + 0.1 * np.eye(L)
    return rng.normal(size=L), np.ascontiguousarray(Q), rng.uniform(0, 1, size=L), rng.normal()


def reference(theta, Q, p, y, lam=1.0, max_trace=math.inf):
    theta, Q = theta.copy(), Q.copy()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RLSWindupWarning)
        acted = rls_update(theta, Q, p, y, lam, max_trace)
    return theta, Q, acted


def upper_of(Qc, L):
    """The column-major storage as the symmetric matrix its upper triangle says."""
    block = RLSBlock(L, 1.0, math.inf, 0, 0, 0, 0, 0)
    return symmetric_from_upper(Qc, (block,)).reshape(L, L, order="F")


@pytest.mark.parametrize("L", [1, 3, 7, 125])
@pytest.mark.parametrize("lam", [1.0, 0.95])
def test_the_c_update_is_rls_update(kernel, L, lam):
    theta, Q, p, y = problem(L, L)
    code, th_c, Qc, counts = kernel(theta, Q, p, y, lam)
    th_py, Q_py, acted = reference(theta, Q, p, y, lam)
    assert code == 0 and not acted
    np.testing.assert_allclose(th_c, th_py, rtol=1e-12, atol=1e-12 * np.abs(th_py).max())
    np.testing.assert_allclose(upper_of(Qc, L), Q_py, rtol=0, atol=1e-12 * np.abs(Q_py).max())
    np.testing.assert_array_equal(counts, [1.0, 0.0])
    # the strict lower triangle is neither read nor written
    lower = np.tril_indices(L, -1)
    np.testing.assert_array_equal(Qc.reshape(L, L, order="F")[lower], Q[lower])


def test_the_c_update_never_reads_the_lower_triangle(kernel):
    theta, Q, p, y = problem(9, 1)
    spoiled = Q.copy()
    spoiled[np.tril_indices(9, -1)] = np.nan
    _, th_a, Qa, _ = kernel(theta, Q, p, y, 0.97)
    _, th_b, Qb, _ = kernel(theta, spoiled, p, y, 0.97)
    np.testing.assert_array_equal(th_a, th_b)
    upper = np.triu_indices(9)
    np.testing.assert_array_equal(
        Qa.reshape(9, 9, order="F")[upper], Qb.reshape(9, 9, order="F")[upper]
    )


@pytest.mark.parametrize("L", [5, 125])
def test_the_wind_up_safeguard_acts_as_in_rls_update(kernel, L):
    theta, Q, p, y = problem(L, 2 * L)
    lam = 0.9
    free = reference(theta, Q, p, y, lam)[1].trace()
    no_forgetting = reference(theta, Q, p, y, 1.0)[1].trace()
    limit = 0.5 * (no_forgetting + free)  # a factor in (lam, 1) lands on it
    code, th_c, Qc, counts = kernel(theta, Q, p, y, lam, limit)
    th_py, Q_py, acted = reference(theta, Q, p, y, lam, limit)
    assert code == 0 and acted
    np.testing.assert_array_equal(counts, [1.0, 1.0])
    np.testing.assert_allclose(upper_of(Qc, L).trace(), limit, rtol=1e-12)
    np.testing.assert_allclose(th_c, th_py, rtol=1e-12, atol=1e-12 * np.abs(th_py).max())
    np.testing.assert_allclose(upper_of(Qc, L), Q_py, rtol=0, atol=1e-12 * np.abs(Q_py).max())


@pytest.mark.parametrize("bad", ["indefinite", "nan"])
def test_a_breakdown_changes_nothing(kernel, bad):
    theta, Q, p, y = problem(6, 3)
    if bad == "indefinite":
        Q = -Q  # p^T Q p < 0
    else:
        Q = Q.copy()
        Q[0, 0] = np.nan
    code, th_c, Qc, counts = kernel(theta, Q, p, y, 0.99, 1e6)
    assert code == 1
    np.testing.assert_array_equal(th_c, theta)
    np.testing.assert_array_equal(Qc, Q.ravel(order="F"))
    np.testing.assert_array_equal(counts, [0.0, 0.0])
    with pytest.raises(NumericalError):
        reference(theta, Q, p, y, 0.99, 1e6)


def test_symmetric_from_upper_mirrors_each_block():
    Q1 = np.arange(9.0).reshape(3, 3)  # Q1[i, j]; upper: 1, 2, 5
    Q2 = np.arange(4.0).reshape(2, 2) + 10
    cov = np.concatenate([Q1.ravel(order="F"), Q2.ravel(order="F")])
    blocks = (RLSBlock(3, 1.0, math.inf, 0, 0, 0, 0, 0), RLSBlock(2, 1.0, math.inf, 0, 0, 5, 9, 0))
    out = symmetric_from_upper(cov, blocks)
    S1 = out[:9].reshape(3, 3, order="F")
    S2 = out[9:].reshape(2, 2, order="F")
    np.testing.assert_array_equal(S1, [[0, 1, 2], [1, 4, 5], [2, 5, 8]])
    np.testing.assert_array_equal(S2, [[10, 11], [11, 13]])
    np.testing.assert_array_equal(cov[:9], Q1.ravel(order="F"))  # the input is not changed
