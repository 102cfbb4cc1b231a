"""The identification's knobs where users need them: compare(recipe=...) and the CLI."""

import argparse

import numpy as np
import pytest

from nimc_toolbox import compare
from nimc_toolbox.cli._common import parse_u_limit, recipe_from_args
from nimc_toolbox.design import IdentificationRecipe
from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant
from nimc_toolbox.references import square

TANK = Plant(
    lambda d, u, p: d[1] + p.k * d[0] - 0.8 * u,
    order=1,
    outputs=["h"],
    inputs=["q"],
    parameters={"k": 0.5},
    operating_range=[(0.8, 1.6)],
    input_range=[(0.0, 5.0)],
)


def test_compare_identifies_with_the_given_recipe_at_its_own_dt():
    recipe = IdentificationRecipe(n_samples=200, n_mf=3, integrator="rk", refine=0)
    F = design_filter(2.0, order=1)
    c = compare(
        TANK, F, square(0.9, 1.5, 8.0), dt=0.02, t_final=8.0, integrator="rk",
        controllers=("fuzzy",), recipe=recipe, progress=False, u_limit=[(0.0, 3.0)],
    )  # fmt: skip
    ident = c.design["identification"]
    assert ident["samples"] == 200 and ident["dt"] == 0.02 and ident["rules"] == [9]
    assert ident["validation_passed"] and len(ident["attempts"]) == 1
    assert c.runs["nominal", "fuzzy"].u.max() <= 3.0  # the asymmetric limit reached the loop
    with pytest.raises(InvalidParameterError, match="recipe must be an IdentificationRecipe"):
        compare(TANK, F, "square", recipe={"n_samples": 10}, controllers=("fuzzy",))


def test_u_limit_and_region_options():
    assert parse_u_limit("2.5") == 2.5 and parse_u_limit(None) is None
    assert parse_u_limit("0:5") == [(0.0, 5.0)]
    assert parse_u_limit("-1:1,0.5:2") == [(-1.0, 1.0), (0.5, 2.0)]
    for bad in ("5:0", "a:b", "-2", "1:"):
        with pytest.raises(InvalidParameterError, match="--u-limit"):
            parse_u_limit(bad)
    args = argparse.Namespace(region="0.9:1.5", ident_samples=300)
    recipe = recipe_from_args(args, dt=0.002, integrator="rk")
    assert recipe.region == ((0.9, 1.5),) and recipe.n_samples == 300 and recipe.dt == 0.002
    with pytest.raises(InvalidParameterError, match="--samples must be >= 10"):
        recipe_from_args(argparse.Namespace(region=None, ident_samples=3))
    assert np.isclose(recipe_from_args(argparse.Namespace()).min_covered, 0.8)
