import casadi as ca
import control
import numpy as np
import pytest

from nimc_toolbox.exceptions import (
    InvalidParameterError,
    NonFiniteError,
    NotInvertibleError,
    ShapeError,
)
from nimc_toolbox.plants import (
    SEED_PARAMETERS,
    Parameter,
    Plant,
    cylindrical_robot,
    inverted_pendulum,
    make_stepper,
    seed_plant,
)

ALL = [(name, table) for name, tables in SEED_PARAMETERS.items() for table in tables]


def random_points(plant, rng, n):
    D = rng.uniform(-1.0, 1.0, size=(n, plant.n_outputs, plant.order + 1))
    if plant.name == "cylindrical_robot":
        D[:, 1, 0] = rng.uniform(0.2, 1.5, size=n)  # r > 0
    return D


@pytest.mark.parametrize(("name", "table"), ALL)
def test_inverse_is_exact(name, table):
    plant = seed_plant(name, table)
    rng = np.random.default_rng(0)
    D = random_points(plant, rng, 200)
    u = plant.inverse()(D)
    assert u.shape == (200, plant.n_outputs)
    np.testing.assert_allclose(plant.residual(D, u), 0.0, atol=1e-9)
    one = plant.inverse()(D[3])  # the single-point fast path
    np.testing.assert_allclose(one, u[3], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(("name", "table"), ALL)
def test_inverse_then_ode_gives_back_the_highest_derivative(name, table):
    plant = seed_plant(name, table)
    rng = np.random.default_rng(1)
    for D in random_points(plant, rng, 20):
        u = plant.inverse()(D)
        x = D[:, :-1].T.ravel()
        np.testing.assert_allclose(plant.ode(x, u)[-plant.n_outputs :], D[:, -1], atol=1e-10)


def lagrangian_torques(I_theta, m2, q, dq, ddq):
    """tau = d/dt dL/dq' - dL/dq from L = (I + m2 r^2) th'^2 / 2 + m2 r'^2 / 2, by AD."""
    qs, dqs = ca.SX.sym("q", 2), ca.SX.sym("dq", 2)
    L = 0.5 * (I_theta + m2 * qs[1] ** 2) * dqs[0] ** 2 + 0.5 * m2 * dqs[1] ** 2
    dL_ddq = ca.gradient(L, dqs)
    mass = ca.jacobian(dL_ddq, dqs)
    mixed = ca.jacobian(dL_ddq, qs)
    tau = mass @ ca.SX(ddq) + mixed @ dqs - ca.gradient(L, qs)
    return np.array(ca.Function("tau", [qs, dqs], [tau])(q, dq)).ravel()


def test_robot_inverse_reproduces_the_lagrangian_torques():
    robot = cylindrical_robot(I_theta=0.5, m2=4.0)
    printed = cylindrical_robot("printed", I_theta=0.5, m2=4.0)
    rng = np.random.default_rng(2)
    for _ in range(20):
        q = np.array([rng.uniform(-1, 1), rng.uniform(0.2, 1.5)])
        dq, ddq = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2)
        D = np.column_stack([q, dq, ddq])
        want = lagrangian_torques(0.5, 4.0, q, dq, ddq)
        np.testing.assert_allclose(robot.inverse()(D), want, rtol=1e-12, atol=1e-12)
        # the printed Coriolis term 2 r theta' m2 lacks the factor r'
        diff = printed.inverse()(D) - want
        np.testing.assert_allclose(diff[0], 2 * 4.0 * q[1] * dq[0] * (1 - dq[1]), atol=1e-12)


def test_applying_the_inverse_and_integrating_recovers_the_commanded_acceleration():
    robot = cylindrical_robot()
    x0 = np.array([0.3, 0.8, 0.5, -0.2])
    ddq = np.array([1.5, -0.7])
    D = np.column_stack([x0[:2], x0[2:], ddq])
    u = robot.inverse()(D)
    dt = 1e-4
    stepper = make_stepper(robot, dt, "cvodes")
    stepper.reset(x0)
    stepper.step(u)
    measured = (stepper.state[2:] - x0[2:]) / dt
    np.testing.assert_allclose(measured, ddq, atol=5e-3)  # O(dt) change of y'' over one step


def test_an_input_that_does_not_appear_is_refused_at_construction():
    with pytest.raises(NotInvertibleError, match="input 'force' does not appear"):
        Plant(
            lambda d, u, p: d[2] + p.c * d[1] + d[0] + 0 * u,
            order=2,
            outputs=["y"],
            inputs=["force"],
            parameters={"c": 0.5},
        )


def test_one_missing_input_of_two_is_named():
    def residual(d, u, p):
        return ca.vertcat(d[2][0] + u[0], d[2][1] + d[0][1])

    with pytest.raises(NotInvertibleError, match=r"input 'ub' does not appear.*u\[1\]"):
        Plant(residual, order=2, outputs=["a", "b"], inputs=["ua", "ub"], parameters={})


