"""``NIMC(noise_sd=)`` keeps a learned inverse's command inside its learned range (issue 26).

A plant of our own, as a user would write it from the README: a valve in milliseconds,
spool position x near 1 mm, force through u|u| (an orifice), u in [0, 2], a sensor
with white noise of 1 % of the operating span. Before the learned-range rule the fuzzy
NIMC with ``noise_sd`` left its region at t = 8.7 ms (the noise rule stopped at its
floor, where the command's noise rms was half the learned x'' range) while the exact
NIMC tracked.
"""

import copy

import casadi as ca
import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, Adaptation, ExactInverse
from nimc_toolbox.controllers._noise_bandwidth import (
    BANDWIDTH_STEP,
    INNER_FLOOR,
    command_noise_response,
)
from nimc_toolbox.controllers._noise_range import (
    RANGE_RATIO,
    authority_range,
    command_noise_rms,
    learned_command_range,
    range_limited_bandwidth,
)
from nimc_toolbox.design import IdentificationRecipe, identify
from nimc_toolbox.filters import DiscreteFilter, design_filter
from nimc_toolbox.plants import Plant
from nimc_toolbox.references import square

SPAN = 1e-3
SD = 0.01 * SPAN
DT = 0.1  # ms
U_LIMIT = [(0.0, 2.0)]


def valve() -> Plant:
    """x'' + c x' + k x = g u|u| (time in ms, x in m), x in [0.5, 1.5] mm, u in [0, 2]."""
    return Plant(
        lambda d, u, p: d[2] + p.c * d[1] + p.k * d[0] - p.g * u[0] * ca.fabs(u[0]),
        order=2,
        outputs=["x"],
        inputs=["u"],
        parameters={"c": 0.9, "k": 0.3, "g": 3e-4},
        operating_range=[(0.5e-3, 1.5e-3)],
        input_range=[(0.0, 2.0)],
        time_unit="ms",
        name="valve",
    )


FILTER = design_filter(8.0, 0.9)  # 8 ms settling


@pytest.fixture(scope="module")
def fuzzy_inverse():
    recipe = IdentificationRecipe(n_samples=400, integrator="rk")
    return identify(valve(), FILTER, recipe).inverse


def _run(inverse, noise_sd, adaptation=None, t_final=30.0, **sensor):
    c = NIMC(
        FILTER, copy.deepcopy(inverse), adaptation=adaptation, noise_sd=noise_sd, u_limit=U_LIMIT
    )
    ref = square(0.7e-3, 1.3e-3, 40.0)
    res = simulate(valve(), c, ref, DT, t_final, "rk", seed=1, **sensor)
    return c, res


def test_the_learned_range_is_the_top_derivatives_box(fuzzy_inverse):
    box = learned_command_range(fuzzy_inverse, 2, 1)
    np.testing.assert_array_equal(box, fuzzy_inverse.models[0].input_range_[2:3])
    assert learned_command_range(fuzzy_inverse, 3, 1) is None  # no model uses y'''
    # an exact inverse: the inputs' authority over x'' at rest at x = 1 mm, u in [0, 2]
    reach = learned_command_range(ExactInverse(valve()), 2, 1)
    np.testing.assert_allclose(reach, [[-0.3 * 1e-3, 3e-4 * 4.0 - 0.3 * 1e-3]], rtol=1e-12)
    assert authority_range(valve().with_parameters(), 1, 1) is None  # not its order
    unbounded = Plant(
        lambda d, u, p: d[2] + d[1] + d[0] - u[0],
        order=2,
        outputs=["x"],
        inputs=["u"],
        parameters={},
        operating_range=[(0.0, 1.0)],
    )
    assert learned_command_range(ExactInverse(unbounded), 2, 1) is None
    # a state-space plant of two states and relative degree 2: its states are not (x, x')
    internal = Plant.from_state_space(
        lambda x, u, p: ca.vertcat(x[1] + x[0], -x[0] + u),
        lambda x, p: x[0],
        states=["a", "b"],
        inputs=["u"],
        outputs=["y"],
        operating_range=(-1.0, 1.0),
        input_range=[(-1.0, 1.0)],
    )
    assert authority_range(internal, 2, 1) is None


def test_the_range_rule_is_the_largest_step_within_its_ratio():
    def norm(lam):  # a command noise rms that grows as λ², like K_0 = λ²
        return np.array([lam**2])

    dt, speed, sd = 0.1, 0.5, np.array([1e-5])
    box = np.array([[-1e-3, 1e-3]])
    bw = range_limited_bandwidth(0.3, dt, speed, sd, box, norm)
    fits = [0.3 * BANDWIDTH_STEP**j for j in range(60)]
    fits = [b for b in fits if sd[0] * norm(b / dt)[0] <= RANGE_RATIO * 1e-3]
    assert bw == pytest.approx(fits[0], rel=1e-12)
    # the floor (1 filter speed) holds, an unbounded range bounds nothing
    assert range_limited_bandwidth(0.3, dt, speed, sd * 1e6, box, norm) == pytest.approx(speed * dt)
    unbounded = np.array([[-np.inf, np.inf]])
    assert range_limited_bandwidth(0.3, dt, speed, sd, unbounded, norm) == 0.3


def test_the_command_noise_rms_is_the_commands_spread_under_white_noise():
    """σ ||h|| against the command's sample std on 20 000 samples of white noise."""
    c = NIMC(FILTER, ExactInverse(valve()), noise_sd=SD)
    c.reset(DT, np.array([1e-3]))
    lam = 0.15 / DT
    path = (2, DT, c.estimator, c.discrete_filter, c.a0, c.feedback)
    h = command_noise_response(2, DT, lam, c.estimator, c.discrete_filter, c.a0, c.feedback)
    noise = np.random.default_rng(3).normal(0.0, SD, 20_000)
    w = np.convolve(noise, h[:, 0])[: noise.size]
    assert np.std(w[len(h) :]) == pytest.approx(SD * command_noise_rms(path, lam)[0], rel=0.05)


@pytest.mark.parametrize("kind", ["exact", "fuzzy", "adaptive"])
def test_a_nimc_on_a_noisy_valve_keeps_its_command_in_range(fuzzy_inverse, kind):
    inverse = ExactInverse(valve()) if kind == "exact" else fuzzy_inverse
    law = Adaptation() if kind == "adaptive" else None
    _c0, clean = _run(inverse, None, law)
    c, res = _run(inverse, SD, law, measurement_noise=SD)
    m, m0 = res.metrics()["x"], clean.metrics()["x"]
    assert res.verdict.kind.value == "tracking", res.verdict
    assert res.mse[0] / SPAN**2 < 1e-3
    assert m["u_peak"] <= 2.0 * m0["u_peak"]
    # the smoother's flip rule aims at 0.3; measured 0.29-0.31 here (0.54 for the exact
    # NIMC before the rule, at the noise rule's floor)
    assert m["chatter"] <= 0.35
    lo, hi = learned_command_range(inverse, 2, 1)[0]
    w = res.signals["features"][:, 0, 2]
    assert np.mean((w >= lo) & (w <= hi)) >= 0.99  # the command stays where it was learned
    speed = DiscreteFilter(FILTER, DT).fastest_pole
    assert c.inner_bandwidth_used < INNER_FLOOR * speed * DT  # the rule went below the floor
