"""State-space plants: relative degree, Lie-derivative inverse, zero dynamics, steppers."""

import pickle

import casadi as ca
import control
import numpy as np
import pytest
from scipy.optimize import brentq

from nimc_toolbox.exceptions import (
    InvalidParameterError,
    NoEquilibriumError,
    NonMinimumPhaseError,
    NotInvertibleError,
)
from nimc_toolbox.plants import (
    Plant,
    StateSpacePlant,
    as_state_space,
    make_stepper,
    pendulum,
    seed_plant,
    van_de_vusse,
    van_der_pol,
)


def linear_plant(sys, name="linear"):
    A, B, C = (np.asarray(M, dtype=float) for M in (sys.A, sys.B, sys.C))
    n = A.shape[0]
    return Plant.from_state_space(
        lambda x, u, p: ca.mtimes(ca.DM(A), x) + ca.DM(B) * u,
        lambda x, p: ca.mtimes(ca.DM(C), x),
        states=[f"x{i}" for i in range(n)],
        inputs=["u"],
        outputs=["y"],
        operating_range=(-1.0, 1.0),
        name=name,
    )


# ---------------------------------------------------------------- linear textbook systems
@pytest.mark.parametrize(
    ("zeros", "poles"),
    [
        ([-2.0], [-1.0, -3.0, -4.0]),  # r = 2
        ([3.0], [-1.0, -2.0]),  # r = 1, right-half-plane zero
        ([-1.0, 0.5], [-1.5, -2.0, -3.0, -0.5]),  # r = 2, one unstable zero
        ([], [-1.0, -2.0, -5.0]),  # r = 3, no zeros
        ([-0.5 + 2j, -0.5 - 2j, -4.0], [-1.0, -2.0, -3.0, -6.0]),  # r = 1, complex zeros
    ],
)
def test_relative_degree_and_zeros_of_a_linear_system_match_python_control(zeros, poles):
    tf = control.tf(np.real(np.poly(zeros)) if zeros else [1.0], np.real(np.poly(poles)))
    rng = np.random.default_rng(3)
    T = rng.standard_normal((len(poles), len(poles))) + 3 * np.eye(len(poles))
    sys = control.similarity_transform(control.tf2ss(tf), T)  # not a canonical form
    plant = linear_plant(sys)
    assert plant.order == len(poles) - len(zeros)
    assert plant.n_internal == len(zeros)
    got = plant.zero_dynamics(0.3).zeros
    want = control.zeros(sys)
    want = want[np.abs(want) < 1e8]  # round-off puts zeros near infinity
    assert got.shape == want.shape
    for z in want:  # each of python-control's zeros is one of ours
        assert np.abs(got - z).min() < 1e-8
    assert plant.minimum_phase() == all(np.real(z) < 0 for z in zeros)


def test_zeros_are_computed_at_the_equilibrium_of_a_nonlinear_plant():
    # x1' = -x1 + x2 u ... linearised by hand at the equilibrium, zeros from python-control
    plant = van_de_vusse("high")
    eq = plant.equilibrium(1.0)
    p = plant.values
    c_a, c_b, D = eq.x[0], eq.x[1], eq.u[0]
    A = np.array([[-p["k1"] - 2 * p["k3"] * c_a - D, 0.0], [p["k1"], -p["k2"] - D]])
    B = np.array([[p["c_Af"] - c_a], [-c_b]])
    want = control.zeros(control.ss(A, B, [[0.0, 1.0]], 0.0))
    np.testing.assert_allclose(plant.zero_dynamics(1.0).zeros, want, rtol=1e-10)


# ---------------------------------------------------------------- nonlinear relative degree
def chain(output):
    def f(x, u, p):
        return ca.vertcat(x[1], -ca.sin(x[0]) - x[1] + (1 + 0.5 * ca.cos(x[0])) * x[2], -x[2] + u)

    return Plant.from_state_space(
        f,
        lambda x, p: x[output],
        states=["q", "v", "i"],
        inputs=["u"],
        outputs=["y"],
        operating_range=(-0.5, 0.5),
    )


@pytest.mark.parametrize(("output", "degree"), [(0, 3), (1, 2), (2, 1)])
def test_relative_degree_of_a_chain_is_the_number_of_integrators_to_the_output(output, degree):
    plant = chain(output)
    assert plant.relative_degree == (degree,)
    assert plant.order == degree and plant.n_states == 3


