"""Operating and input ranges, steady states, and the root-finding inverse's branch."""

import math

import casadi as ca
import numpy as np
import pytest

from nimc_toolbox.exceptions import (
    InvalidParameterError,
    NoEquilibriumError,
    NonFiniteError,
    NotInvertibleError,
    ShapeError,
)
from nimc_toolbox.plants import (
    DEFAULT_OPERATING_RANGE,
    Equilibrium,
    Plant,
    cylindrical_robot,
    inverted_pendulum,
    make_stepper,
    pendulum,
    seed_plant,
    van_der_pol,
)

G, K = 9.81, 2.0


def tank(**kw):
    """h' = -0.5 sqrt(h) + 0.8 u (outflow through an orifice, inflow u)."""
    return Plant(
        lambda d, u, p: d[1] + p.a * ca.sqrt(d[0]) - p.b * u,
        order=1,
        outputs=["h"],
        inputs=["u"],
        parameters={"a": 0.5, "b": 0.8},
        name="tank",
        **kw,
    )


def squared_input(**kw):
    """h'' = -h + (u / h)^2: only u^2 acts, so +u and -u hold the same h."""
    return Plant(
        lambda d, u, p: d[2] + d[0] - (u / d[0]) ** 2,
        order=2,
        outputs=["h"],
        inputs=["u"],
        parameters={},
        operating_range=(0.5, 2.0),
        **kw,
    )


def maglev(**kw):
    """y'' = g - k (u / y)^2: a coil current u >= 0 lifts a ball at gap y."""
    return Plant(
        lambda d, u, p: d[2] - p.g + p.k * (u / d[0]) ** 2,
        order=2,
        outputs=["y"],
        inputs=["i"],
        parameters={"g": G, "k": K},
        operating_range=(0.5, 1.5),
        input_range=(0.0, math.inf),
        **kw,
    )


# ---------------------------------------------------------------- ranges
def test_ranges_default_and_validation():
    plain = Plant(lambda d, u, p: d[1] - u, order=1, outputs=["y"], inputs=["u"], parameters={})
    assert plain.operating_range == (DEFAULT_OPERATING_RANGE,) == ((-0.5, 0.5),)
    assert not plain.operating_range_given and not plain.input_range_given
    assert plain.input_range == ((-math.inf, math.inf),)
    t = tank(operating_range=(0.5, 2.0), input_range=(0.0, np.inf))
    assert t.operating_range == ((0.5, 2.0),) and t.operating_range_given
    assert t.input_range == ((0.0, math.inf),) and t.input_range_given
    robot = cylindrical_robot()
    both = Plant(
        lambda d, u, p: d[1] - u,
        order=1,
        outputs=["a", "b"],
        inputs=["ua", "ub"],
        parameters={},
        operating_range=[(-1, 1)],
        input_range=[[-2, 2], [0, np.inf]],
    )
    assert both.operating_range == ((-1.0, 1.0), (-1.0, 1.0))  # one pair broadcast
    assert both.input_range == ((-2.0, 2.0), (0.0, math.inf))
    assert robot.with_parameters(m2=3.0).operating_range == robot.operating_range
    wp = t.with_parameters(a=0.4)
    assert wp.input_range == t.input_range and wp.operating_range_given


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"operating_range": (1.0, 1.0)}, InvalidParameterError, r"for 'h' must have low < high"),
        ({"operating_range": (2.0, 0.5)}, InvalidParameterError, r"low < high, got \(2\.0, 0\.5\)"),
        (
            {"operating_range": (0.0, np.inf)},
            NonFiniteError,
            r"operating_range for 'h' must be finite",
        ),
        ({"operating_range": (np.nan, 1.0)}, NonFiniteError, "must be finite"),
        ({"operating_range": [(0, 1), (0, 2)]}, ShapeError, r"one pair for each of \['h'\]"),
        ({"operating_range": (0, 1, 2)}, ShapeError, r"shape \(1, 2\)\); got shape \(3,\)"),
        ({"operating_range": "low"}, InvalidParameterError, "must be \\(low, high\\) pairs"),
        ({"input_range": (np.inf, np.inf)}, InvalidParameterError, "input_range for 'u' must have"),
        ({"input_range": (0.0, np.nan)}, NonFiniteError, r"input_range for 'u' must be numbers"),
    ],
)
def test_bad_ranges_are_refused(kwargs, error, match):
    with pytest.raises(error, match=match):
        tank(**kwargs)


