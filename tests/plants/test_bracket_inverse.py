"""The bracketed scalar inverse (plants._bracket): one input, a finite input_range.

A user trial: on a piezo stage behind tanh(v) and a heater through sqrt(max(P, 0)) the
exact-inverse NIMC cost 41-48 ms a sample where the demand was beyond the input's reach
(the multi-start Newton search, ~22 ms a call, found nothing), and the compiled engines
fell back to Python. The bracket decides by a sign scan and a safeguarded Newton in SX.
"""

import copy
import pickle

import casadi as ca
import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.exceptions import NotInvertibleError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import (
    OUT_OF_REACH,
    ROOT_FOUND,
    UNDECIDED,
    Plant,
    PlantInverse,
    bracket_inverse,
    bracketable,
)

from ..own_plants import piezo_stage, readme_tank, sqrt_heater, squared_heater


def _points(plant, m, top, seed=0):
    rng = np.random.default_rng(seed)
    lo, hi = plant.operating_range[0]
    D = np.zeros((m, 1, plant.order + 1))
    D[:, 0, 0] = rng.uniform(lo, hi, m)
    D[:, 0, 1] = rng.normal(0.0, 0.3 * (hi - lo), m)
    D[:, 0, -1] = rng.uniform(-top, top, m)
    return D


def _searched(plant):
    old = PlantInverse(plant)
    old.bracket = None  # the multi-start search alone (main's path)
    return old


@pytest.mark.parametrize(("make", "top"), [(piezo_stage, 1.2 * 8e-5), (sqrt_heater, 150.0)])
def test_the_bracket_takes_the_multi_start_root_and_knows_when_there_is_none(make, top):
    plant = make()
    new, old = PlantInverse(plant), _searched(plant)
    D = _points(plant, 60, top)
    counts = {"same": 0, "none": 0, "found_more": 0}
    for Dk in D:
        try:
            u_old = float(old(Dk)[0])
        except NotInvertibleError:
            u_old = None
        try:
            u_new = float(new(Dk)[0])
        except NotInvertibleError:
            assert u_old is None  # out of reach for both
            counts["none"] += 1
            continue
        f = float(plant.residual_function(Dk.T.ravel(), u_new, plant.p))
        assert abs(f) <= 1e-9 * (1 + np.abs(Dk).max() + abs(u_new))
        lo, hi = plant.input_range[0]
        assert lo <= u_new <= hi
        if u_old is None:  # a root the multi-start Newton missed (sqrt near P = 0)
            counts["found_more"] += 1
        else:  # the same root to the search's tolerance (its |f| <= 1e-12)
            assert abs(u_new - u_old) <= 1e-5 * (1 + abs(u_old))
            counts["same"] += 1
    assert counts["same"] >= 10 and counts["none"] >= 5  # both kinds were exercised


def test_a_root_near_the_sqrt_bound_the_search_missed():
    plant = sqrt_heater()
    D = np.array([[366.11524620697924, -17.1078005892809, -25.29649024583641]])
    with pytest.raises(NotInvertibleError):  # main: Newton lands below 0, f flat there
        _searched(plant)(D)
    u = PlantInverse(plant)(D)
    assert 0.4 < u[0] < 0.5  # measured 0.43602
    assert abs(float(plant.residual_function(D.T.ravel(), u, plant.p))) < 1e-9


def test_out_of_reach_is_decided_without_the_multi_start_search(monkeypatch):
    plant = piezo_stage(2.6)
    inv = PlantInverse(plant)

    def forbidden(*args, **kwargs):
        raise AssertionError("the multi-start search ran")

    monkeypatch.setattr(inv, "search", forbidden)
    monkeypatch.setattr(inv, "_warm", forbidden)
    beyond = np.array([[1.0e-5, 0.0, 2.0e-4]])  # x'' beyond b tanh(3) - w^2 x
    with pytest.raises(NotInvertibleError, match="beyond the input's reach"):
        inv(beyond)
    u = inv(np.array([[1.0e-5, 0.0, 1.0e-5]]))
    assert -3.0 < u[0] < 3.0


