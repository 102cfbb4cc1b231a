"""Controllers and sampled plants as python-control systems, against simulate."""

import importlib.util
from pathlib import Path

import control as ct
import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, Adaptation, ExactInverse
from nimc_toolbox.exceptions import InvalidParameterError, NotCompilableError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import make_stepper, seed_plant

F = design_filter(1.5, 0.9)


def test_the_example_matches_simulate_to_1e_9():
    path = Path(__file__).parents[2] / "examples" / "controller_iosys.py"
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    result = module.main(plot=False, t_final=5.0)
    assert result["max_dy"] < 1e-9 and result["max_du"] < 1e-9


def test_a_mimo_loop_with_limits_in_python_control_equals_simulate():
    robot = seed_plant("cylindrical_robot")
    c = NIMC(F, ExactInverse(robot), u_limit=[40.0, 60.0], du_limit=[400.0, 600.0])
    dt, N = 0.01, 300
    ref = simulate(robot, c, "square", dt, N * dt, "rk", engine="python")
    st = make_stepper(robot, dt, "rk")
    x0 = np.zeros(robot.n_states)
    x0[:2] = ref.y[0]
    st.reset(x0)
    ctrl = c.to_iosys(dt, ref.y[0], outputs=robot.outputs, inputs=robot.inputs)
    loop = ct.interconnect(
        [st.to_iosys(), ctrl],
        inplist=[f"r_{n}" for n in robot.outputs],
        outlist=list(robot.outputs) + list(robot.inputs),
    )
    out = ct.input_output_response(
        loop, ref.t[:-1], ref.r[1:].T, X0=[st.internal_state, ctrl.initial_state]
    )
    np.testing.assert_allclose(out.outputs[:2].T, ref.y[:-1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(out.outputs[2:].T, ref.u[1:], rtol=0, atol=1e-9)
    assert ref.signals["saturated"].any()  # the limits acted in both


def test_the_users_controller_is_not_touched_and_errors_are_typed():
    plant = seed_plant("pendulum")
    c = NIMC(F, ExactInverse(plant))
    c.to_iosys(0.01)
    assert c.discrete_filter is None  # a copy was reset, not the user's controller
    with pytest.raises(InvalidParameterError, match="1 channel: give 1 output"):
        c.to_iosys(0.01, outputs=["a", "b"])
    with pytest.raises(InvalidParameterError, match="y0 must hold one value per output"):
        c.to_iosys(0.01, y0=[1.0, 2.0])
    with pytest.raises(NotCompilableError):
        NIMC(F, ExactInverse(plant), adaptation=Adaptation()).to_iosys(0.01)


@pytest.mark.parametrize("kind", ["pid", "pidflc"])
def test_the_baselines_in_python_control_equal_simulate(kind):
    from nimc_toolbox.experiments.reproduction._specs import plant_spec

    plant = seed_plant("inverted_pendulum")
    spec = plant_spec("inverted_pendulum")
    from nimc_toolbox.design import baseline

    c = baseline(kind, plant, spec.tuned[kind], spec.filter)
    dt, N = 0.01, 300
    ref = simulate(plant, c, "square", dt, N * dt, "rk", engine="python")
    st = make_stepper(plant, dt, "rk")
    st.reset(np.r_[ref.y[0], 0.0])
    ctrl = c.to_iosys(dt, ref.y[0], outputs=plant.outputs, inputs=plant.inputs)
    loop = ct.interconnect([st.to_iosys(), ctrl], inplist=["r_theta"], outlist=["theta", "u"])
    out = ct.input_output_response(
        loop, ref.t[:-1], ref.r[1:, 0], X0=[st.internal_state, ctrl.initial_state]
    )
    scale = 1 + np.abs(ref.u).max()
    np.testing.assert_allclose(out.outputs[1], ref.u[1:, 0], rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(out.outputs[0], ref.y[:-1, 0], rtol=0, atol=1e-9)
