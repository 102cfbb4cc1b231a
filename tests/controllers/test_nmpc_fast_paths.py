"""The NMPC's cheap forms of its per-sample arithmetic give the numbers of the plain forms.

Issue 32: the disturbance update's 1 x 1 least squares, the hold step's dense outputs
and the plan's limit and defect figures are computed with fewer numpy calls; each is
checked here against the form it replaced, bit for bit.
"""

import casadi as ca
import numpy as np

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NMPC
from nimc_toolbox.controllers.nmpc import _controller
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant

from ..own_plants import readme_tank as tank
from ..own_plants import sqrt_furnace

F = design_filter(1.0, order=1)
DT = 0.05


def coupled() -> Plant:
    """Two coupled channels: the hold step's Jacobian in u is dense and not symmetric."""
    return Plant(
        lambda d, u, p: (
            d[1]
            + ca.vertcat(
                p.a * d[0][0] - u[0] - 0.1 * u[0] ** 2 - 0.5 * u[1],
                2.0 * d[0][1] - 3.0 * u[1] + 0.2 * u[0],
            )
        ),
        order=1,
        outputs=["y1", "y2"],
        inputs=["u1", "u2"],
        parameters={"a": 1.0},
        operating_range=[(0.0, 1.0), (0.0, 1.0)],
        name="coupled",
    )


def test_the_one_output_least_squares_is_lstsq_bit_for_bit():
    rng = np.random.default_rng(7)
    g = rng.standard_normal(3000) * 10.0 ** rng.uniform(-300, 300, 3000)
    b = rng.standard_normal(3000) * 10.0 ** rng.uniform(-300, 300, 3000)
    g[:4], b[4:8] = [0.0, 1e-320, np.inf, np.nan], [0.0, 1e-320, np.inf, np.nan]
    with np.errstate(all="ignore"):
        for gi, bi in zip(g, b, strict=True):
            G, B = np.array([[gi]]), np.array([bi])
            try:
                want = np.linalg.lstsq(G, B, rcond=None)[0]
            except np.linalg.LinAlgError:
                continue  # the same call inside: the same error
            got = _controller._least_squares(G, B)
            assert got.tobytes() == want.tobytes(), (gi, bi)
    G2 = np.array([[2.0, 1.0], [1.0, 3.0]])
    np.testing.assert_array_equal(
        _controller._least_squares(G2, np.ones(2)), np.linalg.lstsq(G2, np.ones(2), rcond=None)[0]
    )


def test_a_run_with_the_disturbance_estimate_is_the_lstsq_run(monkeypatch):
    ref = np.r_[np.full(30, 1.0), np.full(31, 1.4)]
    kw = {"u_limit": [(0.0, 3.0)]}
    fast = simulate(tank(0.6), NMPC(F, tank(), solver="sqp-rti", **kw), ref, DT, 3.0, "rk")
    monkeypatch.setattr(
        _controller, "_least_squares", lambda G, b: np.linalg.lstsq(G, b, rcond=None)[0]
    )
    plain = simulate(tank(0.6), NMPC(F, tank(), solver="sqp-rti", **kw), ref, DT, 3.0, "rk")
    assert np.ptp(plain.signals["disturbance"]) > 0  # the estimate moved
    np.testing.assert_array_equal(fast.u, plain.u)
    np.testing.assert_array_equal(
        np.asarray(fast.signals["disturbance"]), np.asarray(plain.signals["disturbance"])
    )


def test_the_dense_hold_reads_the_jacobian_column_major():
    c = NMPC(F, coupled(), solver="sqp-rti")
    c.reset(DT, np.full(2, 0.2))
    ocp = c.ocp
    assert ocp._hold_dense and ocp.hold_step.sparsity_out(1).nnz() == 4
    x, u = np.array([0.3, 0.6]), np.array([0.2, -0.1])
    top, jac = ocp.hold(x, u)
    ref_top, ref_jac = ocp.hold_step(x, u)
    np.testing.assert_array_equal(top, np.asarray(ref_top).ravel())
    np.testing.assert_array_equal(jac, np.asarray(ref_jac))
    assert jac[0, 1] != jac[1, 0]  # a transposed read would differ
    again = ocp.hold(x, 2 * u)[1]
    np.testing.assert_array_equal(jac, np.asarray(ref_jac))  # a new array, not the buffer
    assert again is not jac


def test_the_plans_limit_and_defect_figures_are_the_element_wise_ones():
    c = NMPC(F, tank(), solver="sqp-rti", u_limit=[(0.0, 1.2)], du_limit=2.0)
    ref = np.r_[np.full(20, 1.0), np.full(21, 1.6)]
    seen = []
    simulate(tank(), c, ref, DT, 2.0, "rk")  # builds the problem
    ocp = c.ocp
    N = c.settings.horizon
    # a solve far from the plan: the real-time iteration leaves a defect, and the plan
    # may sit on its bounds
    for x0, target in ((0.6, 1.6), (1.5, 0.8), (1.0, 1.0)):
        guess = (np.full((N + 1, 1), x0), np.full((N, 1), 0.5))
        sol = ocp.solve(
            np.array([x0]), np.full((N, 1), target), np.array([target]), np.array([0.5]), guess
        )
        w, g = ocp._wg[: ocp.n_w], ocp._wg[ocp.n_w :]
        off = np.maximum(np.maximum(ocp.lbg - g, g - ocp.ubg), 0.0)
        bounds = np.maximum(np.maximum(ocp.lbw - w, w - ocp.ubw), 0.0)
        violation = max(off[ocp.rate_rows].max(initial=0.0), bounds.max(initial=0.0))
        defect = off[~ocp.rate_rows].max(initial=0.0)
        assert sol.violation == violation and sol.defect == defect
        seen.append((violation, defect))
    assert any(d > 0 for _, d in seen)
    assert any(v != d for v, d in seen)


def test_an_infinite_input_gain_skips_the_disturbance_update_not_the_run():
    # u enters through sqrt: at u = 0 (the lower bound) the hold step's gain is inf,
    # where lstsq raised LinAlgError out of simulate (and compare)
    furnace = sqrt_furnace()
    c = NMPC(design_filter(3.0, order=1), furnace, u_limit="0:4", solver="sqp-rti")
    res = simulate(furnace, c, np.full(51, 600.0), 0.02, 1.0)
    assert res.u.shape[0] == 51
    assert np.isfinite(np.asarray(res.signals["disturbance"], dtype=float)).all()