def test_lie_inverse_matches_the_hand_derived_one():
    plant = chain(0)  # y''' = -cos(q) v - v' - 0.5 sin(q) v i + (1 + 0.5 cos q)(-i + u)
    inv = plant.inverse()
    rng = np.random.default_rng(0)
    for _ in range(20):
        q, v, i = rng.uniform(-1, 1, 3)
        w = rng.uniform(-5, 5)
        vdot = -np.sin(q) - v + (1 + 0.5 * np.cos(q)) * i
        b = 1 + 0.5 * np.cos(q)
        u_hand = (w + np.cos(q) * v + vdot + 0.5 * np.sin(q) * v * i) / b + i
        np.testing.assert_allclose(inv([q, v, i], [w]), [u_hand], rtol=1e-12)
        np.testing.assert_allclose(inv.derivatives([q, v, i]), [[q, v, vdot]], rtol=1e-12)


def test_lie_inverse_of_the_reactor_is_the_hand_derived_dilution_rate():
    plant = van_de_vusse("high")
    p = plant.values
    inv = plant.inverse()
    for c_a, c_b, w in [(6.0, 1.0, 0.0), (7.2, 0.85, -30.0), (5.5, 1.15, 12.0)]:
        u_hand = (p["k1"] * c_a - p["k2"] * c_b - w) / c_b
        np.testing.assert_allclose(inv([c_a, c_b], [w]), [u_hand], rtol=1e-12)


def test_non_affine_input_is_inverted_by_a_root_solve():
    plant = Plant.from_state_space(
        lambda x, u, p: ca.vertcat(x[1], -x[0] - x[1] + u + 0.2 * u**3),
        lambda x, p: x[0],
        states=["y", "v"],
        inputs=["u"],
        outputs=["y"],
    )
    inv = plant.inverse()
    assert not inv.affine
    for x, w in [([0.1, 0.2], 1.5), ([-0.3, 0.0], -4.0)]:
        want = brentq(lambda u, x=x, w=w: -x[0] - x[1] + u + 0.2 * u**3 - w, -20, 20)
        np.testing.assert_allclose(inv(x, [w]), [want], rtol=1e-9)


def test_a_relative_degree_lost_inside_the_operating_range_is_refused_with_where():
    plant = Plant.from_state_space(
        lambda x, u, p: -x[0] + u**3,
        lambda x, p: x[0],
        states=["x"],
        inputs=["u"],
        outputs=["y"],
        operating_range=(-1.0, 1.0),
    )
    with pytest.raises(NotInvertibleError, match=r"not well defined at y = \[0\.0\]"):
        plant.check_invertible()


# ---------------------------------------------------------------- zero dynamics, refusal
def test_the_low_dilution_reactor_is_refused_with_its_operating_points_and_zeros():
    from nimc_toolbox.controllers import ExactInverse

    plant = van_de_vusse("low")
    with pytest.raises(NonMinimumPhaseError, match=r"non-minimum-phase at 11 of 11") as info:
        ExactInverse(plant)
    assert "y = [0.7]: zeros [(508.3486" in str(info.value)
    assert len(info.value.points) == 11
    assert all(z.zeros.real.min() > 200.0 for z in info.value.points)


def test_the_high_dilution_reactor_is_minimum_phase_across_its_range():
    plant = van_de_vusse("high")
    zd = plant.check_invertible()
    assert len(zd) == 11
    assert max(z.largest_real_part for z in zd) < -100.0
    assert plant.minimum_phase()


# ---------------------------------------------------------------- equilibria, signals
def test_equilibrium_solves_for_the_full_state_on_the_branch_of_the_input_range():
    for branch in ("high", "low"):
        plant = van_de_vusse(branch)
        eq = plant.equilibrium(0.9)
        lo, hi = plant.input_range[0]
        assert lo <= eq.u[0] <= hi
        np.testing.assert_allclose(plant.ode(eq.x, eq.u), 0.0, atol=1e-9)
        np.testing.assert_allclose(plant.output(eq.x), [0.9], rtol=1e-12)
    high, low = van_de_vusse("high").equilibrium(0.9), van_de_vusse("low").equilibrium(0.9)
    assert high.u[0] > 100 > low.u[0]
    # started on the other branch, Newton finds its root there; the input range refuses it
    again = van_de_vusse("high").equilibrium(0.9, x0=low.x, u0=low.u)
    np.testing.assert_allclose(again.u, high.u, rtol=1e-9)
    with pytest.raises(NoEquilibriumError, match=r"no equilibrium at y = \[1.5\]"):
        van_de_vusse("low").equilibrium(1.5)  # above the reactor's maximum