def test_a_scan_with_two_roots_is_left_to_the_search():
    # y' + y = u^2 - 1 on u in [-2, 2]: two roots of opposite sign, a branch to choose
    plant = Plant(
        lambda d, u, p: d[1] + d[0] - u[0] ** 2 + 1.0,
        order=1, outputs=["y"], inputs=["u"], operating_range=[(0.0, 1.0)],
        input_range=[(-2.0, 2.0)], parameters={},
    )  # fmt: skip
    fn = bracket_inverse(plant)
    _, _, status = fn([0.5, 0.0], plant.p)
    assert int(status) == UNDECIDED
    D = np.array([[0.5, 0.0]])
    np.testing.assert_array_equal(PlantInverse(plant)(D), _searched(plant)(D))


def test_the_function_reports_each_status():
    plant = piezo_stage()
    fn = bracket_inverse(plant)
    u, authority, status = fn([1e-5, 0.0, 0.0], plant.p)  # at rest: tanh(v) = w^2 x / b
    assert int(status) == ROOT_FOUND and float(authority) > 0
    assert float(u) == pytest.approx(np.arctanh(4 * 1e-5 / 8e-5), rel=1e-12)
    u, _, status = fn([1e-5, 0.0, 5e-4], plant.p)
    assert int(status) == OUT_OF_REACH and float(u) == 3.0  # the nearer end
    u, _, status = fn([1e-5, 0.0, -5e-4], plant.p)
    assert int(status) == OUT_OF_REACH and float(u) == -3.0


def test_only_one_input_with_a_finite_range_is_bracketed():
    assert bracketable(piezo_stage()) and bracketable(sqrt_heater())
    assert not bracketable(squared_heater())  # u in [0, inf)
    assert PlantInverse(squared_heater()).bracket is None
    assert not hasattr(PlantInverse(readme_tank()), "bracket")  # affine: closed form


def test_a_batch_is_the_single_calls():
    plant = piezo_stage()
    D = _points(plant, 20, 0.5 * 8e-5, seed=3)
    inv = PlantInverse(plant)
    batch = inv(D)
    singles = np.array([PlantInverse(plant)(Dk) for Dk in D])
    np.testing.assert_allclose(batch, singles, rtol=0, atol=0)


def test_copies_keep_working_and_share_nothing_mutable():
    inv = ExactInverse(sqrt_heater())
    D = np.array([[340.0, 0.0, 0.0]])
    want = inv(D)
    other = copy.deepcopy(inv)
    np.testing.assert_array_equal(other(D), want)
    state = pickle.loads(pickle.dumps(inv._phi.bracket.__getstate__() | {"plant": None}))
    assert state["_call"] is None and state["_function"] is None  # the buffer is not kept
    assert other._phi.bracket._call is not inv._phi.bracket._call
    assert want[0] == pytest.approx(4.0**2, rel=1e-12)  # g sqrt(P) = 40


@pytest.mark.parametrize("make", [piezo_stage, sqrt_heater])
def test_the_exact_nimc_compiles_on_the_bracket(make):
    design = make()
    drifted = design.with_parameters(w=2.6) if design.name == "piezo" else design
    F = design_filter(5.0, 0.9) if design.name == "piezo" else design_filter(3.0, 0.9, order=2)
    dt, t_final = (0.05, 30.0) if design.name == "piezo" else (0.02, 20.0)
    runs = [
        simulate(drifted, NIMC(F, ExactInverse(design)), "square", dt, t_final, engine=e)
        for e in ("numpy", "auto")
    ]
    py, cc = runs
    assert cc.meta["engine"] == "casadi"  # main: python (the check replayed it)
    assert py.signals["saturated"].any()  # the demand went beyond reach somewhere
    np.testing.assert_array_equal(py.signals["saturated"], cc.signals["saturated"])
    scale = np.abs(py.u).max()
    np.testing.assert_allclose(cc.u, py.u, rtol=0, atol=1e-9 * scale)


def test_a_compiled_run_with_an_undecided_scan_replays_on_python():
    plant = Plant(
        lambda d, u, p: d[1] + d[0] - ca.tanh(u[0]) - 0.3 * ca.sin(4.0 * u[0]) - 1.5,
        order=1, outputs=["y"], inputs=["u"], operating_range=[(0.5, 1.5)],
        input_range=[(-3.0, 3.0)], parameters={},
    )  # fmt: skip
    fn = bracket_inverse(plant)
    statuses = {int(fn([y, 0.0], plant.p)[2]) for y in np.linspace(0.5, 1.5, 21)}
    assert UNDECIDED in statuses  # the sine makes several roots for some y
    loop = NIMC(design_filter(1.0, order=1), ExactInverse(plant))
    res = simulate(plant, loop, "square", 0.01, 4.0)
    assert res.meta["engine"] != "casadi"
