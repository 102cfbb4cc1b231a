"""Every public argument of Plant and its methods is checked, with a typed error."""

import re

import casadi as ca
import numpy as np
import pytest

from nimc_toolbox.exceptions import (
    InvalidParameterError,
    NonFiniteError,
    NotInvertibleError,
    ShapeError,
)
from nimc_toolbox.plants import SINGULAR_TOLERANCE, Parameter, Plant, inverted_pendulum


def msd(**kw):
    return Plant(
        lambda d, u, p: p.m * d[2] + p.c * d[1] + p.k * d[0] - u,
        order=2,
        outputs=["x"],
        inputs=["F"],
        parameters={"m": 2.0, "c": Parameter(0.8, domain="nonnegative"), "k": 5.0},
        **kw,
    )


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"residual": "d2 - u"}, InvalidParameterError, "residual must be a callable"),
        ({"order": True}, InvalidParameterError, "order must be an integer >= 1, got True"),
        ({"order": 0}, InvalidParameterError, "order must be an integer >= 1, got 0"),
        ({"order": 2.0}, InvalidParameterError, r"order must be an integer >= 1, got 2\.0"),
        ({"parameters": [("m", 1.0)]}, InvalidParameterError, "parameters must be a mapping"),
        ({"parameters": {"m": True}}, InvalidParameterError, "m must be a real number, got True"),
        ({"parameters": {"m": "2"}}, InvalidParameterError, "m must be a real number, got '2'"),
        ({"parameters": {"m": np.nan}}, NonFiniteError, "m must be finite, got nan"),
        ({"parameters": {"m": -1.0}}, InvalidParameterError, r"m must be > 0 \(\), got -1\.0"),
        ({"values": [1.0]}, InvalidParameterError, "values must be a mapping"),
        ({"values": {"mass": 1.0}}, InvalidParameterError, r"unknown parameter\(s\) \['mass'\]"),
        ({"values": {"m": np.inf}}, NonFiniteError, "m must be finite, got inf"),
    ],
)
def test_plant_arguments_are_checked(kwargs, error, match):
    args = {
        "residual": lambda d, u, p: d[2] + getattr(p, "m", 1.0) * d[0] - u,
        "order": 2,
        "outputs": ["y"],
        "inputs": ["u"],
        "parameters": {"m": 1.0},
        **kwargs,
    }
    residual = args.pop("residual")
    with pytest.raises(error, match=match):
        Plant(residual, **args)


def test_parameter_domain_is_checked():
    with pytest.raises(InvalidParameterError, match=r"domain must be 'positive'.*got 'positve'"):
        Parameter(1.0, domain="positve")


def test_with_parameters_refuses_unknown_names_nan_booleans_and_strings():
    plant = msd()
    with pytest.raises(InvalidParameterError, match=r"unknown parameter\(s\) \['mass'\].*'m', 'c'"):
        plant.with_parameters(mass=1.0)
    with pytest.raises(NonFiniteError, match="k must be finite, got nan"):
        plant.with_parameters(k=np.nan)
    bool_message = r"m must be a real number, got True \(.*bool\)"
    with pytest.raises(InvalidParameterError, match=bool_message):
        plant.with_parameters(m=True)
    with pytest.raises(InvalidParameterError, match=r"c must be a real number, got '0\.1' \(str\)"):
        plant.with_parameters(c="0.1")
    with pytest.raises(InvalidParameterError, match=r"c must be >= 0"):
        plant.with_parameters(c=-0.1)
    other = plant.with_parameters(m=np.float64(4.0), c=0)  # numpy and int values are fine
    assert other.values == {"m": 4.0, "c": 0.0, "k": 5.0}
    assert plant.values["m"] == 2.0


