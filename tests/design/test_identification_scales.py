"""Identification in the plant's own scales, checked in closed loop (issue 25, items 1, 2, 6).

The central test scales a plant's time and output by 1e3 and asks for the same
normalised results from the default recipe: samples, validation, tracking of the fuzzy,
adaptive (supervised) and literal adaptive NIMC.
"""

import copy
import dataclasses
import warnings

import casadi as ca
import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, Adaptation, SupervisedStrategy
from nimc_toolbox.design import IdentificationRecipe, identify
from nimc_toolbox.design._scales import excitation_limits, feasible_region
from nimc_toolbox.exceptions import (
    IdentificationError,
    InvalidParameterError,
    ValidationWarning,
)
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant
from nimc_toolbox.references import square


def duffing(ct=1.0, cy=1.0, **values):
    """y'' + c y' + k y + a y^3 = b u, with time stretched ct times and the output cy times.

    With tau = ct t (B's durations ct times A's) and Y = cy y:
    f_B(Y, Y', Y'', u) = f_A(Y / cy, ct Y' / cy, ct^2 Y'' / cy, u).
    """
    p = {"c": 1.2, "k": 2.0, "a": 1.0, "b": 1.5} | values

    def f(d, u, q):
        y, yd, ydd = d[0] / cy, d[1] * ct / cy, d[2] * ct**2 / cy
        return ydd + q.c * yd + q.k * y + q.a * y**3 - q.b * u

    return Plant(
        f,
        order=2,
        outputs=["y"],
        inputs=["u"],
        parameters=p,
        operating_range=[(-0.5 * cy, 0.5 * cy)],
        name=f"duffing x{ct:g}/{cy:g}",
    )


RECIPE = IdentificationRecipe(n_mf=3, integrator="rk")


def normalised_runs(ct, cy):
    nominal = duffing(ct, cy)
    F = design_filter(1.5 * ct, 0.9)
    ident = identify(nominal, F, RECIPE)
    drifted = duffing(ct, cy, b=1.1, c=0.8)
    ref = square(-0.4 * cy, 0.4 * cy, 8.0 * ct)
    out = {}
    for name, law in (
        ("fuzzy", None),
        ("adaptive", SupervisedStrategy()),
        ("literal", Adaptation()),
    ):
        c = NIMC(F, copy.deepcopy(ident.inverse), adaptation=law)
        res = simulate(drifted, c, ref, ident.dt, 16.0 * ct, "rk")
        out[name] = float(res.mse[0]) / cy**2
    return ident, out


@pytest.fixture(scope="module")
def scaled_pair():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return normalised_runs(1.0, 1.0), normalised_runs(1e3, 1e3)


def test_time_and_output_scaled_by_1e3_give_the_same_normalised_results(scaled_pair):
    (a, ra), (b, rb) = scaled_pair
    assert a.targets.shape == b.targets.shape  # samples from settling times and coverage
    assert b.dt == pytest.approx(a.dt * 1e3, rel=1e-9)  # ts / 150 in each plant's time
    assert b.hold[0] == pytest.approx(a.hold[0] * 1e3, rel=1e-9)
    assert a.validation.passed and b.validation.passed
    assert b.validation.nmse == pytest.approx(a.validation.nmse, rel=1e-3)
    np.testing.assert_allclose(np.asarray(b.region) / 1e3, a.region, rtol=1e-12)
    for name in ("fuzzy", "adaptive", "literal"):
        assert rb[name] == pytest.approx(ra[name], rel=1e-3), name
    assert ra["adaptive"] <= ra["fuzzy"]  # the drifted plant: adaptation helps


def test_the_result_says_what_was_checked(scaled_pair):
    (a, _), _ = scaled_pair
    v = a.validation
    assert v.exact_nmse is not None and v.nmse <= max(10 * v.exact_nmse, 1e-4)
    assert a.attempts[0]["validation_nmse"] == v.nmse
    assert 0 < a.coverage[0].covered <= 1 and a.coverage[0].support.shape == (27,)
    assert a.inverse.operating_range == ((-0.5, 0.5),)


def tanh_plant(b=0.5):
    return Plant(
        lambda d, u, p: d[2] + 1.2 * d[1] + 4.0 * d[0] - 4.0 * p.b * ca.tanh(u),
        order=2,
        outputs=["y"],
        inputs=["u"],
        parameters={"b": b},
        operating_range=[(-0.4, 0.4)],
        input_range=[(-2.5, 2.5)],
    )