def test_seed_plants_live_where_the_standard_references_go():
    assert seed_plant("inverted_pendulum").operating_range == ((-0.2, 0.2),)
    assert pendulum().operating_range == ((-0.5, 0.5),)
    assert van_der_pol().operating_range == ((-0.5, 0.5),)
    assert cylindrical_robot().operating_range == ((-0.5, 0.5), (0.7, 1.3))
    assert cylindrical_robot("printed").operating_range_given
    assert seed_plant("cylindrical_robot", "4.3").operating_range == ((-0.5, 0.5), (0.7, 1.3))


def test_repr_shows_the_ranges_when_given():
    assert "range" not in repr(
        Plant(lambda d, u, p: d[1] - u, order=1, outputs=["y"], inputs=["u"], parameters={})
    )
    t = tank(operating_range=(0.5, 2.0), input_range=(0.0, np.inf))
    assert repr(t) == (
        "Plant('tank', order=1, outputs=['h'], inputs=['u'], a=0.5, b=0.8, "
        "operating_range={'h': (0.5, 2)}, input_range={'u': (0, inf)})"
    )
    assert "input_range" not in repr(tank(operating_range=(0.5, 2.0)))


def test_to_iosys_keeps_working_with_ranges():
    import control

    t = tank(operating_range=(0.5, 2.0), input_range=(0.0, np.inf))
    sys = t.to_iosys()
    u = 0.5 * math.sqrt(1.2) / 0.8
    resp = control.input_output_response(sys, [0.0, 5.0], [u, u], X0=[1.2])
    np.testing.assert_allclose(resp.outputs[-1], 1.2, rtol=1e-6)  # at rest it stays


# ---------------------------------------------------------------- equilibria
def test_tank_equilibrium_by_hand():
    eq = tank(input_range=(0.0, np.inf)).equilibrium(1.2)
    assert isinstance(eq, Equilibrium)
    np.testing.assert_allclose(eq.u, [0.5 * math.sqrt(1.2) / 0.8], rtol=1e-12)
    np.testing.assert_array_equal(eq.x, [1.2])
    np.testing.assert_array_equal(eq.y, [1.2])
    assert eq.x.shape == (1,) and eq.u.shape == (1,)
    with pytest.raises(ValueError, match="read-only"):
        eq.u[0] = 0.0
    with pytest.raises(AttributeError):
        eq.u = np.zeros(1)


def test_held_at_its_equilibrium_the_tank_stays_there():
    t = tank()
    eq = t.equilibrium(1.2)
    y, _ = make_stepper(t, 0.1, "cvodes").run(np.full((50, 1), eq.u[0]), eq.x)
    np.testing.assert_allclose(y[:, 0], 1.2, rtol=1e-9)


def test_pendulum_equilibria_by_hand():
    th = 0.3
    # eq 4.8 at rest: (g / l) theta = u / (m l)  ->  u = m g theta
    np.testing.assert_allclose(pendulum().equilibrium(th).u, [0.3 * 9.8 * th], rtol=1e-12)
    # eq 4.1 at rest: (m + M) g sin theta = u cos theta  ->  u = (m + M) g tan theta
    eq = inverted_pendulum().equilibrium([th])
    np.testing.assert_allclose(eq.u, [1.1 * 9.8 * math.tan(th)], rtol=1e-12)
    np.testing.assert_array_equal(eq.x, [th, 0.0])
    # the robot at rest needs no torque at all
    robot = cylindrical_robot().equilibrium([0.4, 1.1])
    np.testing.assert_allclose(robot.u, [0.0, 0.0], atol=1e-15)
    np.testing.assert_array_equal(robot.x, [0.4, 1.1, 0.0, 0.0])


def test_an_input_entering_squared_takes_the_root_inside_the_range():
    h = 1.3
    # at rest h = (u / h)^2  ->  u = ± h^(3/2)
    pos = squared_input(input_range=(0.0, np.inf)).equilibrium(h)
    np.testing.assert_allclose(pos.u, [h**1.5], rtol=1e-12)
    neg = squared_input(input_range=(-np.inf, 0.0)).equilibrium(h)
    np.testing.assert_allclose(neg.u, [-(h**1.5)], rtol=1e-12)
    # a start on the other branch is not taken either
    np.testing.assert_allclose(
        squared_input(input_range=(0.0, np.inf)).equilibrium(h, u0=[-5.0]).u, [h**1.5], rtol=1e-12
    )
    # with a finite range the default start is its middle: both roots inside, + is nearer
    np.testing.assert_allclose(
        squared_input(input_range=(-2.0, 3.0)).equilibrium(h).u, [h**1.5], rtol=1e-12
    )


