"""The order from an open-loop log of a slow third-order chain (known order, noisy sensor)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from nimc_toolbox.design import (
    IdentificationData,
    excitation,
    identify_from_data,
    select_order,
    smooth_derivatives,
)
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant, make_stepper


def _open_loop_features(as_data: bool = False):
    """A three-lag chain in its own scales (output near 1e2, time constant 10 time units),
    logged open loop under a rate-limited APRBS, sensor noise 1 % of the span."""
    tau, gain = 10.0, 100.0
    plant = Plant(
        lambda d, u, p: tau**3 * d[3] + 3 * tau**2 * d[2] + 3 * tau * d[1] + d[0]
        - gain * (1 + 0.2 * ca.tanh(u)) * u,
        order=3, outputs=["T"], inputs=["P"], parameters={},
        operating_range=[(-100.0, 100.0)], input_range=[(-2.0, 2.0)], name="chain",
    )  # fmt: skip
    dt, n = 0.2, 3000
    ex = excitation([(-1.2, 1.2)], dt=dt, settling_time=80.0, n_samples=n, seed=4,
                    rate_limit=2.4 / 16.0)  # fmt: skip
    Y, _ = make_stepper(plant, dt, "rk").run(ex.signal[1:], plant.equilibrium([0.0]).x)
    Y = np.vstack([[0.0], Y]) if len(Y) == n - 1 else Y
    y = Y[:, 0] + 2.0 * np.random.default_rng(5).standard_normal(n)
    if as_data:
        return IdentificationData(ex.t, ex.signal, y[:, None])
    sm = smooth_derivatives(y, dt, 4)
    F = sm.levels[sm.valid].transpose(0, 2, 1)
    per = {m: F[:, :, : m + 1] for m in (1, 2, 3, 4)}
    return per, ex.signal[1:, 0][sm.valid], max(sm.window)


def test_the_known_order_is_recovered_with_the_fits_ridge():
    per, u, block = _open_loop_features()
    sel = select_order(per, u, block=block, ridge=0.1, prior="affine")
    assert sel.order == 3, sel.rule
    # the needed derivative lowers the held-out error markedly
    assert sel.validation_rms[2] < 0.8 * sel.validation_rms[1]
    # what the ridge is for: unregularised, the sparse rules of the thin open-loop feature
    # set extrapolate into the held-out blocks and the third derivative looks useless
    assert select_order(per, u, block=block).order != 3


@pytest.mark.slow
def test_identify_from_data_judges_the_order_with_its_own_ridge():
    data = _open_loop_features(as_data=True)
    res = identify_from_data(data, design_filter(40.0, 0.9, order=4), n_mf=3)
    assert res.order == 3, res.selection.rule