def test_singular_point_raises_naming_the_point():
    inv = inverted_pendulum().inverse()
    with pytest.raises(NotInvertibleError, match="singular"):
        inv(np.array([[np.pi / 2, 0.0, 1.0]]))
    with pytest.raises(NotInvertibleError, match="sample 1"):
        inv(np.array([[[0.1, 0.0, 0.0]], [[-np.pi / 2, 0.0, 0.0]]]))


def test_input_entering_nonlinearly_uses_the_root_finder():
    plant = Plant(
        lambda d, u, p: d[2] + d[1] + d[0] - (u + p.beta * u**3),
        order=2,
        outputs=["y"],
        inputs=["u"],
        parameters={"beta": 0.5},
    )
    inv = plant.inverse()
    assert not inv.affine
    rng = np.random.default_rng(3)
    D = rng.uniform(-3, 3, size=(50, 1, 3))
    u = inv(D)
    np.testing.assert_allclose(plant.residual(D, u), 0.0, atol=1e-10)
    target = D[:, 0, 2] + D[:, 0, 1] + D[:, 0, 0]
    np.testing.assert_allclose(u[:, 0] + 0.5 * u[:, 0] ** 3, target, atol=1e-10)


def test_parameters_are_checked_by_name_value_and_range():
    ip = inverted_pendulum()
    with pytest.raises(InvalidParameterError, match=r"unknown parameter\(s\) \['mass'\]"):
        ip.with_parameters(mass=1.0)
    with pytest.raises(NonFiniteError, match="M must be finite"):
        ip.with_parameters(M=np.nan)
    with pytest.raises(InvalidParameterError, match="m must be > 0 kg"):
        inverted_pendulum(m=-1.0)
    with pytest.raises(InvalidParameterError, match="k must be >= 0"):
        seed_plant("pendulum", k=-0.1)
    assert seed_plant("pendulum", "4.2").values["k"] == 0.0
    with pytest.raises(InvalidParameterError, match="unknown table"):
        seed_plant("pendulum", "4.4")
    with pytest.raises(InvalidParameterError, match="unknown seed plant"):
        seed_plant("cart")
    changed = ip.with_parameters(m=1.0, M=3.0)
    assert changed.values["m"] == 1.0 and ip.values["m"] == 0.1  # the original is unchanged


def test_bad_plant_definitions_raise():
    with pytest.raises(InvalidParameterError, match="square"):
        Plant(lambda d, u, p: d[1] - u, order=1, outputs=["y"], inputs=["u", "v"], parameters={})
    with pytest.raises(InvalidParameterError, match="affine in the highest derivative"):
        Plant(lambda d, u, p: d[1] ** 3 - u, order=1, outputs=["y"], inputs=["u"], parameters={})
    with pytest.raises(InvalidParameterError, match="order-2 derivative"):
        Plant(lambda d, u, p: d[1] - u, order=2, outputs=["y"], inputs=["u"], parameters={})
    plant = Plant(
        lambda d, u, p: d[1] + d[0] - u, order=1, outputs=["y"], inputs=["u"], parameters={}
    )
    with pytest.raises(ShapeError, match=r"D must have shape \(1, 2\)"):
        plant.inverse()(np.zeros((1, 3)))


def test_to_iosys_matches_the_casadi_simulation():
    ip = inverted_pendulum()
    sys = ip.to_iosys()
    assert sys.state_labels == ["theta", "theta'"]
    assert sys.input_labels == ["u"] and sys.output_labels == ["theta"]
    dt, N = 0.01, 60
    U = 0.5 * np.sin(np.arange(N) * dt * 3.0)
    y_ours, _ = make_stepper(ip, dt, "rk").run(U[:, None], [0.05, 0.0])
    # python-control interpolates inputs linearly between time points, so hold u_k by
    # simulating each sample interval on its own with a constant input
    x, y_ref = np.array([0.05, 0.0]), [0.05]
    for uk in U:
        resp = control.input_output_response(
            sys,
            [0.0, dt],
            [uk, uk],
            X0=x,
            return_x=True,
            solve_ivp_kwargs={"rtol": 1e-11, "atol": 1e-13},
        )
        x = resp.states[:, -1]
        y_ref.append(resp.outputs[-1])
    np.testing.assert_allclose(y_ours[:, 0], y_ref, atol=1e-8)
    other = ip.with_parameters(m=1.0).to_iosys()
    assert other.params["m"] == 1.0


def test_parameter_metadata():
    ip = inverted_pendulum()
    assert ip.parameters["M"] == Parameter(1.0, "kg", "cart mass")
    assert ip.state_names == ("theta", "theta'")
    assert cylindrical_robot().state_names == ("theta", "r", "theta'", "r'")
