import control
import numpy as np
import pytest

from nimc_toolbox.exceptions import (
    IntegrationError,
    InvalidParameterError,
    NonFiniteError,
    ShapeError,
)
from nimc_toolbox.filters import DiscreteFilter
from nimc_toolbox.plants import (
    Integrator,
    Plant,
    ZOHStepper,
    make_stepper,
    pendulum,
    seed_plant,
    van_der_pol,
)

SEED_FILTER = control.tf([8.778], [1, 5.33, 8.778])


def mass_spring_damper():
    return Plant(
        lambda d, u, p: p.m * d[2] + p.c * d[1] + p.k * d[0] - u,
        order=2,
        outputs=["x"],
        inputs=["F"],
        parameters={"m": 2.0, "c": 0.8, "k": 5.0},
    )


@pytest.mark.parametrize("integrator", ["cvodes", "rk"])
def test_zoh_matches_python_control_c2d(integrator):
    msd = mass_spring_damper()
    dt, N = 0.01, 500
    rng = np.random.default_rng(0)
    U = rng.standard_normal(N)
    sys = control.ss([[0, 1], [-2.5, -0.4]], [[0], [0.5]], [[1, 0]], 0)
    ref = control.forced_response(
        control.c2d(sys, dt, "zoh"), T=np.arange(N + 1) * dt, U=np.append(U, 0.0), X0=[0.1, -0.2]
    )
    stepper = make_stepper(msd, dt, integrator)
    stepper.reset([0.1, -0.2])
    y = np.array([stepper.step([uk])[0] for uk in U])
    np.testing.assert_allclose(y, ref.outputs[1:], atol=1e-8)
    y_run, _ = stepper.run(U[:, None], [0.1, -0.2])
    np.testing.assert_allclose(y_run[1:, 0], y, rtol=1e-12, atol=1e-14)


def test_seed_stepper_makes_the_seed_inverse_exact():
    """Property 2 at the plant level: u = phi(v_k, (v_k - y_{k-1})/dt, ...) gives y_k = v_k."""
    dt = 0.01
    for name in ("inverted_pendulum", "pendulum", "van_der_pol", "cylindrical_robot"):
        plant = seed_plant(name)
        q = plant.n_outputs
        filt = DiscreteFilter([SEED_FILTER] * q, dt)
        stepper = make_stepper(plant, dt, "backward_difference")
        y_prev = stepper.reset(np.r_[0.5 * np.ones(q), np.zeros(q)])
        y_prev2 = y_prev.copy()
        inv = plant.inverse()
        worst = 0.0
        for k in range(300):
            r = 0.5 + 0.2 * np.sign(np.sin(0.02 * k)) * np.ones(q)
            v = filt.step(r)[:, 0]
            D = np.column_stack([v, (v - y_prev) / dt, (v - 2 * y_prev + y_prev2) / dt**2])
            y = stepper.step(inv(D))
            worst = max(worst, float(np.abs(y - v).max()))
            y_prev2, y_prev = y_prev, y
        assert worst < 1e-10, (name, worst)


def test_seed_stepper_state_is_the_backward_differences():
    plant = pendulum()
    st = make_stepper(plant, 0.01, "backward_difference")
    st.reset([0.2, 0.5])
    np.testing.assert_allclose(st.state, [0.2, 0.5], rtol=1e-12)
    y1 = st.step([0.0])[0]
    np.testing.assert_allclose(st.state, [y1, (y1 - 0.2) / 0.01], rtol=1e-12)


def test_frictionless_pendulum_keeps_its_energy_under_cvodes():
    plant = pendulum(k=0.0)
    g_over_l = 9.8 / 0.25
    period = 2 * np.pi / np.sqrt(g_over_l)  # 1.0 s
    dt = 0.01
    N = round(100 * period / dt)
    _, X = make_stepper(plant, dt, "cvodes").run(np.zeros((N, 1)), [0.3, 0.0])
    energy = 0.5 * X[:, 1] ** 2 + 0.5 * g_over_l * X[:, 0] ** 2
    drift = np.abs(energy / energy[0] - 1.0).max()
    assert drift <= 1e-6, drift


