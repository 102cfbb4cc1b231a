"""solver="cholesky" (the Gram route) against independent references (numpy's SVD, lstsq, inv).

What it must equal: on a full-rank regressor the unique least-squares solution (eq
2.41) to round-off; on any regressor the ridge solution ``V diag(s / (s^2 + mu)) U^T y``
with ``mu = max(n, L) * eps * s_max^2``, computed here from numpy's SVD; where the
singular values are either far above ``sqrt(mu)`` or at round-off (an exact column
dependence), that is eq 2.42's minimum-norm solution too. The covariance is
``(P^T P + delta I)^-1``; the rank counts the singular values with ``s^2 > mu``.
"""

import warnings

import numpy as np
import pytest

from nimc_toolbox.design import IdentificationRecipe
from nimc_toolbox.exceptions import (
    IllConditionedWarning,
    InvalidParameterError,
    NonFiniteError,
    NumericalError,
)
from nimc_toolbox.fuzzy import (
    AUTO_CHOLESKY_PARAMS,
    FBFRegressor,
    batch_least_squares,
    batch_least_squares_shared,
    fbf_basis,
    fit_shared,
    grid_centres,
)
from nimc_toolbox.fuzzy import _gram_kernel as gram
from nimc_toolbox.fuzzy._least_squares import resolve_solver

from .test_least_squares_solvers import _full_rank

DELTA = 1e-6
EPS = np.finfo(float).eps


def _dependent():
    P, y = _full_rank()
    P = P.copy()
    P[:, 7] = P[:, 3] - 2.0 * P[:, 11]  # rank 29, the gap clean
    return P, y


def _graded():
    """Singular values spread over 1 .. 1e-9: many between sqrt(mu) and the SVD's cut-off."""
    rng = np.random.default_rng(12)
    U, _ = np.linalg.qr(rng.standard_normal((200, 40)))
    V, _ = np.linalg.qr(rng.standard_normal((40, 40)))
    s = np.logspace(0, -9, 40)
    return (U * s) @ V.T, rng.standard_normal(200)


def _unreached():
    """A 2-input, 7-term FBF basis on data in one corner: far rules get no weight."""
    rng = np.random.default_rng(11)
    centres = np.tile(grid_centres(7, (-6.0, 6.0)), (2, 1))
    z = rng.uniform(-6.0, -2.0, size=(400, 2))
    P = fbf_basis(z, centres, np.full(2, 1.0))
    return P, np.sin(z[:, 0]) + 0.1 * z[:, 1] ** 2


def _wide():
    rng = np.random.default_rng(13)
    return rng.random((20, 35)), rng.standard_normal(20)


def _ridge_reference(P, y, mu):
    U, s, Vt = np.linalg.svd(P, full_matrices=False)
    return Vt.T @ ((s / (s * s + mu)) * (U.T @ y))


def _mu(P):
    s = np.linalg.svd(P, compute_uv=False)
    return max(P.shape) * EPS * s[0] ** 2, s


def test_full_rank_is_the_unique_least_squares_solution():
    P, y = _full_rank()
    res = batch_least_squares(P, y, DELTA, solver="cholesky")
    want = np.linalg.solve(P.T @ P, P.T @ y)  # eq 2.41, independent of LAPACK's lstsq
    scale = np.abs(want).max()  # round-off: eps * cond(P^T P) relative to theta's size
    np.testing.assert_allclose(res.theta, want, rtol=1e-10, atol=1e-11 * scale)
    lstsq = np.linalg.lstsq(P, y, rcond=None)[0]
    np.testing.assert_allclose(res.theta, lstsq, rtol=1e-10, atol=1e-11 * scale)
    assert res.rank == 30 and res.solver == "cholesky"
    cond = np.linalg.cond(P.T @ P)
    assert cond / 30 <= res.cond <= 30 * cond  # a 1-norm estimate of the 2-norm cond


@pytest.mark.parametrize("case", [_full_rank, _dependent, _graded, _unreached, _wide])
def test_each_case_is_the_ridge_solution_with_the_stated_shift(case):
    P, y = case()
    mu, s = _mu(P)
    res = batch_least_squares(P, y, DELTA, solver="cholesky")
    assert res.shift == pytest.approx(mu, rel=1e-6)  # the power iteration converged
    want = _ridge_reference(P, y, res.shift)
    # directions at round-off (s ~ eps * s_max: the exact dependence, rules no sample
    # reaches) are noise in any factorisation, and so is their ridge share s / mu
    at_roundoff = case in (_dependent, _unreached)
    rel = 1e-4 if at_roundoff else 1e-8
    assert np.linalg.norm(res.theta - want) <= rel * np.linalg.norm(want)
    np.testing.assert_allclose(P @ res.theta, P @ want, rtol=0, atol=1e-9 * np.abs(y).max())
    exact = int((s * s > res.shift).sum())
    assert abs(res.rank - exact) <= (1 if case is _graded else 0)  # dpstrf's estimate
    np.testing.assert_allclose(
        res.Q, np.linalg.inv(P.T @ P + DELTA * np.eye(P.shape[1])), rtol=1e-6, atol=1e-9 / DELTA
    )
    assert np.array_equal(res.Q, res.Q.T) and res.singular_values.size == 0
    resid = y - P @ res.theta
    assert res.residual_rms == pytest.approx(np.sqrt(np.mean(resid**2)), rel=1e-9)


