"""``IdentificationRecipe(ridge=...)``: the model-based fit shrunk toward the data's trend."""

from __future__ import annotations

import copy
import warnings

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC
from nimc_toolbox.design import IdentificationRecipe, identify
from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.fuzzy._ridge import affine_prior, rule_centres
from nimc_toolbox.plants import Plant
from nimc_toolbox.references import square


def _heater() -> Plant:
    """T in kelvin over hours, heating power through a square: T' = -(T - 293)/tau + g u^2."""
    return Plant(
        lambda d, u, p: d[1] + (d[0] - 293.0) / p.tau - p.g * u[0] ** 2,
        order=1,
        outputs=["T"],
        inputs=["u"],
        parameters={"tau": 0.5, "g": 40.0},
        operating_range=[(320.0, 420.0)],
        input_range=[(0.0, 3.0)],
        name="heater",
    )


def _drifted_run(ridge: float | None):
    plant, F = _heater(), design_filter(1.0, order=1)
    recipe = IdentificationRecipe(ridge=ridge, validate=False)  # the runs below judge it
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ident = identify(plant, F, recipe)
    loop = NIMC(F, copy.deepcopy(ident.inverse), u_limit=[(0.0, 3.0)])
    run = simulate(plant.with_parameters(g=30.0), loop, square(330, 410, 6.0), 0.005, 12.0)
    return ident, run


@pytest.mark.slow  # two identifications of a plant not affine in u: about 70 s
def test_ridge_keeps_the_fuzzy_nimc_on_a_weaker_heater():
    # least squares: consequents -90 ... 9.4 for an input in [0, 3]; the inverse's u
    # falls as the demanded T' rises past the data, the IMC's integral action runs away
    plain, run0 = _drifted_run(None)
    assert run0.verdict.kind.value == "left_region"
    assert plain.inverse.models[0].theta_.min() < -20.0
    shrunk, run1 = _drifted_run(1.0)
    assert run1.verdict.kind.value in ("tracking", "saturated")
    theta = shrunk.inverse.models[0].theta_
    assert -5.0 < theta.min() and theta.max() < 10.0
    # the exact NIMC on the same drifted heater: MSE 8.1 (limited by the input range)
    assert float(run1.mse[0]) < 2.0 * 8.13


def test_the_recipes_ridge_reaches_the_fit(readme_tank):
    F = design_filter(2.0, order=1)
    quick = {"validate": False, "grow": False, "n_samples": 400}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plain = identify(readme_tank(), F, IdentificationRecipe(**quick))
        shrunk = identify(readme_tank(), F, IdentificationRecipe(ridge=3.0, **quick))
    m0, m1 = plain.inverse.models[0], shrunk.inverse.models[0]
    assert m1.ridge_ == 3.0 and getattr(m0, "ridge_", None) in (None, 0.0)
    # same data, another solution: the shrunk one by hand, from the same basis matrix
    X, y = shrunk.features[:, 0, :], shrunk.targets[:, 0]
    np.testing.assert_array_equal(plain.features, shrunk.features)
    P = m1.basis(X)
    theta0 = affine_prior(X, y[:, None], rule_centres(m1.centres_, m1.scale_, m1.offset_))[:, 0]
    lhs = P.T @ P + 3.0 * np.eye(P.shape[1])
    by_hand = np.linalg.solve(lhs, P.T @ y + 3.0 * theta0)
    np.testing.assert_allclose(m1.theta_, by_hand, rtol=1e-6, atol=1e-9)
    assert np.max(np.abs(m1.theta_ - m0.theta_)) > 1e-3


def test_ridge_is_checked_where_the_recipe_is_made():
    with pytest.raises(InvalidParameterError, match="ridge must be > 0"):
        IdentificationRecipe(ridge=-1.0)
    with pytest.raises(InvalidParameterError, match="ridge_prior must be one of"):
        IdentificationRecipe(ridge=1.0, ridge_prior="mean")
    assert IdentificationRecipe().ridge is None  # the dissertation's least squares
    assert IdentificationRecipe.dissertation().ridge is None
    np.testing.assert_equal(IdentificationRecipe(ridge="gcv").ridge, "gcv")
