"""Issue 25 item 3: anti-windup under u_limit, a lost authority saturates, domain events."""

import casadi as ca
import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, DomainEvent, ExactInverse, FuzzyInverse
from nimc_toolbox.controllers._domain import excursions
from nimc_toolbox.exceptions import InvalidParameterError, NotInvertibleError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.fuzzy import FBFRegressor
from nimc_toolbox.plants import Plant
from nimc_toolbox.references import steps
from nimc_toolbox.simulation import VerdictKind

F1 = design_filter(1.0, order=1)


def cos_plant():
    """y' = -y + cos(y) u: the input loses its authority at y = pi / 2."""
    return Plant(
        lambda d, u, p: d[1] + d[0] - ca.cos(d[0]) * u[0],
        order=1,
        outputs=["y"],
        inputs=["u"],
        parameters={},
        operating_range=[(0.0, 1.2)],
        name="cos_plant",
    )


def linear_plant():
    return Plant(
        lambda d, u, p: d[1] + d[0] - u[0],
        order=1,
        outputs=["y"],
        inputs=["u"],
        parameters={},
        operating_range=[(0.0, 1.0)],
        name="lag",
    )


BEYOND = steps([0.0, 2.0, 6.0], [0.2, 1.65, 0.5])  # y_d crosses pi / 2 for 4 s


def test_a_lost_authority_ends_the_run_without_a_limit():
    res = simulate(cos_plant(), NIMC(F1, ExactInverse(cos_plant())), BEYOND, 0.01, 10.0, "rk")
    assert res.diverged and "NotInvertibleError" in res.cause
    assert res.verdict.kind is VerdictKind.DIVERGED


@pytest.mark.parametrize("engine", ["numpy", "casadi"])
def test_a_lost_authority_saturates_under_u_limit(engine):
    plant = cos_plant()
    res = simulate(
        plant, NIMC(F1, ExactInverse(plant), u_limit=10.0), BEYOND, 0.01, 10.0, "rk", engine=engine
    )
    assert res.meta["engine"] == {"numpy": "python"}.get(engine, engine)
    assert not res.diverged and res.t[-1] == pytest.approx(10.0)
    sat = res.signals["saturated"][:, 0]
    assert sat.mean() > 0.2 and np.all(np.abs(res.u) <= 10.0)
    assert np.max(res.y) < np.pi / 2  # held where cos(y) 10 = y, below the singular level
    assert abs(res.y[-1, 0] - 0.5) < 1e-3  # and back on y_d when it is feasible again
    # the first release's loop (no anti-windup) still ends at the singular point
    old = simulate(
        plant,
        NIMC(F1, ExactInverse(plant), u_limit=10.0, anti_windup=False),
        BEYOND,
        0.01,
        10.0,
        "rk",
        engine=engine,
    )
    assert old.diverged and "NotInvertibleError" in old.cause