def test_the_region_is_widened_only_as_far_as_the_input_holds_the_plant():
    plant = tanh_plant()  # at rest y = b tanh(u): 2x the range (|y| = 0.8) is out of reach
    region = feasible_region(plant, 2.0, excitation_limits(plant))
    assert 1.0 <= region.factor < 2.0 and "widened" in region.note
    lo, hi = region.pairs()[0]
    assert 0.4 <= hi < 0.5 and lo == pytest.approx(-hi)
    strong = tanh_plant(b=5.0)
    wide = feasible_region(strong, 2.0, excitation_limits(strong))
    assert wide.factor == 2.0 and wide.note == ""
    # u_limit: y = 0.8 at rest needs u = atanh(0.16) = 0.16 > 0.1 (an equilibrium exists)
    limited = feasible_region(strong, 2.0, excitation_limits(strong, [(-0.1, 0.1)]))
    assert 1.0 <= limited.factor < 2.0 and "takes u" in limited.note


def test_a_range_the_limits_cannot_hold_is_refused_before_any_run():
    plant = tanh_plant(b=0.3)  # |y| = 0.4 needs tanh(u) = 1.33
    with pytest.raises(InvalidParameterError, match="cannot be held at rest"):
        identify(plant, design_filter(3.0, 0.9), RECIPE)
    with pytest.raises(InvalidParameterError, match=r"region=.*cannot be held"):
        identify(tanh_plant(), design_filter(3.0, 0.9), IdentificationRecipe(region=[(-1, 1)]))
    with pytest.raises(InvalidParameterError, match="u_limit"):
        identify(tanh_plant(), design_filter(3.0, 0.9), RECIPE, u_limit=[(3.0, 4.0)])


def test_a_diverging_validation_raises_with_what_was_tried():
    # widths below the centre spacing with few samples: the loop diverges (measured)
    recipe = IdentificationRecipe(n_mf=5, sigma=0.3, integrator="rk", refine=0, n_samples=300)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(IdentificationError, match=r"diverged.*tried 300 samples, n_mf 5"):
            identify(duffing(), design_filter(1.5, 0.9), recipe)


def test_a_failed_validation_is_refined_and_reported():
    F = design_filter(1.5, 0.9)
    poor = IdentificationRecipe(n_mf=3, margin=0.0, integrator="rk", n_samples=150, refine=0)
    with pytest.warns(ValidationWarning, match="exceeds"):
        first = identify(duffing(), F, poor)
    assert not first.validation.passed and np.isfinite(first.validation.nmse)
    assert any("validation failed" in n for n in first.notes)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        refined = identify(duffing(), F, dataclasses.replace(poor, refine=3, refine_ridge=None))
    assert len(refined.attempts) > 1
    assert refined.attempts[0]["validation_nmse"] == pytest.approx(first.validation.nmse)
    assert refined.validation.nmse == min(a["validation_nmse"] for a in refined.attempts)
    assert refined.validation.passed and refined.attempts[-1]["n_samples"] == 300
    assert all(a["ridge"] is None for a in refined.attempts)


def test_a_failed_least_squares_fit_is_refitted_with_a_ridge_on_the_same_data():
    # 27 rules from 150 samples, no more allowed (max_samples): eq 2.41-2.42 fails twice
    # (nMSE 0.18, exact 2.5e-7, measured); the same data shrunk toward their affine trend
    # pass (8.7e-7) without a new run
    F = design_filter(1.5, 0.9)
    poor = IdentificationRecipe(
        n_mf=3, margin=0.0, integrator="rk", n_samples=150, max_samples=150, refine=3
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = identify(duffing(), F, poor)
    first, twice, third = res.attempts[:3]
    assert [a["ridge"] for a in res.attempts] == [None, None, 1.0]
    assert first["n_samples"] == twice["n_samples"] == third["n_samples"] == 150
    assert not first["passed"] and not twice["passed"] and third["passed"]
    assert res.validation.nmse == third["validation_nmse"] < 1e-2 * first["validation_nmse"]
    assert res.inverse.models[0].ridge_ == 1.0
    given = identify(duffing(), F, dataclasses.replace(poor, ridge=1.0, refine=0))
    assert given.attempts[0]["validation_nmse"] == pytest.approx(third["validation_nmse"])
    with pytest.raises(InvalidParameterError, match="refine_ridge"):
        IdentificationRecipe(refine_ridge=0.0)


def test_recipe_settings_are_checked():
    with pytest.raises(InvalidParameterError, match="time_unit"):
        IdentificationRecipe(time_unit="minutes")
    with pytest.raises(InvalidParameterError, match="min_covered"):
        IdentificationRecipe(min_covered=0.0)
    with pytest.raises(InvalidParameterError, match="refine"):
        IdentificationRecipe(refine=-1)
    seed = IdentificationRecipe.dissertation(integrator="rk")
    assert (seed.dt, seed.hold, seed.time_unit, seed.grow) == (0.01, (0.5, 2.0), "seconds", False)
