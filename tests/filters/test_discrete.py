import control
import numpy as np
import pytest

from nimc_toolbox.exceptions import InvalidParameterError, ShapeError
from nimc_toolbox.filters import DiscreteFilter, design_filter

SEED = control.tf([8.778], [1, 5.33, 8.778])
METHODS = ["backward_diff", "zoh", "tustin"]


@pytest.mark.parametrize("method", METHODS)
def test_output_matches_python_control_c2d(method):
    rng = np.random.default_rng(0)
    e = rng.standard_normal(300)
    f = DiscreteFilter(SEED, 0.01, method=method)
    out = f.run(e)
    t = np.arange(300) * 0.01
    want = control.forced_response(control.c2d(SEED, 0.01, method=method), T=t, U=e).outputs
    np.testing.assert_allclose(out[:, 0, 0], want, rtol=1e-9, atol=1e-12)


def test_backward_euler_derivatives_are_backward_differences_and_satisfy_the_ode():
    rng = np.random.default_rng(1)
    e = rng.standard_normal(200)
    dt = 0.01
    out = DiscreteFilter(SEED, dt).run(e)[:, 0, :]
    v = np.concatenate([[0.0, 0.0], out[:, 0]])
    np.testing.assert_allclose(out[:, 1], (v[2:] - v[1:-1]) / dt, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(
        out[:, 2], (v[2:] - 2 * v[1:-1] + v[:-2]) / dt**2, rtol=1e-7, atol=1e-9
    )
    # eq 3.29 at every sample: v'' + 5.33 v' + 8.778 v = 8.778 e
    np.testing.assert_allclose(
        out[:, 2] + 5.33 * out[:, 1] + 8.778 * out[:, 0], 8.778 * e, rtol=1e-9, atol=1e-9
    )


def test_zoh_state_is_the_continuous_state_at_the_samples():
    dt = 0.02
    out = DiscreteFilter(SEED, dt, method="zoh").run(np.ones(100))[:, 0, :]
    t = np.arange(100) * dt
    ss = control.ss(SEED)
    resp = control.step_response(SEED, T=t)
    np.testing.assert_allclose(out[:, 0], resp.outputs, atol=1e-10)
    # derivative of the continuous step response: impulse response
    imp = control.impulse_response(SEED, T=t).outputs
    np.testing.assert_allclose(out[1:, 1], imp[1:], atol=1e-9)
    assert ss.nstates == 2


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("order", [1, 2, 3])
def test_dc_gain_is_one(method, order):
    F = design_filter(1.0, None if order == 1 else 0.9, order=order)
    f = DiscreteFilter(F, 0.005, method=method)
    assert float(np.real(control.dcgain(f.discrete[0]))) == pytest.approx(1.0, rel=1e-9)
    out = f.run(np.ones(3000))
    assert out[-1, 0, 0] == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_allclose(out[-1, 0, 1:], 0.0, atol=1e-7)


@pytest.mark.parametrize("method", METHODS)
def test_discrete_step_converges_to_the_continuous_one_at_order_dt(method):
    errors = []
    for dt in (0.01, 0.005, 0.0025):
        n = round(4.0 / dt)
        t = np.arange(n) * dt
        v = DiscreteFilter(SEED, dt, method=method).run(np.ones(n))[:, 0, 0]
        errors.append(np.abs(v - control.step_response(SEED, T=t).outputs).max())
    errors = np.array(errors)
    if method == "zoh":  # a step is piecewise constant: ZOH is exact at the samples
        assert errors.max() < 1e-12
        return
    assert errors[0] < 0.05
    ratios = errors[:-1] / errors[1:]
    assert np.all(ratios > 1.8), ratios  # halving dt at least about halves the error


def test_step_path_and_whole_signal_path_agree():
    rng = np.random.default_rng(2)
    e = rng.standard_normal((400, 2))
    F2 = [SEED, design_filter(1.0, 0.7)]
    for method in METHODS:
        a = DiscreteFilter(F2, 0.01, method=method)
        stepped = np.array([a.step(ek) for ek in e])
        whole = DiscreteFilter(F2, 0.01, method=method).run(e)
        np.testing.assert_allclose(stepped, whole, rtol=1e-12, atol=1e-12)


def test_channels_are_independent():
    rng = np.random.default_rng(3)
    e = rng.standard_normal((100, 2))
    F1, F2 = SEED, design_filter(1.0, 0.7)
    both = DiscreteFilter([F1, F2], 0.01).run(e)
    np.testing.assert_allclose(both[:, 0], DiscreteFilter(F1, 0.01).run(e[:, 0])[:, 0], rtol=1e-12)
    np.testing.assert_allclose(both[:, 1], DiscreteFilter(F2, 0.01).run(e[:, 1])[:, 0], rtol=1e-12)


@pytest.mark.parametrize("method", METHODS)
def test_reset_to_a_steady_state(method):
    f = DiscreteFilter(SEED, 0.01, method=method)
    f.reset([0.3])
    for _ in range(5):
        out = f.step([0.3])
        np.testing.assert_allclose(out[0], [0.3, 0.0, 0.0], atol=1e-12)
    f.reset()
    assert f.step([0.0])[0, 0] == 0.0


def test_bad_inputs_raise():
    with pytest.raises(InvalidParameterError, match="dt must be > 0"):
        DiscreteFilter(SEED, 0.0)
    with pytest.raises(InvalidParameterError, match="too coarse"):
        DiscreteFilter(SEED, 0.1)
    with pytest.raises(InvalidParameterError, match="method must be one of"):
        DiscreteFilter(SEED, 0.01, method="euler")
    with pytest.raises(InvalidParameterError, match="constant numerator"):
        DiscreteFilter(control.tf([1, 1], [1, 2, 1]), 0.01)
    with pytest.raises(InvalidParameterError, match="unit DC gain"):
        DiscreteFilter(control.tf([2], [1, 2, 1]), 0.01)
    with pytest.raises(InvalidParameterError, match="not stable"):
        DiscreteFilter(control.tf([1], [1, -1, 1]), 0.01)
    with pytest.raises(InvalidParameterError, match="same order"):
        DiscreteFilter([SEED, control.tf([1], [1, 1])], 0.01)
    with pytest.raises(InvalidParameterError, match="continuous-time SISO"):
        DiscreteFilter(control.c2d(SEED, 0.01), 0.01)
    f = DiscreteFilter(SEED, 0.01)
    with pytest.raises(ShapeError, match=r"e must have shape \(1,\)"):
        f.step([1.0, 2.0])
    with pytest.raises(ShapeError, match="n_samples, 1"):
        f.run(np.ones((10, 2)))