def test_a_clean_gap_gives_the_minimum_norm_solution():
    """Exact dependence: the ridge keeps s / mu of the null direction (s ~ 1e-15 |P|)."""
    P, y = _dependent()
    res = batch_least_squares(P, y, DELTA, solver="cholesky")
    want, *_ = np.linalg.lstsq(P, y, rcond=max(P.shape) * EPS)  # eq 2.42
    mu, s = _mu(P)
    bound = 2 * s[-1] / mu * np.linalg.norm(y)  # the null direction's ridge share
    assert np.linalg.norm(res.theta - want) <= bound < 1e-3 * np.linalg.norm(want)
    assert res.rank == 29 and res.cond == np.inf


def test_graded_spectrum_differs_from_the_minimum_norm_rule_as_documented():
    P, y = _graded()
    res = batch_least_squares(P, y, DELTA, solver="cholesky")
    svd = batch_least_squares(P, y, DELTA, solver="svd")
    mu, s = _mu(P)
    assert svd.rank == 40 and res.rank <= int((s * s > mu).sum()) + 1 < 40
    assert np.linalg.norm(res.theta) < 1e-2 * np.linalg.norm(svd.theta)
    assert svd.residual_rms < res.residual_rms < 1.05 * svd.residual_rms


def test_shared_outputs_are_the_single_fits_with_own_covariances():
    P, y = _unreached()
    Y = np.column_stack([y, np.cos(y), -2.0 * y])
    results = batch_least_squares_shared(P, Y, DELTA, solver="cholesky")
    for j, r in enumerate(results):
        one = batch_least_squares(P, Y[:, j], DELTA, solver="cholesky")
        np.testing.assert_allclose(r.theta, one.theta, rtol=1e-12, atol=1e-14)
        np.testing.assert_array_equal(r.Q, one.Q)
        assert r.shift == one.shift and r.rank == one.rank
    results[0].Q[0, 0] += 1.0
    assert results[1].Q[0, 0] != results[0].Q[0, 0]


def test_inputs_are_not_mutated():
    P, y = _unreached()
    P0, y0 = P.copy(), y.copy()
    batch_least_squares(P, y, DELTA, solver="cholesky")
    assert np.array_equal(P, P0) and np.array_equal(y, y0)


def test_zero_regressor_gives_zero_theta_and_the_prior_covariance():
    res = batch_least_squares(np.zeros((10, 4)), np.ones(10), DELTA, solver="cholesky")
    assert np.array_equal(res.theta, np.zeros(4)) and res.rank == 0
    np.testing.assert_allclose(res.Q, np.eye(4) / DELTA, rtol=1e-12)


def test_a_failing_factorisation_is_a_numerical_error(monkeypatch):
    monkeypatch.setattr(gram, "gram_shift", lambda n, L, g: -1.0)  # G - I: indefinite
    P, y = _dependent()
    with pytest.raises(NumericalError, match=r"cholesky.*not positive definite"):
        batch_least_squares(P, y, DELTA, solver="cholesky")


def test_a_pivot_below_half_the_shift_is_a_failed_factorisation():
    """Exactly, G + shift I has pivots >= shift for G >= 0; rounding beyond it is refused."""
    shift = 1e-6
    Vq, _ = np.linalg.qr(np.random.default_rng(16).standard_normal((6, 6)))
    G = (Vq * np.array([3.0, 2.0, 1.0, 0.5, 0.1, -0.9 * shift])) @ Vq.T  # one eig -0.9 shift
    assert gram._cholesky(np.triu(G), shift) is None  # pivots positive, the last < shift/2
    G[np.diag_indices(6)] += shift  # now >= 0.1 shift ... PSD: accepted
    U = gram._cholesky(np.triu(G), shift)
    assert U is not None
    np.testing.assert_allclose(U.T @ U, G + shift * np.eye(6), rtol=0, atol=1e-13)


def test_bad_input_is_refused_by_name():
    P, y = _full_rank()
    with pytest.raises(InvalidParameterError, match=r"solver must be one of .*got 'chol'"):
        batch_least_squares(P, y, DELTA, solver="chol")
    bad = P.copy()
    bad[3, 4] = np.nan
    with pytest.raises(NonFiniteError, match=r"P must be finite.*\(3, 4\)"):
        batch_least_squares(bad, y, DELTA, solver="cholesky")
    with pytest.raises(InvalidParameterError, match="Y must have shape"):
        batch_least_squares_shared(P, np.ones((5, 2)), DELTA, solver="cholesky")
    with pytest.raises(InvalidParameterError, match="solver must be one of"):
        FBFRegressor(input_range=[[0, 1]]).fit(np.zeros((5, 1)), np.zeros(5), solver="x")
    with pytest.raises(InvalidParameterError, match=r"solver must be one of .*got 'x'"):
        IdentificationRecipe(solver="x")


