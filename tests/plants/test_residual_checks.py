"""What a residual may be written with, and the names a plant may have.

Each refused case below was tried first: ``math.sin``/``float`` of a CasADi symbol
give NaN, ``if``/``max``/``min`` raise "Cannot compute the truth value", ``int`` and
``range`` raise ("to_int not defined", TypeError), ``math.*`` of a vector fails an
``is_scalar`` assertion, and ``if float(d[0]) > 0`` or ``math.isnan`` quietly keep one
branch. ``abs``, ``math.floor``, ``numpy.sin`` and ``numpy.where`` trace correctly.
"""

import math
import warnings

import casadi as ca
import control
import numpy as np
import pytest

from nimc_toolbox.exceptions import InvalidParameterError, NotInvertibleError
from nimc_toolbox.plants import Plant, make_stepper


def second_order(residual, **kw):
    return Plant(residual, order=2, outputs=["y"], inputs=["u"], parameters={}, **kw)


@pytest.mark.parametrize(
    ("residual", "match"),
    [
        (lambda d, u, p: d[2] + math.sin(d[0]) - u, r"contains the constant nan.*casadi\.sin"),
        (lambda d, u, p: d[2] + math.sqrt(d[0] ** 2) - u, r"constant nan.*math\.\* functions"),
        (lambda d, u, p: d[2] + float(d[0]) - u, r"constant nan.*float\(\)"),
        (lambda d, u, p: d[2] + d[0] / 0 - u, r"constant inf.*division by a constant zero"),
        (
            lambda d, u, p: d[2] + (d[0] if d[0] > 0 else -d[0]) - u,
            r"truth value.*casadi\.if_else",
        ),
        (lambda d, u, p: d[2] + max(d[0], 0.0) - u, r"truth value.*casadi\.fmax"),
        (lambda d, u, p: d[2] + min(d[0], 0.0) - u, r"truth value.*casadi\.fmin"),
        (lambda d, u, p: d[2] + int(d[0]) - u, r"to_int.*casadi\.floor"),
        (lambda d, u, p: d[2] + sum(range(d[0])) - u, r"TypeError.*fixed Python integers"),
        (
            lambda d, u, p: d[2] + (d[0] if float(d[0]) > 0 else -d[0]) - u,
            r"on numbers but its CasADi trace.*kept one branch.*casadi\.if_else",
        ),
        (
            lambda d, u, p: d[2] + (0.0 if math.isnan(d[0]) else d[0]) - u,
            r"on numbers but its CasADi trace",
        ),
        (lambda d, u, p: d[2] + p.k * d[0] - u, r"p\.k, which is not declared"),
        (lambda d, u, p: d[3] + d[0] - u, r"IndexError.*d\[0\] \.\. d\[2\]; is order right"),
    ],
)
def test_residuals_that_do_not_trace_are_refused_with_the_fix(residual, match):
    with pytest.raises(InvalidParameterError, match=match):
        second_order(residual)


def test_the_refusal_points_at_the_users_line():
    def residual(d, u, p):
        return d[2] + max(d[0], 0.0) - u  # the offending line

    with pytest.raises(InvalidParameterError, match=r"test_residual_checks\.py:\d+: return d\[2\]"):
        second_order(residual)


def test_math_of_a_vector_symbol_is_explained():
    def residual(d, u, p):
        return ca.vertcat(d[2][0] + math.sin(d[0]) - u[0], d[2][1] - u[1])

    with pytest.raises(InvalidParameterError, match=r"vector.*index them \(d\[0\]\[j\], u\[j\]\)"):
        Plant(residual, order=2, outputs=["a", "b"], inputs=["ua", "ub"], parameters={})


@pytest.mark.parametrize(
    ("written", "reference"),
    [
        (lambda d, u, p: d[2] + abs(d[0]) - u, lambda d, u, p: d[2] + ca.fabs(d[0]) - u),
        (lambda d, u, p: d[2] + math.floor(d[0]) - u, lambda d, u, p: d[2] + ca.floor(d[0]) - u),
        (lambda d, u, p: d[2] + np.sin(d[0]) - u, lambda d, u, p: d[2] + ca.sin(d[0]) - u),
        (
            lambda d, u, p: d[2] + np.where(d[0] > 0, d[0], -2 * d[0]) - u,
            lambda d, u, p: d[2] + ca.if_else(d[0] > 0, d[0], -2 * d[0]) - u,
        ),
        (lambda d, u, p: [d[2] + d[0] - u], lambda d, u, p: d[2] + d[0] - u),
    ],
)
def test_python_and_numpy_forms_that_trace_are_accepted(written, reference):
    with warnings.catch_warnings():  # CasADi's notice about numpy on symbols
        warnings.simplefilter("ignore", FutureWarning)
        plant = second_order(written)
    ref = second_order(reference)
    rng = np.random.default_rng(4)
    D = rng.uniform(-2.0, 2.0, size=(40, 1, 3))
    u = rng.uniform(-1.0, 1.0, size=(40, 1))
    np.testing.assert_allclose(plant.residual(D, u), ref.residual(D, u), rtol=0, atol=1e-15)