@pytest.mark.parametrize("integrator", ["rk", "cvodes", "backward_difference"])
def test_steppers_advance_the_state_and_report_h_of_it(integrator):
    plant = van_de_vusse("high")
    eq = plant.equilibrium(1.0)
    st = make_stepper(plant, 1e-4, integrator)
    np.testing.assert_allclose(st.reset(eq.x), [1.0])
    for _ in range(5):
        y = st.step(eq.u * 1.2)
    assert st.state.shape == (2,)
    np.testing.assert_allclose(y, plant.output(st.state), rtol=1e-14)
    assert y[0] < 1.0  # more dilution: less B on this branch
    y_run, X = st.run(np.tile(eq.u * 1.2, (5, 1)), eq.x)
    np.testing.assert_allclose(y_run[-1], y, rtol=1e-8)
    assert X.shape == (6, 2)


def test_symplectic_is_refused_for_a_state_space_plant():
    with pytest.raises(InvalidParameterError, match="symplectic"):
        make_stepper(van_de_vusse(), 1e-4, "symplectic")


def test_to_iosys_matches_the_stepper():
    plant = van_de_vusse("high")
    eq = plant.equilibrium(1.0)
    t = np.linspace(0.0, 0.005, 51)
    resp = control.input_output_response(
        plant.to_iosys(), t, eq.u[0] * 1.1, X0=eq.x, solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12}
    )
    st = make_stepper(plant, 1e-4, "cvodes")
    st.reset(eq.x)
    ys = [st.step(eq.u * 1.1)[0] for _ in range(50)]
    np.testing.assert_allclose(resp.outputs[-1], ys[-1], rtol=1e-8)


def test_expression_form_equals_callable_form():
    c_a, c_b, D = ca.SX.sym("c_A"), ca.SX.sym("c_B"), ca.SX.sym("D")
    k1, k2, k3, caf = (ca.SX.sym(s) for s in ("k1", "k2", "k3", "c_Af"))
    f = ca.vertcat(-k1 * c_a - k3 * c_a**2 + D * (caf - c_a), k1 * c_a - k2 * c_b - D * c_b)
    ref = van_de_vusse("high")
    plant = Plant.from_state_space(
        f,
        c_b,
        states=[c_a, c_b],
        inputs=[D],
        outputs=["c_B"],
        parameters=ref.values,
        operating_range=ref.operating_range,
        input_range=ref.input_range,
        state_guess=[6.0, 1.0],
    )
    assert isinstance(plant, StateSpacePlant) and plant.state_names == ("c_A", "c_B")
    np.testing.assert_allclose(plant.ode([6.0, 1.0], [200.0]), ref.ode([6.0, 1.0], [200.0]))
    np.testing.assert_allclose(plant.equilibrium(0.9).x, ref.equilibrium(0.9).x)
    with pytest.raises(InvalidParameterError, match=r"symbols \['zz'\]"):
        Plant.from_state_space(
            f + ca.SX.sym("zz"),
            c_b,
            states=[c_a, c_b],
            inputs=[D],
            outputs=["c_B"],
            parameters=ref.values,
        )


def test_bad_definitions_are_refused_naming_the_problem():
    x, u = ca.SX.sym("x"), ca.SX.sym("u")
    with pytest.raises(InvalidParameterError, match="depend on the inputs directly"):
        Plant.from_state_space(-x + u, x + u, states=[x], inputs=[u], outputs=["y"])
    with pytest.raises(InvalidParameterError, match=r"symbols \['u'\] that are not"):
        Plant.from_state_space(
            lambda x, u, p: -x[0] + u,
            lambda x, p: x[0] + u_sym(),
            states=["x"],
            inputs=["u"],
            outputs=["y"],
        )
    with pytest.raises(NotInvertibleError, match=r"do not reach output\(s\) \['y'\]"):
        Plant.from_state_space(
            lambda x, u, p: ca.vertcat(-x[0], -x[1] + u),
            lambda x, p: x[0],
            states=["a", "b"],
            inputs=["u"],
            outputs=["y"],
        )
    with pytest.raises(InvalidParameterError, match="must give 2 expression"):
        Plant.from_state_space(
            lambda x, u, p: -x[0] + u,
            lambda x, p: x[0],
            states=["a", "b"],
            inputs=["u"],
            outputs=["y"],
        )
    plant = van_de_vusse()
    with pytest.raises(InvalidParameterError, match="no input-output residual"):
        plant.residual(np.zeros((1, 2)), [0.0])