def test_no_equilibrium_raises_naming_y():
    with pytest.raises(NoEquilibriumError, match=r"at y = \[1\.5707963267948966\].*no authority"):
        inverted_pendulum().equilibrium(math.pi / 2)  # cos(theta) = 0: u cannot act
    with pytest.raises(
        NoEquilibriumError, match=r"y = \[-1\.0\].*roots outside it, e\.g\. u = \[-1"
    ):
        Plant(
            lambda d, u, p: d[1] + d[0] - u,
            order=1,
            outputs=["h"],
            inputs=["u"],
            parameters={},
            input_range=(0.0, np.inf),
        ).equilibrium(-1.0)
    rest_without_u = Plant(
        lambda d, u, p: d[2] + d[0] - u * d[1],
        order=2,
        outputs=["y"],
        inputs=["u"],
        parameters={},
    )
    with pytest.raises(NoEquilibriumError, match=r"y = \[0\.2\].*at rest.*does not depend"):
        rest_without_u.equilibrium(0.2)
    with pytest.raises(NoEquilibriumError, match="found no root"):  # 1 + u^2 = 0
        Plant(
            lambda d, u, p: d[1] + 1.0 + u**2, order=1, outputs=["y"], inputs=["u"], parameters={}
        ).equilibrium(0.0)
    with pytest.raises(ShapeError, match=r"y must have shape \(2,\)"):
        cylindrical_robot().equilibrium(0.4)
    with pytest.raises(NonFiniteError, match="u0 must be finite"):
        tank().equilibrium(1.0, u0=[np.nan])


def test_no_equilibrium_error_is_a_value_error():
    with pytest.raises(ValueError):
        inverted_pendulum().equilibrium(math.pi / 2)


# ---------------------------------------------------------------- root-finding inverse
def maglev_current(D):
    """y'' = g - k (i / y)^2  ->  i = y sqrt((g - y'') / k), the root with i >= 0."""
    return D[..., 0, 0] * np.sqrt((G - D[..., 0, 2]) / K)


def test_maglev_inverse_finds_the_current_by_hand():
    """df/du = 2 k u / y^2 vanishes at u = 0: a linearisation there cannot start Newton."""
    plant = maglev()
    inv = plant.inverse()
    assert not inv.affine
    D = np.array([[1.0, 0.3, 2.0]])
    np.testing.assert_allclose(inv(D), [maglev_current(D)], rtol=1e-12)
    rng = np.random.default_rng(5)
    batch = np.stack(
        [rng.uniform(0.5, 1.5, 60), rng.uniform(-1, 1, 60), rng.uniform(-5, 5, 60)], axis=1
    )[:, None, :]
    np.testing.assert_allclose(inv(batch)[:, 0], maglev_current(batch), rtol=1e-10)
    # along a trajectory each call starts from the previous current
    t = np.linspace(0.0, 2.0, 50)
    traj = np.stack([1 + 0.2 * np.sin(t), 0.2 * np.cos(t), -0.2 * np.sin(t)], axis=1)[:, None, :]
    got = np.array([inv(Dk)[0] for Dk in traj])
    np.testing.assert_allclose(got, maglev_current(traj), rtol=1e-10)


def test_maglev_inverse_respects_the_range_and_reports_where_it_cannot():
    inv = maglev().inverse()
    with pytest.raises(
        NotInvertibleError,
        match=r"no input \['i'\] in input_range \[\(0\.0, inf\)\]"
        r" solves f = 0 at D = \[\[1\.0, 0\.0, 12\.0\]\].*found no root",
    ):
        inv(np.array([[1.0, 0.0, 12.0]]))  # y'' > g: a magnet cannot push
    # free fall, y'' = g: i = 0 is a double root, reached to round-off in f (|f| ~ i^2)
    assert 0.0 <= inv(np.array([[1.0, 0.0, G]]))[0] < 1e-4
    # a point that works after one that did not
    np.testing.assert_allclose(inv(np.array([[0.8, 0.0, 0.0]])), [0.8 * math.sqrt(G / K)])


def test_squared_input_inverse_picks_the_branch_of_the_range():
    rng = np.random.default_rng(6)
    D = np.stack(
        [rng.uniform(0.5, 2.0, 40), rng.uniform(-1, 1, 40), rng.uniform(-0.4, 0.4, 40)], axis=1
    )[:, None, :]
    h, ddh = D[:, 0, 0], D[:, 0, 2]
    mag = h * np.sqrt(ddh + h)  # (u / h)^2 = h'' + h
    pos, neg = squared_input(input_range=(0, np.inf)), squared_input(input_range=(-np.inf, 0))
    np.testing.assert_allclose(pos.inverse()(D)[:, 0], mag, rtol=1e-10)
    np.testing.assert_allclose(neg.inverse()(D)[:, 0], -mag, rtol=1e-10)
    for Dk, want in zip(D[:10], mag[:10], strict=True):
        assert neg.inverse()(Dk)[0] == pytest.approx(-want, rel=1e-10)