def test_engines_agree_with_the_hold_and_the_saturated_inverse():
    plant = cos_plant()
    runs = [
        simulate(
            plant, NIMC(F1, ExactInverse(plant), u_limit=10.0), BEYOND, 0.01, 10.0, "rk", engine=e
        )
        for e in ("python", "casadi")
    ]
    np.testing.assert_allclose(runs[1].u, runs[0].u, rtol=0, atol=1e-9)
    np.testing.assert_allclose(runs[1].y, runs[0].y, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(runs[1].signals["saturated"], runs[0].signals["saturated"])
    np.testing.assert_allclose(runs[1].signals["e"], runs[0].signals["e"], rtol=0, atol=1e-9)


def test_the_filter_state_does_not_wind_up():
    """An infeasible step under |u| <= 1.2 on y' = -y + u: with the hold, v stays by r."""
    plant = linear_plant()
    ref = steps([0.0, 1.0, 6.0], [0.0, 1.5, 0.5])  # 1.5 needs u = 1.5 > 1.2
    runs = {
        aw: simulate(
            plant, NIMC(F1, ExactInverse(plant), u_limit=1.2, anti_windup=aw), ref, 0.01, 12.0, "rk"
        )
        for aw in (True, False)
    }
    v_held, v_old = (np.max(runs[aw].v) for aw in (True, False))
    assert v_held < 1.6  # at most the reference's level plus the held offset
    assert v_old > 3.0  # e = r - (y - v) integrates the shortfall: v runs away
    # after the step back the held loop is on y_d again sooner
    t = runs[True].t
    late = t > 8.0
    err_held = np.abs(runs[True].y - runs[True].y_d)[late].max()
    err_old = np.abs(runs[False].y - runs[False].y_d)[late].max()
    assert err_held < 1e-3 < err_old


def test_limited_input_picks_the_corner_of_smallest_residual():
    plant = Plant(
        lambda d, u, p: d[1] + p.c * ca.sqrt(ca.fmax(d[0], 0.0)) - p.b * u[0] ** 2,
        order=1,
        outputs=["h"],
        inputs=["u"],
        parameters={"c": 6.0, "b": 2.0},
        operating_range=[(2.0, 6.0)],
        input_range=[(0.0, 5.0)],
        name="reservoir",
    )
    inv = ExactInverse(plant)
    corners = inv.limit_corners(np.array([-np.inf]), np.array([3.0]))
    assert [c.tolist() for c in corners] == [[0.0], [3.0]]  # input_range gives the low end
    falling = np.array([[4.0, -40.0]])  # faster than the outflow alone: no root in [0, 5]
    with pytest.raises(NotInvertibleError):
        inv(falling)
    assert inv.limited_input(falling, np.array([-np.inf]), np.array([3.0])).tolist() == [0.0]
    rising = np.array([[4.0, 100.0]])
    assert inv.limited_input(rising, np.array([-np.inf]), np.array([3.0])).tolist() == [3.0]
    both = inv.limit_corners(np.array([-np.inf]), np.array([np.inf]))  # input_range alone
    assert [c.tolist() for c in both] == [[0.0], [5.0]]
    free = ExactInverse(cos_plant())
    assert free.limit_corners(np.array([-np.inf]), np.array([np.inf])) == []


def test_anti_windup_is_checked():
    with pytest.raises(InvalidParameterError, match="anti_windup"):
        NIMC(F1, ExactInverse(linear_plant()), anti_windup="yes")


# ------------------------------------------------------------------ domain events
def test_excursions_finds_each_stretch_and_its_peak():
    X = np.array([[0.0, 0.0], [2.0, 0.0], [3.0, -5.0], [0.0, -2.0], [0.0, 0.0], [np.nan, 0.0]])
    ev = excursions(X, np.array([-1.0, -1.0]), np.array([1.0, 1.0]))
    assert ev == [(1, 2, 0, 3.0), (2, 3, 1, -5.0), (5, 5, 0, ev[2][3])]
    assert np.isnan(ev[2][3])  # a NaN feature is outside


def lag_fuzzy_inverse(y_range=(0.0, 1.0), dy_range=(-1.0, 1.0)):
    """u = y' + y learned over a box of (y, y')."""
    g = np.stack(np.meshgrid(np.linspace(*y_range, 11), np.linspace(*dy_range, 11)), -1)
    X = g.reshape(-1, 2)
    model = FBFRegressor(n_mf=5, input_range=[y_range, dy_range]).fit(X, X.sum(axis=1))
    return FuzzyInverse([model], 1, 1)


def test_fuzzy_inverse_reports_where_its_features_leave_its_region():
    inv = lag_fuzzy_inverse()
    D = np.zeros((6, 1, 2))
    D[2:4, 0, 1] = [1.5, 2.5]  # y' above its range at samples 2, 3
    D[5, 0, 0] = -0.5  # y below at sample 5
    t = np.arange(6) * 0.5
    ev = inv.domain_events(D, t)
    assert ev == [
        DomainEvent(1.0, 1.5, 0, "y0'", 2.5, -1.0, 1.0),
        DomainEvent(2.5, 2.5, 0, "y0", -0.5, 0.0, 1.0),
    ]
    assert DomainEvent.from_dict(ev[0].to_dict()) == ev[0]


@pytest.mark.parametrize("engine", ["numpy", "casadi"])
def test_a_run_outside_the_learned_region_records_the_events(engine):
    plant = linear_plant()
    fast = design_filter(0.5, order=1)  # a full-range step asks for y' of about 8
    res = simulate(
        plant, NIMC(fast, lag_fuzzy_inverse()), "square", 0.01, 10.0, "rk", engine=engine
    )
    assert res.meta["engine"] == {"numpy": "python"}.get(engine, engine)
    ev = res.domain_events()
    # named by the plant's output (the inverse's own events say y0, y0')
    assert ev[0].feature == "y'" and {e.feature for e in ev} == {"y", "y'"}
    assert ev[0].t_start == pytest.approx(
        0.01 * (1 + np.flatnonzero(np.abs(res.signals["features"][:, 0, 1]) > 1.02)[0])
    )
    assert abs(ev[0].peak) > 1.0
    assert "left its region" in res.summary()
    # inside its region: no events
    slow = simulate(
        plant,
        NIMC(design_filter(20.0, order=1), lag_fuzzy_inverse()),
        "square",
        0.01,
        10.0,
        "rk",
        engine=engine,
    )
    assert slow.domain_events() == []


def test_where_the_authority_is_lost_both_engines_saturate_alike():
    """A high authority threshold (cos y < 0.2): the inverse refuses at many samples."""
    plant = cos_plant()
    runs = {}
    for engine in ("python", "casadi"):
        ctrl = NIMC(F1, ExactInverse(plant, authority_threshold=0.2), u_limit=10.0)
        runs[engine] = simulate(plant, ctrl, BEYOND, 0.01, 10.0, "rk", engine=engine)
    py, cs = runs["python"], runs["casadi"]
    assert cs.meta["engine"] == "casadi" and not py.diverged and not cs.diverged
    inv = ExactInverse(plant, authority_threshold=0.2)
    refused = []
    for D in py.signals["features"]:
        try:
            inv(D)
            refused.append(False)
        except NotInvertibleError:
            refused.append(True)
    refused = np.array(refused)
    assert refused.sum() > 50  # the saturating path ran, not only clipping
    assert np.all(py.signals["saturated"][refused, 0])
    assert np.all(np.abs(py.u[1:][refused, 0]) == 10.0)
    np.testing.assert_array_equal(cs.signals["saturated"], py.signals["saturated"])
    np.testing.assert_allclose(cs.u, py.u, rtol=0, atol=1e-9)