def test_ode_and_residual_check_shapes_and_finiteness():
    plant = msd()
    with pytest.raises(ShapeError, match=r"x must have shape \(2,\), got \(3,\)"):
        plant.ode([0.0, 0.0, 0.0], [1.0])
    with pytest.raises(ShapeError, match=r"u must have shape \(1,\)"):
        plant.ode([0.0, 0.0], [1.0, 2.0])
    with pytest.raises(NonFiniteError, match=r"x must be finite; found \S*nan\S* at index \(1,\)"):
        plant.ode([0.0, np.nan], [1.0])
    with pytest.raises(NonFiniteError, match=r"u must be finite; found \S*inf\S* at index \(0,\)"):
        plant.ode([0.0, 0.0], [np.inf])
    # x'' = (F - c x' - k x) / m by hand
    np.testing.assert_allclose(plant.ode([0.5, -1.0], [3.0]), [-1.0, (3.0 + 0.8 - 2.5) / 2.0])
    D = np.array([[0.5, -1.0, 0.65]])
    np.testing.assert_allclose(plant.residual(D, [3.0]), [0.0], atol=1e-14)
    np.testing.assert_allclose(plant.residual(D, 3.0), [0.0], atol=1e-14)  # q = 1: a scalar
    with pytest.raises(ShapeError, match=r"u must have shape \(1,\) for one derivative array"):
        plant.residual(D, [3.0, 1.0])
    batch = np.stack([D, D, D])
    with pytest.raises(ShapeError, match=r"u must have shape \(3, 1\) for a batch of 3"):
        plant.residual(batch, np.zeros((2, 1)))
    np.testing.assert_allclose(plant.residual(batch, np.full(3, 3.0)), 0.0, atol=1e-14)
    with pytest.raises(
        NonFiniteError, match=r"D must be finite; found \S*nan\S* at index \(2, 0, 1\)"
    ):
        bad = batch.copy()
        bad[2, 0, 1] = np.nan
        plant.residual(bad, np.zeros((3, 1)))
    with pytest.raises(
        NonFiniteError, match=r"u must be finite; found \S*nan\S* at index \(1, 0\)"
    ):
        plant.residual(batch, np.array([[0.0], [np.nan], [0.0]]))
    with pytest.raises(ShapeError, match=r"D must have shape \(1, 3\) or \(n_samples, 1, 3\)"):
        plant.residual(np.zeros((3, 1)), [0.0])


def authority_in(message):
    return float(re.search(r"\|det df/du\| / \|det df/dy\^\(n\)\| = (\S+) \(threshold", message)[1])


def test_singular_messages_state_the_measure_the_threshold_and_the_point():
    ip = inverted_pendulum()
    theta = np.pi / 2
    with pytest.raises(NotInvertibleError) as info:
        ip.inverse()(np.array([[theta, 0.3, 0.0]]))
    msg = str(info.value)
    # eq 4.1: df/du = cos(theta), df/dtheta'' = l (M + m sin^2 theta)
    want = abs(np.cos(theta)) / (0.25 * (1.0 + 0.1 * np.sin(theta) ** 2))
    assert authority_in(msg) == pytest.approx(want, rel=1e-2)
    assert "threshold 1e-12 = SINGULAR_TOLERANCE**1" in msg
    assert f"D = [[{theta!r}, 0.3, 0.0]]" in msg and "sample 0" in msg

    # two outputs: det df/du = y_b (the first input acts through y_b), threshold 1e-24
    def residual(d, u, p):
        return ca.vertcat(d[2][0] - d[0][1] * u[0], d[2][1] - u[1])

    two = Plant(residual, order=2, outputs=["a", "b"], inputs=["ua", "ub"], parameters={})
    D = np.zeros((2, 2, 3))
    D[0, 1, 0] = 0.5
    with pytest.raises(
        NotInvertibleError, match=r"= 0 \(threshold 1e-24 = SINGULAR_TOLERANCE\*\*2\)"
    ):
        two.inverse()(D)
    assert SINGULAR_TOLERANCE == 1e-12


def test_a_point_where_the_residual_is_not_defined_is_not_called_singular():
    plant = Plant(
        lambda d, u, p: d[1] + 1.0 / d[0] - u, order=1, outputs=["y"], inputs=["u"], parameters={}
    )
    with pytest.raises(NotInvertibleError, match=r"not finite at D = \[\[0\.0, 0\.0\]\].*= 1 "):
        plant.inverse()(np.array([[0.0, 0.0]]))


def test_a_plant_pickles_with_its_values_ranges_and_closure():
    import pickle

    import cloudpickle

    from nimc_toolbox.plants import seed_plant

    plant = seed_plant("inverted_pendulum", "4.3")
    back = pickle.loads(cloudpickle.dumps(plant))
    assert back.values == plant.values and back.operating_range == plant.operating_range
    D = np.array([[0.1, 0.2, 0.5]])
    np.testing.assert_array_equal(back.inverse()(D), plant.inverse()(D))
    drifted = plant.with_parameters(m=2.0)
    assert pickle.loads(cloudpickle.dumps(drifted)).values["m"] == 2.0
