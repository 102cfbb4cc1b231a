"""Identification from a closed-loop log: a controller that saw the noisy sensor drove u."""

from __future__ import annotations

import numpy as np
import pytest

from nimc_toolbox.design import IdentificationData, excitation, identify_from_data, matched_inputs
from nimc_toolbox.design._derivatives import centred_weights
from nimc_toolbox.design._from_data import DEFAULT_RIDGE
from nimc_toolbox.exceptions import DataQualityError
from nimc_toolbox.filters import design_filter


def _plant(order: int):
    def f(x: np.ndarray, u: float) -> np.ndarray:
        gain = u * (1 + 0.2 * np.tanh(u))
        if order == 1:
            return np.array([-x[0] - 0.3 * np.sin(x[0]) + gain])
        return np.array([x[1], -x[0] - 1.2 * x[1] - 0.5 * x[0] ** 3 + gain])

    return f


def closed_loop_log(order: int, n: int = 2000, dt: float = 0.02, noise: float = 0.01):
    """A PI(D) loop on a nonlinear plant tracking an APRBS reference; sensor noise at
    ``noise`` of the span 2 reaches the controller and the log."""
    ex = excitation([(-1.0, 1.0)], dt=dt, settling_time=8.0, order=order, n_samples=n + 1,
                    seed=0, kind="reference", dither=0.0)  # fmt: skip
    r, f = ex.signal[:, 0], _plant(order)
    rng = np.random.default_rng(1)
    kp, ki, kd = (3.0, 3.0, 0.0) if order == 1 else (4.0, 3.0, 1.5)
    x, ys, us = np.zeros(order), [0.0], [0.0]
    rf, integ, d, e_prev = r[0], 0.0, 0.0, 0.0
    for k in range(1, n + 1):
        rf += (1 - np.exp(-dt / 0.5)) * (r[k] - rf)
        e = rf - (ys[-1] + 2 * noise * rng.standard_normal())
        integ += e * dt
        d = d + (dt / 0.2) * ((e - e_prev) / dt - d) if k > 1 else 0.0
        e_prev = e
        u = float(np.clip(kp * e + ki * integ + kd * d, -4, 4))
        for _ in range(4):  # RK4 substeps under the hold
            h = dt / 4
            k1 = f(x, u)
            k2 = f(x + h / 2 * k1, u)
            k3 = f(x + h / 2 * k2, u)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + f(x + h * k3, u))
        ys.append(float(x[0]))
        us.append(u)
    y = np.array(ys) + 2 * noise * rng.standard_normal(n + 1)
    return IdentificationData(ex.t, np.array(us), y, source="closed-loop log")


def test_matched_inputs_keep_a_polynomial_and_average_noise():
    k = np.arange(300, dtype=float)
    poly = (1e-3 * k - 0.1) ** 3 + 0.5 * k * 1e-2
    out = matched_inputs(poly[:, None], 20, 4)  # made odd: 21, centred on the interval
    assert np.isnan(out[:10]).all() and np.isnan(out[-10:]).all()
    assert np.isfinite(out[10:-10]).all()
    np.testing.assert_allclose(out[10:-10, 0], poly[10:-10], atol=1e-10)  # degree 3 <= 4
    noisy = np.random.default_rng(0).standard_normal((3000, 1))
    sm = matched_inputs(noisy, 41, 2)
    gain = float(np.linalg.norm(centred_weights(1, 41, 2)[0]))  # noise sd after the window
    assert np.nanstd(sm) == pytest.approx(gain, rel=0.1) and gain < 0.3


def test_a_closed_loop_log_is_refused_open_loop_and_learned_closed_loop():
    data = closed_loop_log(1)
    F = design_filter(2.0, None, order=1)
    with pytest.raises(DataQualityError, match="only 0 of 2000 intervals are usable"):
        identify_from_data(data, F, order=1, n_mf=3)  # u moves every sample: all "jumps"
    res = identify_from_data(data, F, order=1, n_mf=3, closed_loop=True)
    assert res.kept.mean() > 0.95
    # the matched smoothing takes the sensor noise the PI fed into u out of the targets
    # (against the raw applied u the held-out error is 0.094)
    assert res.validation_rms[0] < 0.08


@pytest.mark.slow
@pytest.mark.parametrize("order", [1, 2])
def test_the_order_of_a_closed_loop_log_is_found(order):
    res = identify_from_data(
        closed_loop_log(order, n=3000), design_filter(2.0, 0.9, order=4), closed_loop=True
    )
    assert res.order == order, res.selection.rule


def test_nimc_identify_takes_a_closed_loop_log(tmp_path, capsys):
    from nimc_toolbox.cli import main

    log = tmp_path / "cl.csv"
    data = closed_loop_log(1)
    np.savetxt(log, np.column_stack([data.t, data.u, data.y]), delimiter=",", header="t,u,y",
               comments="")  # fmt: skip
    args = ["identify", str(log), "--filter-ts", "2", "--order", "1", "--n-mf", "3"]
    assert main([*args, "--out", str(tmp_path / "a.npz")]) == 2
    assert "only 0 of 2000 intervals are usable" in capsys.readouterr().err
    assert main([*args, "--closed-loop", "--out", str(tmp_path / "b.npz")]) == 0
    assert (tmp_path / "b.npz").is_file()


def test_identify_from_data_passes_the_ridge_to_the_fit():
    data = closed_loop_log(1)
    F = design_filter(2.0, None, order=1)
    default = identify_from_data(data, F, order=1, n_mf=3, closed_loop=True)
    assert default.inverse.models[0].ridge_ == DEFAULT_RIDGE  # a tenth of one sample's weight
    plain = identify_from_data(data, F, order=1, n_mf=3, closed_loop=True, ridge=None)
    assert not hasattr(plain.inverse.models[0], "ridge_")  # None: the unregularised fit
    big = identify_from_data(data, F, order=1, n_mf=3, closed_loop=True, ridge=1e6)
    m = big.inverse.models[0]
    assert m.ridge_ == 1e6
    # a huge ridge toward the affine prior leaves the affine fit: worse than the FBF
    assert big.validation_rms[0] > plain.validation_rms[0]
    gcv = identify_from_data(data, F, order=1, n_mf=3, closed_loop=True, ridge="gcv")
    assert 0 < gcv.inverse.models[0].ridge_ < 1e6