def u_sym():
    return ca.SX.sym("u")  # a symbol that is not the plant's input: h then contains it


# ---------------------------------------------------------------- input-output plants
@pytest.mark.parametrize("factory", [pendulum, van_der_pol])
def test_an_input_output_plant_is_the_special_case_with_y_and_derivatives_as_states(factory):
    io = factory()
    ss = as_state_space(io)
    assert (ss.order, ss.n_states, ss.n_internal) == (io.order, io.n_states, 0)
    assert ss.zero_dynamics(0.1).zeros.size == 0
    rng = np.random.default_rng(1)
    inv_io, inv_ss = io.inverse(), ss.inverse()
    for _ in range(5):
        x = rng.uniform(-0.5, 0.5, 2)
        w = rng.uniform(-2, 2)
        np.testing.assert_allclose(inv_ss(x, [w]), inv_io(np.array([[x[0], x[1], w]])), rtol=1e-12)


@pytest.mark.parametrize(
    "name", ["inverted_pendulum", "pendulum", "van_der_pol", "cylindrical_robot"]
)
def test_the_four_dissertation_plants_as_state_space_models_run_the_same(name):
    io = seed_plant(name)
    ss = as_state_space(io)
    q = io.n_outputs
    assert ss.relative_degree == (io.order,) * q and ss.n_internal == 0
    rng = np.random.default_rng(0)
    x0 = io.rest_state(np.full(q, 0.5))
    U = rng.uniform(-1.0, 1.0, (100, q))
    for integrator, atol in (("cvodes", 0.0), ("backward_difference", 1e-8)):
        y_io, _ = make_stepper(io, 0.01, integrator).run(U, x0)
        y_ss, _ = make_stepper(ss, 0.01, integrator).run(U, x0)
        np.testing.assert_allclose(y_ss, y_io, rtol=0, atol=atol)


def test_a_state_space_plant_pickles_with_its_current_values():
    import pickle

    plant = van_de_vusse("high").with_parameters(k1=55.0)
    back = pickle.loads(pickle.dumps(plant))
    assert back.values == plant.values and back.state_names == plant.state_names
    np.testing.assert_allclose(back.equilibrium(1.0).x, plant.equilibrium(1.0).x)


def test_a_state_space_plant_keeps_its_time_unit():
    reactor = van_de_vusse("high")  # its time is in hours
    assert reactor.time_unit == "h"
    assert pickle.loads(pickle.dumps(reactor)).time_unit == "h"
    assert reactor.with_parameters(k1=40.0).time_unit == "h"
    plain = Plant.from_state_space(
        lambda x, u, p: -x + u, lambda x, p: x, states=["x"], inputs=["u"], outputs=["y"]
    )
    assert plain.time_unit == "s"
    with pytest.raises(InvalidParameterError, match="time_unit"):
        Plant.from_state_space(
            lambda x, u, p: -x + u,
            lambda x, p: x,
            states=["x"],
            inputs=["u"],
            outputs=["y"],
            time_unit="",
        )


@pytest.mark.parametrize("cls", ["plant", "state_space"])
def test_both_constructors_refuse_values_that_are_not_a_mapping_and_non_square(cls):
    def make(inputs=("u",), **kw):
        if cls == "plant":
            return Plant(
                lambda d, u, p: d[1] + p.a * d[0] - u, order=1, outputs=["y"], inputs=inputs, **kw
            )
        return StateSpacePlant(
            lambda x, u, p: -p.a * x + u,
            lambda x, p: x,
            states=["x"],
            outputs=["y"],
            inputs=inputs,
            **kw,
        )

    with pytest.raises(InvalidParameterError, match="values must be a mapping"):
        make(parameters={"a": 1.0}, values=[2.0])
    assert make(parameters={"a": 1.0}, values={"a": 2.0}).values["a"] == 2.0
    with pytest.raises(InvalidParameterError, match="must be square"):
        make(parameters={"a": 1.0}, inputs=["u", "w"])