def test_van_der_pol_limit_cycle_amplitude():
    plant = van_der_pol(a=1.0, b=1.0, c=1.0)
    dt = 0.01
    N = 6000
    Y, X = make_stepper(plant, dt, "cvodes").run(np.zeros((N, 1)), [0.0, 2.0])  # Fig. 4.6
    amplitude = np.abs(Y[N // 2 :, 0]).max()
    assert amplitude == pytest.approx(2.0, abs=0.02)
    assert np.abs(X[N // 2 :, 1]).max() > 2.0  # the phase plane of Fig. 4.7 is not a circle


def test_symplectic_euler_is_the_hand_written_scheme():
    plant = pendulum()
    dt = 0.01
    th, om = 0.3, -0.1
    st = make_stepper(plant, dt, "symplectic")
    st.reset([th, om])
    for k in range(100):
        u = np.sin(0.1 * k)
        om = om + dt * (-(0.01 / 0.25) * om - (9.8 / 0.25) * th + u / (0.3 * 0.25))
        th = th + dt * om
        y = st.step([u])[0]
        assert y == pytest.approx(th, rel=1e-12, abs=1e-14)
    np.testing.assert_allclose(st.state, [th, om], rtol=1e-12)


@pytest.mark.parametrize("integrator", [i.value for i in Integrator])
def test_every_integrator_steps_and_runs_alike(integrator):
    plant = seed_plant("cylindrical_robot")
    st = make_stepper(plant, 0.01, integrator)
    x0 = [0.1, 0.8, 0.0, 0.1]
    st.reset(x0)
    U = np.column_stack([np.linspace(-1, 1, 40), np.linspace(1, 0, 40)])
    stepped = np.array([st.step(u) for u in U])
    run, _ = st.run(U, x0)
    np.testing.assert_allclose(run[1:], stepped, rtol=1e-10, atol=1e-12)


def test_integrators_agree_on_a_smooth_run():
    plant = seed_plant("inverted_pendulum")
    U = 0.3 * np.sin(np.linspace(0, 3, 100))[:, None]
    runs = {
        i: make_stepper(plant, 0.01, i).run(U, [0.05, 0.0])[0]
        for i in ("cvodes", "rk", "idas", "collocation")
    }
    for name, y in runs.items():
        np.testing.assert_allclose(y, runs["cvodes"], atol=1e-6, err_msg=name)


def test_divergence_and_bad_input_raise_typed_errors():
    plant = Plant(
        lambda d, u, p: d[1] - d[0] ** 3 - u, order=1, outputs=["y"], inputs=["u"], parameters={}
    )
    st = make_stepper(plant, 0.1, "symplectic")
    st.reset([10.0])
    with pytest.raises(IntegrationError, match="not finite at t = "):
        for _ in range(100):
            st.step([0.0])
    with pytest.raises(InvalidParameterError, match="integrator must be one of"):
        make_stepper(plant, 0.1, "euler")
    with pytest.raises(InvalidParameterError, match="dt must be > 0"):
        make_stepper(plant, -0.1, "rk")
    st = make_stepper(plant, 0.1, "rk")
    with pytest.raises(ValueError, match="u must be finite"):
        st.step([np.nan])
    cv = make_stepper(plant, 0.5, "cvodes")
    cv.reset([5.0])
    with pytest.raises(IntegrationError, match=r"cvodes step of plant failed at t = 0\.5 s"):
        cv.step([0.0])


def linear_plant(coefs, b=1.0):
    """y^(n) + coefs[n-1] y^(n-1) + ... + coefs[0] y = b u."""
    n = len(coefs)
    return Plant(
        lambda d, u, p: d[n] + sum(c * d[i] for i, c in enumerate(coefs)) - b * u,
        order=n,
        outputs=["y"],
        inputs=["u"],
        parameters={},
    )


def backward_difference_reference(coefs, b, dt, U):
    """The seed recursion by hand: sum_i a_i (1 - z^-1)^i y_k / dt^i = b u_k, from rest."""
    a = [*coefs, 1.0]  # a_0 .. a_n
    # (1 - z^-1)^i as polynomial coefficients in z^-1, built by repeated convolution
    nabla = [np.array([1.0])]
    for _ in range(len(coefs)):
        nabla.append(np.convolve(nabla[-1], [1.0, -1.0]))
    c = np.zeros(len(a))
    for i, ai in enumerate(a):
        c[: i + 1] += ai * nabla[i] / dt**i
    y = [0.0] * len(coefs)  # y_{-n+1} .. y_0 = 0: at rest
    for uk in U:
        past = sum(c[m] * y[-m] for m in range(1, len(a)))
        y.append((b * uk - past) / c[0])
    return np.array(y[len(coefs) - 1 :])  # y_0 .. y_N


@pytest.mark.parametrize("order", [1, 2, 3, 4])
def test_seed_stepper_is_the_backward_difference_recursion(order):
    coefs = list(np.poly(-np.ones(order))[::-1][:-1])  # (s + 1)^n: stable, all orders
    dt, N = 0.05, 80
    U = np.random.default_rng(order).standard_normal(N)
    want = backward_difference_reference(coefs, 2.0, dt, U)
    st = make_stepper(linear_plant(coefs, b=2.0), dt, "backward_difference")
    st.reset()
    got = np.array([st.step([uk])[0] for uk in U])
    np.testing.assert_allclose(got, want[1:], rtol=1e-10, atol=1e-12)
    y_run, x_run = st.run(U[:, None])
    np.testing.assert_allclose(y_run[:, 0], want, rtol=1e-10, atol=1e-12)
    assert x_run.shape == (N + 1, order)


def test_seed_stepper_of_order_one_is_implicit_euler():
    """y' + a y = b u under the seed: y_k = (y_{k-1} + dt b u_k) / (1 + a dt)."""
    tank = linear_plant([0.7], b=1.5)
    dt = 0.1
    st = make_stepper(tank, dt, "backward_difference")
    y = st.reset([0.4])[0]
    assert y == 0.4
    for uk in np.linspace(-1.0, 1.0, 30):
        y_prev, y = y, (y + dt * 1.5 * uk) / (1.0 + 0.7 * dt)
        assert st.step([uk])[0] == pytest.approx(y, rel=1e-12)
    assert st.state == pytest.approx([y])  # the physical state of order 1 is y itself
    assert y_prev != y


def test_stepper_arguments_are_validated():
    plant = linear_plant([1.0, 0.5])
    with pytest.raises(InvalidParameterError, match=r"dt must be a real number, got True"):
        make_stepper(plant, True, "rk")
    with pytest.raises(InvalidParameterError, match=r"dt must be a real number, got '0.1'"):
        make_stepper(plant, "0.1", "rk")
    with pytest.raises(NonFiniteError, match="dt must be finite, got nan"):
        make_stepper(plant, np.nan, "rk")
    with pytest.raises(InvalidParameterError, match=r"dt must be > 0.*got 0"):
        make_stepper(plant, 0, "backward_difference")
    with pytest.raises(InvalidParameterError, match="plant must be a Plant, got str"):
        make_stepper("pendulum", 0.1, "rk")
    with pytest.raises(InvalidParameterError, match=r"integrator must be one of \['cvodes'"):
        ZOHStepper(plant, 0.1, "euler")
    with pytest.raises(InvalidParameterError, match="ZOHStepper takes one of"):
        ZOHStepper(plant, 0.1, "backward_difference")


def test_unknown_integrator_options_are_named():
    plant = linear_plant([1.0, 0.5])
    with pytest.raises(
        InvalidParameterError,
        match=r"unknown option\(s\) \['abstol', 'colour'\] for the 'rk' integrator "
        r"\('abstol' is an option of \['cvodes', 'idas'\]\)",
    ):
        make_stepper(plant, 0.1, "rk", abstol=1e-8, colour="red")
    with pytest.raises(InvalidParameterError, match=r"unknown option\(s\) \['number_of_finite"):
        make_stepper(plant, 0.1, "cvodes", number_of_finite_elements=3)
    with pytest.raises(InvalidParameterError, match=r"refused options.*Illegal type for abstol"):
        make_stepper(plant, 0.1, "cvodes", abstol="tight")
    with pytest.raises(InvalidParameterError, match="the 'backward_difference' stepper has none"):
        make_stepper(plant, 0.1, "backward_difference", abstol=1e-8)
    with pytest.raises(InvalidParameterError, match="the 'symplectic' stepper has none"):
        make_stepper(plant, 0.1, "symplectic", number_of_finite_elements=2)
    # known options still reach CasADi: 8 RK4 steps per sample are more accurate than 1
    exact = np.exp(-0.5 * 1.0)  # y' = -0.5 y from y = 1 over one sample of 1 s
    plant1 = linear_plant([0.5])
    coarse = make_stepper(plant1, 1.0, "rk", number_of_finite_elements=1)
    fine = make_stepper(plant1, 1.0, "rk", number_of_finite_elements=8)
    coarse.reset([1.0])
    fine.reset([1.0])
    err_coarse = abs(coarse.step([0.0])[0] - exact)
    err_fine = abs(fine.step([0.0])[0] - exact)
    assert err_fine < err_coarse / 1000


def test_reset_step_and_run_check_their_arguments():
    plant = seed_plant("cylindrical_robot")
    for integrator in ("rk", "backward_difference"):
        st = make_stepper(plant, 0.01, integrator)
        with pytest.raises(ShapeError, match=r"x0 must have shape \(4,\), got \(2,\)"):
            st.reset([0.1, 0.8])
        with pytest.raises(
            NonFiniteError, match=r"x0 must be finite; found \S*nan\S* at index \(2,\)"
        ):
            st.reset([0.1, 0.8, np.nan, 0.0])
        st.reset([0.1, 0.8, 0.0, 0.0])
        with pytest.raises(ShapeError, match=r"u must have shape \(2,\).*\['tau1', 'tau2'\]"):
            st.step([1.0])
        with pytest.raises(
            NonFiniteError, match=r"u must be finite; found \S*inf\S* at index \(1,\)"
        ):
            st.step([0.0, np.inf])
        with pytest.raises(ShapeError, match="u must be a numeric array, got str"):
            st.step("up")
        assert st.k == 0  # nothing was advanced
        with pytest.raises(ShapeError, match=r"U must have shape \(n_samples, 2\).*got \(5, 3\)"):
            st.run(np.zeros((5, 3)))
        with pytest.raises(
            NonFiniteError, match=r"U must be finite; found \S*nan\S* at index \(3, 1\)"
        ):
            U = np.zeros((5, 2))
            U[3, 1] = np.nan
            st.run(U)
        y, x = st.run(np.zeros((0, 2)), [0.1, 0.8, 0.0, 0.2])  # no samples: just x0
        np.testing.assert_allclose(x, [[0.1, 0.8, 0.0, 0.2]], rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(y, [[0.1, 0.8]], rtol=1e-12)


def test_the_first_releases_integrator_name_is_refused():
    """integrator="seed" was a deprecated alias before the first release; it is gone."""
    with pytest.raises(InvalidParameterError, match="backward_difference"):
        make_stepper(seed_plant("pendulum"), 0.01, "seed")


def test_an_integration_failure_says_its_time_in_the_plants_unit():
    """y' = y^2 + 1 escapes at t = pi/4 from y = 1: on a plant in hours the message said
    "t = 1.5 s" (trial 11: "diverged at 16.9 h (... at t = 16.92 s)")."""
    import numpy as np

    from nimc_toolbox.exceptions import IntegrationError
    from nimc_toolbox.plants import Plant, make_stepper

    escape = Plant(
        lambda d, u, p: d[1] - d[0] ** 2 - u[0],
        order=1,
        outputs=["y"],
        inputs=["u"],
        parameters={},
        time_unit="h",
        name="escape",
    )
    st = make_stepper(escape, 0.5, "rk")
    st.reset(np.array([1.0]))
    with pytest.raises(IntegrationError, match=r"escape state is not finite at t = 1\.5 h "):
        for _ in range(10):
            st.step(np.array([1.0]))