def test_auto_takes_cholesky_from_the_stated_size_on():
    assert resolve_solver("auto", AUTO_CHOLESKY_PARAMS - 1) == "qr"
    assert resolve_solver("auto", AUTO_CHOLESKY_PARAMS) == "cholesky"
    assert resolve_solver("svd", 10**6) == "svd"
    P, y = _full_rank()
    assert batch_least_squares(P, y, DELTA).solver == "qr"


def test_a_large_fbf_fit_defaults_to_cholesky_and_says_so():
    """1000 rules (3 inputs x 10 terms) on data along a curve: rank-deficient."""
    rng = np.random.default_rng(14)
    t = rng.uniform(-1, 1, 1500)
    X = np.column_stack([t, t**2, np.sin(3 * t)])
    y = np.cos(2 * t)
    model = FBFRegressor(n_mf=10, input_range=[[-1, 1]] * 3)
    with pytest.warns(IllConditionedWarning, match="ridge solution with shift"):
        model.fit(X, y)
    assert model.n_rules_ == AUTO_CHOLESKY_PARAMS
    twin = FBFRegressor(n_mf=10, input_range=[[-1, 1]] * 3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IllConditionedWarning)
        fit_shared([twin], X, y[:, None], solver="cholesky")
    np.testing.assert_array_equal(model.theta_, twin.theta_)
    assert model.rank_ == twin.rank_ < model.n_rules_
    assert model.fit_residual_rms_ < 1e-3 * np.abs(y).max()


def test_the_recipe_solver_reaches_the_fit(monkeypatch):
    import nimc_toolbox.design._identification as identification
    from nimc_toolbox.design import identify
    from nimc_toolbox.filters import design_filter
    from nimc_toolbox.plants import Plant

    class Stop(Exception):
        pass

    seen = []

    def spy(models, X, Y, *, solver):
        seen.append(solver)
        raise Stop

    monkeypatch.setattr(identification, "fit_shared", spy)
    tank = Plant(  # a level in centimetres over minutes: h' = -h / 3 + 2 u
        lambda d, u, p: d[1] + d[0] / 3.0 - 2.0 * u[0],
        order=1,
        outputs=["h"],
        inputs=["u"],
        parameters={},
        operating_range=[(10.0, 30.0)],
        input_range=[(0.0, 20.0)],
    )
    recipe = IdentificationRecipe(solver="svd", n_samples=200, validate=False)
    with pytest.raises(Stop):
        identify(tank, design_filter(2.0, order=1), recipe)
    assert seen == ["svd"]


@pytest.mark.parametrize("L", [1, 255, 600])
def test_the_covariance_is_mirrored_in_place_with_the_numbers_of_triu(L):
    """The inverse's lower triangle copied from its upper one block by block (no L x L
    temporaries): the same bits as np.triu(M) + np.triu(M, 1).T, across block edges."""
    from scipy.linalg import lapack

    from nimc_toolbox.fuzzy._gram_kernel import _inverse

    rng = np.random.default_rng(L)
    A = rng.standard_normal((L + 3, L))
    U = np.asfortranarray(np.linalg.cholesky(A.T @ A + np.eye(L)).T)
    Qi, _ = lapack.dpotri(U.copy(order="F"), lower=0)
    upper = np.triu(Qi)
    expected = upper + np.triu(upper, 1).T
    got = _inverse(U.copy(order="F"))
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_allclose(got @ (U.T @ U), np.eye(L), atol=1e-9)  # and it is the inverse


@pytest.mark.parametrize("L", [1, 7, 255, 256, 257, 600])
def test_the_condition_estimate_reads_g_s_upper_triangle_as_the_symmetric_matrix(L):
    """cond(G + shift I) from the factor and G's 1-norm summed block by block from its
    upper triangle (the lower one holds garbage here): LAPACK's estimate of the dense
    matrix's 1-norm condition number, the norm itself exact."""
    from scipy.linalg import lapack

    from nimc_toolbox.fuzzy._gram_kernel import _cholesky, _condition, _gram

    rng = np.random.default_rng(L)
    P = rng.standard_normal((L + 5, L)) * rng.uniform(0.1, 3.0, L)
    G = _gram(P)
    full = np.triu(G) + np.triu(G, 1).T
    G[np.tril_indices(L, -1)] = 1e6  # the unread triangle
    U = _cholesky(G, 0.1)
    rcond, _ = lapack.dpocon(U, float(np.abs(full).sum(axis=0).max()) + 0.1)
    assert _condition(U, G, 0.1) == pytest.approx(1.0 / rcond, rel=1e-12)
    exact = np.linalg.cond(full + 0.1 * np.eye(L), 1)
    assert exact / 3 <= _condition(U, G, 0.1) <= exact * (1 + 1e-9)  # an estimate from below
