"""Input limits on every controller: the plant never sees more, and the run says so."""

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, PID, PIDFLC, ExactInverse
from nimc_toolbox.controllers._limits import input_limits
from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import seed_plant

F = design_filter(1.5, 0.9)


def test_input_limits_forms():
    lim = input_limits(2.0, 2)
    np.testing.assert_array_equal(lim.low, [-2.0, -2.0])
    lim = input_limits([(0.0, 5.0)], 2)
    np.testing.assert_array_equal(lim.high, [5.0, 5.0])
    lim = input_limits([1.0, 3.0], 2, du_limit=10.0)
    u, hit = lim.apply(np.array([5.0, 0.05]), np.zeros(2), 0.01)
    np.testing.assert_allclose(u, [0.1, 0.05])  # rate: 10/s * 0.01 s
    np.testing.assert_array_equal(hit, [True, False])
    # one input: a flat (low, high) is its pair, as the CLI's "0:5" (two values can
    # not be one magnitude per input); two inputs: a flat pair stays two magnitudes
    np.testing.assert_array_equal(input_limits((0, 5), 1).low, [0.0])
    np.testing.assert_array_equal(input_limits("0:5", 1).high, [5.0])
    for bad, match in [
        (0.0, "> 0"),
        ((0, 5, 6), "nested"),
        ([(3.0, 1.0)], "low < high"),
        (True, "number"),
        ("big", "write U"),
        ("5:0", "low < high"),
    ]:
        with pytest.raises(InvalidParameterError, match=match):
            input_limits(bad, 1)


@pytest.mark.parametrize("kind", ["nimc", "pid", "pidflc"])
def test_applied_input_never_exceeds_the_limit_and_saturation_is_reported(kind):
    plant = seed_plant("pendulum")
    limit = 0.5  # the exact inverse needs about 1.2 at each step of the square wave
    c = {
        "nimc": lambda: NIMC(F, ExactInverse(plant), u_limit=limit),
        "pid": lambda: PID(F, 20.0, 40.0, 2.0, u_limit=limit),
        "pidflc": lambda: PIDFLC(F, ke=2.0, kd=0.5, ku=5.0, ki=5.0, u_limit=limit),
    }[kind]()
    free = simulate(plant, c, "square", 0.01, 10.0, "rk")
    assert np.abs(free.u).max() <= limit + 1e-15
    m = free.metrics()["theta"]
    assert 0.0 < m["saturated"] < 1.0
    assert m["saturated"] == pytest.approx(np.mean(free.signals["saturated"][:, 0]))
    assert not free.diverged and np.all(np.isfinite(free.mse))


def test_unlimited_run_reports_no_saturation():
    plant = seed_plant("pendulum")
    res = simulate(plant, NIMC(F, ExactInverse(plant)), "square", 0.01, 2.0, "rk")
    assert res.metrics()["theta"]["saturated"] == 0.0
    assert np.abs(res.u).max() > 0.5  # the same loop without a limit needs more


def test_a_controllers_repr_names_its_limits():
    """The repr is what run records, reports and exported C headers say of the controller."""
    plant = seed_plant("inverted_pendulum")
    limited = NIMC(F, ExactInverse(plant), u_limit=[(-2.5, 3.0)], du_limit=60.0)
    assert repr(limited).endswith("u_limit=[(-2.5, 3)], du_limit=[60])")
    assert "u_limit" not in repr(NIMC(F, ExactInverse(plant)))
    assert repr(PID(F, kp=1.0, ki=0.0, kd=0.0, u_limit=4.0)).endswith("u_limit=[(-4, 4)])")
    rate_only = PIDFLC(F, ke=1.0, kd=0.1, ku=10.0, ki=0.0, du_limit=5.0)
    assert repr(rate_only).endswith("du_limit=[5])") and "u_limit=[(" not in repr(rate_only)
    assert input_limits(None, 2).describe() == ""