def test_a_saturating_input_is_inverted_from_the_equilibrium():
    """y' + y = 2 tanh(u)^3: df/du = 0 at u = 0 and the root must stay on tanh's slope."""
    plant = Plant(
        lambda d, u, p: d[1] + d[0] - 2.0 * ca.tanh(u) ** 3,
        order=1,
        outputs=["y"],
        inputs=["u"],
        parameters={},
    )
    D = np.array([[[0.5, 0.3]], [[-0.2, 0.1]], [[1.0, -0.5]]])
    want = np.arctanh(np.cbrt((D[:, 0, 1] + D[:, 0, 0]) / 2.0))
    np.testing.assert_allclose(plant.inverse()(D)[:, 0], want, rtol=1e-10)
    np.testing.assert_allclose(plant.equilibrium(0.5).u, [np.arctanh(np.cbrt(0.25))], rtol=1e-10)


def test_two_input_root_finding_inverse():
    """a'' = u1^3 + u2, b'' = u2^3: solved by hand from the bottom row up."""

    def residual(d, u, p):
        return ca.vertcat(d[2][0] - u[0] ** 3 - u[1], d[2][1] - u[1] ** 3)

    plant = Plant(
        residual,
        order=2,
        outputs=["a", "b"],
        inputs=["u1", "u2"],
        parameters={},
        input_range=[(-np.inf, np.inf), (0.0, np.inf)],
    )
    D = np.zeros((2, 3))
    D[:, 2] = [10.0, 8.0]
    u2 = 2.0
    u1 = np.cbrt(10.0 - u2)
    np.testing.assert_allclose(plant.inverse()(D), [u1, u2], atol=1e-10)


def test_the_single_start_casadi_function_starts_from_the_equilibrium():
    """``inverse().function``: Newton from the steady current, itself found by Newton
    from the middle of the input range (5.05 here)."""
    plant = Plant(
        lambda d, u, p: d[2] - p.g + p.k * (u / d[0]) ** 2,
        order=2,
        outputs=["y"],
        inputs=["i"],
        parameters={"g": G, "k": K},
        input_range=(0.1, 10.0),
    )
    D = np.array([[1.2, -0.3, 1.5]])
    u, authority = plant.inverse().function(D.T.reshape(-1, 1), plant.parameter_vector)
    want = float(maglev_current(D))
    assert float(u) == pytest.approx(want, rel=1e-12)
    assert float(authority) == pytest.approx(2 * K * want / 1.2**2, rel=1e-12)  # |df/du|


def test_later_calls_start_from_the_last_solution_and_stay_on_its_branch():
    """y' + y = g(u), g(u) = u + 2 sin(u): g rises to 3.83 at u = 2 pi / 3, falls to 2.46
    at 4 pi / 3 and rises again, so g(u) = 3 has a root on the low branch (u < 2 pi / 3)
    and one on the high branch (u > 4 pi / 3); g(u) = 5 only the high one."""

    def plant():
        return Plant(
            lambda d, u, p: d[1] + d[0] - (u + 2 * ca.sin(u)),
            order=1,
            outputs=["y"],
            inputs=["u"],
            parameters={},
        )

    def g(u):
        return u + 2 * np.sin(u)

    inv = plant().inverse()
    path = [inv(np.array([[c, 0.0]]))[0] for c in np.linspace(5.0, 3.0, 41)]
    assert g(path[0]) == pytest.approx(5.0, rel=1e-12) and path[0] > 4 * np.pi / 3
    assert g(path[-1]) == pytest.approx(3.0, rel=1e-12) and path[-1] > 4 * np.pi / 3
    assert np.all(np.diff(path) < 0)  # followed the high branch down, continuously
    # without a history (a fresh inverse, or a batch) the start is the equilibrium input
    # at y = 3, which Newton from 0 finds on the low branch
    low = plant().inverse()(np.array([[3.0, 0.0]]))[0]
    assert g(low) == pytest.approx(3.0, rel=1e-12) and low < 2 * np.pi / 3
    assert inv(np.array([[[3.0, 0.0]]]))[0, 0] == pytest.approx(low, rel=1e-12)
    assert plant().equilibrium(3.0).u[0] == pytest.approx(low, rel=1e-12)
