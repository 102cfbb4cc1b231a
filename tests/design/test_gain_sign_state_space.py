"""input_gain_sign on a state-space plant of relative degree 3 (a thermal chain).

A user trial: the PID tuning of a third-order chain in minutes raised "input 0 has no
effect on its output": the sign was read from the last state's derivative, which the
input does not reach; it is y^(r)'s.
"""

import casadi as ca
import pytest

from nimc_toolbox.design import input_gain_sign
from nimc_toolbox.plants import Plant


def chain(g: float) -> Plant:
    def f(x, u, p):
        return ca.vertcat(-x[0] + g * p.b * u[0], x[0] - x[1], x[1] - x[2])

    return Plant.from_state_space(
        f, lambda x, p: x[2], states=["T1", "T2", "T3"], inputs=["P"], outputs=["T3"],
        parameters={"b": 1.0}, operating_range=(-1.0, 1.0), time_unit="min",
    )  # fmt: skip


@pytest.mark.parametrize("g, sign", [(2.0, 1.0), (-0.5, -1.0)])
def test_the_sign_is_that_of_the_relative_degree_derivative(g, sign):
    assert input_gain_sign(chain(g)).tolist() == [sign]