def test_a_residual_without_the_highest_derivative_says_which_it_has():
    with pytest.raises(
        InvalidParameterError,
        match=r"does not contain the order-3 derivative d\[3\].*highest derivative it "
        r"contains is d\[1\], so pass order=1",
    ):
        Plant(lambda d, u, p: d[1] + d[0] - u, order=3, outputs=["y"], inputs=["u"], parameters={})
    with pytest.raises(InvalidParameterError, match="contains no derivative of the outputs"):
        Plant(lambda d, u, p: d[0] - u, order=1, outputs=["y"], inputs=["u"], parameters={})

    def one_row_holds_both(d, u, p):
        return ca.vertcat(d[2][0] + d[2][1] - u[0], d[1][1] - u[1])

    # both y'' appear, but in one residual only: y'' is not determined
    with pytest.raises(InvalidParameterError, match="structurally singular"):
        Plant(one_row_holds_both, order=2, outputs=["a", "b"], inputs=["ua", "ub"], parameters={})

    def b_lacks_it(d, u, p):
        return ca.vertcat(d[2][0] - u[0], d[1][1] - u[1])

    with pytest.raises(InvalidParameterError, match=r"derivative of output\(s\) \['b'\]"):
        Plant(b_lacks_it, order=2, outputs=["a", "b"], inputs=["ua", "ub"], parameters={})


def test_a_residual_without_the_input_is_refused():
    with pytest.raises(NotInvertibleError, match=r"input 'u' does not appear.*must use u"):
        second_order(lambda d, u, p: d[2] + d[0])


def test_a_residual_returning_something_else_is_refused():
    with pytest.raises(InvalidParameterError, match="must return 1 CasADi SX"):
        second_order(lambda d, u, p: "d2 - u")
    with pytest.raises(InvalidParameterError, match="must return 1 expressions"):
        second_order(lambda d, u, p: ca.vertcat(d[2] - u, d[0]))


def test_names_with_spaces_and_non_ascii_letters_work_everywhere():
    plant = Plant(
        lambda d, u, p: d[2] + getattr(p, "flow gain") * d[0] - p.μ * u,
        order=2,
        outputs=["θ angle"],
        inputs=["τ motor"],
        parameters={"flow gain": 4.0, "μ": 2.0},
        name="Pendel θ (lab 2)",
    )
    assert plant.name == "Pendel θ (lab 2)" and plant.outputs == ("θ angle",)
    assert plant.casadi_name == "Pendel_lab_2"
    assert plant.state_names == ("θ angle", "θ angle'")
    assert "'Pendel θ (lab 2)'" in repr(plant)
    # rest at θ = 0.5 needs τ = 4 * 0.5 / 2 = 1
    np.testing.assert_allclose(plant.inverse()(np.array([[0.5, 0.0, 0.0]])), [1.0], rtol=1e-14)
    np.testing.assert_allclose(plant.equilibrium(0.5).u, [1.0], rtol=1e-12)
    for integrator in ("cvodes", "idas", "rk", "collocation", "backward_difference", "symplectic"):
        st = make_stepper(plant, 0.01, integrator)
        st.reset([0.5, 0.0])
        np.testing.assert_allclose(st.step([1.0]), [0.5], atol=1e-9, err_msg=integrator)
    sys = plant.to_iosys()
    assert sys.input_labels == ["τ motor"] and sys.output_labels == ["θ angle"]
    assert sys.name == "Pendel θ (lab 2)"
    resp = control.input_output_response(sys, [0.0, 0.1], [1.0, 1.0], X0=[0.5, 0.0])
    np.testing.assert_allclose(resp.outputs[-1], 0.5, atol=1e-9)
    other = plant.with_parameters(**{"flow gain": 8.0})
    np.testing.assert_allclose(other.equilibrium(0.5).u, [2.0], rtol=1e-12)


@pytest.mark.parametrize(
    "name", ["1st plant", "_x", "a__b", "null", "jac", "Ünïcödé", "x y z ", "(tank)"]
)
def test_every_display_name_gets_a_valid_casadi_name(name):
    plant = Plant(
        lambda d, u, p: d[1] + d[0] - u,
        order=1,
        outputs=["y"],
        inputs=["u"],
        parameters={},
        name=name,
    )
    assert plant.name == name
    x = ca.SX.sym("x")
    ca.Function(f"{plant.casadi_name}_check", [x], [x])  # CasADi accepts the name
    make_stepper(plant, 0.1, "backward_difference").step([1.0])


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"outputs": "theta"}, InvalidParameterError, r"single string 'theta'; write \['theta'\]"),
        ({"inputs": ["u", "u"]}, InvalidParameterError, "'u' appears twice"),
        ({"outputs": ["y", ""]}, InvalidParameterError, r"outputs\[1\] must be a non-empty"),
        ({"inputs": [3]}, InvalidParameterError, r"inputs\[0\] must be a non-empty string, got 3"),
        ({"name": ""}, InvalidParameterError, "name must be a non-empty string"),
        ({"name": None}, InvalidParameterError, "name must be a non-empty string, got None"),
        ({"parameters": {"": 1.0}}, InvalidParameterError, "parameter names must be non-empty"),
    ],
)
def test_bad_names_are_refused(kwargs, error, match):
    args = {"order": 1, "outputs": ["y"], "inputs": ["u"], "parameters": {}, **kwargs}
    with pytest.raises(error, match=match):
        Plant(lambda d, u, p: d[1] - u, **args)
