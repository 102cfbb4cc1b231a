"""Bad input gets a typed error that names the argument, or a recorded event; never NaN.

One case per class of the reliability issue, then a property-based sweep (hypothesis)
of wrong types, shapes and values over the public entry points: whatever comes in,
only the package's own errors come out (``NimcError`` subclasses), and whatever is
accepted gives finite numbers.
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, PID, PIDFLC, Adaptation, ExactInverse
from nimc_toolbox.controllers._limits import input_limits
from nimc_toolbox.exceptions import (
    InvalidParameterError,
    NimcError,
    NonFiniteError,
    ShapeError,
)
from nimc_toolbox.filters import design_filter
from nimc_toolbox.fuzzy import FBFRegressor
from nimc_toolbox.plants import seed_plant
from nimc_toolbox.references import sine, square, steps

F = design_filter(1.5, 0.9)
PLANT = seed_plant("pendulum")


class Wrong:
    """A controller that returns two inputs for a one-input plant."""

    def reset(self, dt, y0):
        pass

    def step(self, r, y):
        return np.zeros(2)


def test_the_runner_refuses_bad_arguments_naming_them():
    c = NIMC(F, ExactInverse(PLANT))
    with pytest.raises(NonFiniteError, match="bound"):
        simulate(PLANT, c, "square", 0.01, 1.0, bound=math.nan)
    with pytest.raises(InvalidParameterError, match="bound must be > 0"):
        simulate(PLANT, c, "square", 0.01, 1.0, bound=-1.0)
    with pytest.raises(InvalidParameterError, match="exceeds the limit"):
        simulate(PLANT, c, "square", 0.01, 1e9)
    with pytest.raises(ShapeError, match="returned an input of shape"):
        simulate(PLANT, Wrong(), "square", 0.01, 1.0)
    with pytest.raises(InvalidParameterError, match="controller must implement"):
        simulate(PLANT, object(), "square", 0.01, 1.0)


def test_settings_objects_refuse_wrong_types():
    with pytest.raises(InvalidParameterError, match="learn must be True or False"):
        Adaptation(learn="no")
    with pytest.raises(InvalidParameterError, match="tf must be > 0"):
        PID(F, 1.0, tf=-0.01)
    with pytest.raises(NonFiniteError, match="scale"):
        ExactInverse(PLANT, scale=math.nan)
    with pytest.raises(InvalidParameterError, match="anti_windup"):
        PID(F, 1.0, anti_windup="yes")


JUNK = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=3),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**6), max_value=10**6),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4),
)

ENTRY_POINTS = {
    "design_filter(ts)": lambda v: design_filter(v, 0.9),
    "design_filter(zeta)": lambda v: design_filter(1.5, v),
    "square(low)": lambda v: square(v, 1.0, 10.0).sample([0.0, 1.0]),
    "sine(period)": lambda v: sine(0.0, 1.0, v).sample([0.0, 1.0]),
    "steps(levels)": lambda v: steps([0.0], [v]).sample([0.0, 1.0]),
    "input_limits(u_limit)": lambda v: float(input_limits(v, 1).active),
    "Adaptation(K)": lambda v: Adaptation(K=v).K,
    "Adaptation(forgetting)": lambda v: Adaptation(forgetting=v).forgetting,
    "PID(kp)": lambda v: PID(F, v).kp,
    "PIDFLC(ke)": lambda v: PIDFLC(F, ke=v).ke,
    "NIMC(a)": lambda v: NIMC(F, ExactInverse(PLANT), a=v).a0,
    "NIMC(inner_bandwidth)": lambda v: (
        NIMC(F, ExactInverse(PLANT), inner_bandwidth=v).inner_bandwidth or 0.0  # None: the rule
    ),
    "FBFRegressor(n_mf).fit": lambda v: (
        FBFRegressor(n_mf=v).fit(np.linspace(-1, 1, 30)[:, None], np.linspace(0, 1, 30)).theta_
    ),
    "FBFRegressor.fit(y)": lambda v: (
        FBFRegressor().fit(np.linspace(-1, 1, 3)[:, None], [v] * 3).theta_
    ),
    "simulate(dt)": lambda v: simulate(PLANT, NIMC(F, ExactInverse(PLANT)), "step", v, 0.05).mse,
}


@pytest.mark.parametrize("name", list(ENTRY_POINTS))
@settings(
    max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(value=JUNK)
def test_junk_gives_a_typed_error_or_a_finite_result(name, value):
    try:
        out = ENTRY_POINTS[name](value)
    except NimcError:
        return
    numbers = np.asarray(
        getattr(out, "num", [[np.zeros(1)]])[0][0] if hasattr(out, "num") else out, dtype=float
    )
    assert np.all(np.isfinite(numbers)), (name, value, out)


def test_fit_refuses_targets_that_would_overflow_least_squares():
    X = np.linspace(-1, 1, 3)[:, None]
    with pytest.raises(InvalidParameterError, match=r"y\[0\] = 1e\+308 is beyond"):
        FBFRegressor().fit(X, [1e308] * 3)
    assert np.all(np.isfinite(FBFRegressor().fit(X, [1e149] * 3).theta_))
