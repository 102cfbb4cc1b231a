import control
import numpy as np
import pytest

from nimc_toolbox import SimResult, simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.exceptions import InvalidParameterError, ShapeError
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import seed_plant
from nimc_toolbox.references import initial_state, reference_signal, standard_reference

F = design_filter(1.5, 0.9, rule="dissertation")


@pytest.fixture(scope="module")
def run():
    plant = seed_plant("cylindrical_robot")
    Fr = design_filter(4 / (0.9 * 4.5), 0.9, rule="dissertation")
    return simulate(plant, NIMC(Fr, ExactInverse(plant)), "square", 0.01, 12.0, "rk")


def test_result_arrays_are_aligned_on_the_grid(run):
    N = 1200
    assert run.t.shape == (N + 1,)
    for name in ("r", "y_d", "v", "y", "u", "d"):
        assert getattr(run, name).shape == (N + 1, 2), name
    assert run.a.shape == (N + 1,)
    np.testing.assert_array_equal(run.u[0], [0.0, 0.0])
    np.testing.assert_allclose(run.d, run.y - run.v, atol=1e-15)
    # y_d is the discretised filter applied to r, independently recomputed
    t = run.t
    F_robot = design_filter(4 / (0.9 * 4.5), 0.9, rule="dissertation")
    Fd = control.c2d(F_robot, 0.01, "backward_diff")
    ref = control.forced_response(Fd, T=t[1:] - t[1], U=run.r[1:, 0] - run.r[0, 0]).outputs
    np.testing.assert_allclose(run.y_d[1:, 0], ref + run.y[0, 0], atol=1e-10)
    mse = np.mean((run.y[1:] - run.y_d[1:]) ** 2, axis=0)
    np.testing.assert_allclose(run.mse, mse, rtol=1e-12)


def test_save_load_round_trip(run, tmp_path):
    path = run.save(tmp_path / "run")
    back = SimResult.load(path)
    for name in ("t", "r", "y_d", "v", "y", "u", "d", "a", "mse"):
        np.testing.assert_array_equal(getattr(back, name), getattr(run, name))
    assert back.meta == run.meta
    np.testing.assert_array_equal(back.signals["features"], run.signals["features"])


def test_plot_and_timeresponse(run):
    fig = run.plot()
    assert len(fig.axes) == 8  # per output: (r, y_d, y | v, y) and (u | d)
    labels = [line.get_label() for line in fig.axes[0].get_lines()]
    assert labels == ["r", "$y_d$", "theta"]
    np.testing.assert_array_equal(fig.axes[2].get_lines()[0].get_ydata(), run.u[1:, 0])
    assert fig.axes[2].get_title().startswith("input tau1: peak")
    np.testing.assert_array_equal(fig.axes[3].get_lines()[0].get_ydata(), run.d[:, 0])
    tr = run.to_timeresponse()
    assert isinstance(tr, control.TimeResponseData)
    np.testing.assert_array_equal(tr.outputs, run.y.T)
    assert tr.output_labels == ["theta", "r"]


def test_metrics_report_settling_overshoot_and_effort(run):
    m = run.metrics()
    assert set(m) == {"theta", "r"}
    assert m["theta"]["settling_time"] == pytest.approx(
        m["theta"]["settling_time_desired"], rel=0.02
    )
    assert m["r"]["effort_max"] > 0


def test_standard_references_keep_plants_in_range():
    t = np.linspace(0, 20, 2001)
    ip = standard_reference("square", seed_plant("inverted_pendulum"), t)
    assert np.abs(ip).max() == 0.2 and ip[0, 0] == 0.0
    robot = standard_reference("square", seed_plant("cylindrical_robot"), t)
    assert robot[:, 1].min() == pytest.approx(0.7) and robot[0, 1] == 1.0
    np.testing.assert_array_equal(initial_state(seed_plant("cylindrical_robot")), [0, 1, 0, 0])
    with pytest.raises(InvalidParameterError, match="unknown reference"):
        standard_reference("ramp", seed_plant("pendulum"), t)


def test_reference_given_as_array_or_callable():
    plant = seed_plant("pendulum")
    t = np.arange(5) * 0.1
    np.testing.assert_array_equal(reference_signal(np.ones(5), plant, t), np.ones((5, 1)))
    np.testing.assert_array_equal(reference_signal(lambda s: 2 * s, plant, t)[:, 0], 2 * t)
    with pytest.raises(ShapeError, match="reference must have shape"):
        reference_signal(np.ones(4), plant, t)
    with pytest.raises(InvalidParameterError, match="finite"):
        reference_signal(np.full(5, np.nan), plant, t)


def test_simulate_rejects_bad_arguments():
    plant = seed_plant("pendulum")
    c = NIMC(F, ExactInverse(plant))
    with pytest.raises(InvalidParameterError, match="dt must be > 0"):
        simulate(plant, c, "step", 0.0, 1.0)
    with pytest.raises(InvalidParameterError, match="shorter than one sample"):
        simulate(plant, c, "step", 0.01, 0.001)
    with pytest.raises(InvalidParameterError, match="shorter than one sample"):
        simulate(plant, c, "step", 0.01, 0.008)  # round(0.8) = 1 sample would end at 0.01
    assert simulate(plant, c, "step", 0.01, 0.01).t[-1] == 0.01  # one whole sample is a run
    with pytest.raises(InvalidParameterError, match="integrator must be one of"):
        simulate(plant, c, "step", 0.01, 1.0, "euler")


def test_a_run_starts_at_rest_at_r0_whatever_the_reference_form():
    """A tank that lives at h in [0.8, 1.6], in its own coordinates (no deviation variables)."""
    import casadi as ca

    from nimc_toolbox.controllers import NIMC, ExactInverse
    from nimc_toolbox.filters import design_filter
    from nimc_toolbox.plants import Plant
    from nimc_toolbox.references import square

    tank = Plant(
        lambda d, u, p: d[1] + p.k * ca.sqrt(ca.fmax(d[0], 0.0)) - 0.8 * u,
        order=1,
        outputs=["h"],
        inputs=["q"],
        parameters={"k": 0.5},
        operating_range=[(0.8, 1.6)],
        input_range=[(0.0, np.inf)],
    )
    F1 = design_filter(2.0, order=1)
    ref = square(0.8, 1.6, 10.0)
    res = simulate(tank, NIMC(F1, ExactInverse(tank)), ref, 0.01, 20.0)
    assert res.y[0, 0] == 0.8 and not res.diverged
    assert res.mse[0] < 1e-6, res.mse
    held = 0.5 * np.sqrt(1.6) / 0.8  # the inflow that holds h = 1.6, by hand
    assert res.u[499, 0] == pytest.approx(held, rel=1e-3)  # t = 4.99 s, settled at 1.6
    named = simulate(tank, NIMC(F1, ExactInverse(tank)), "square", 0.01, 20.0)
    assert named.y[0, 0] == pytest.approx(1.2)  # the middle of the operating range
    assert named.r[1:].min() == pytest.approx(0.8) and named.r.max() == pytest.approx(1.6)
