"""design.widen_reference: a pilot's shortfall against its reference stretches the levels."""

from __future__ import annotations

import numpy as np
import pytest

from nimc_toolbox.design import (
    MAX_WIDENING,
    IdentificationData,
    excitation,
    widen_reference,
)
from nimc_toolbox.exceptions import DataQualityError, InvalidParameterError

REGION = (0.5, 2.0)  # a tank's level in metres, middle 1.25


def _reference(n: int = 3000):
    return excitation([REGION], dt=0.05, settling_time=16.0, n_samples=n, kind="reference",
                      dither=0.0, seed=3)  # fmt: skip


def _pilot(ex, gain_low: float, gain_high: float, n: int = 800, noise: float = 0.0):
    """A loop whose output settles at ``gain`` times the reference's offset from the middle
    (per side): the independent reference the stretch must invert."""
    mid = 0.5 * sum(REGION)
    r = ex.signal[:n, 0] - mid
    y = mid + np.where(r < 0, gain_low, gain_high) * r
    y = y + noise * np.random.default_rng(0).standard_normal(n)
    return IdentificationData.from_arrays(np.zeros((n, 1)) + np.arange(n)[:, None] % 7, y[:, None],
                                          dt=0.05)  # fmt: skip


def test_the_stretch_inverts_a_known_shortfall_per_side_and_reaches_the_ends():
    ex = _reference()
    before = ex.signal.copy()
    w = widen_reference(ex, _pilot(ex, 0.8, 0.7), REGION)
    down, up = w.stretch[0]
    assert down == pytest.approx(1 / 0.8, rel=1e-9)
    assert up == pytest.approx(1 / 0.7, rel=1e-9)
    mid = 0.5 * sum(REGION)
    r, r2 = ex.signal[:, 0], w.excitation.signal[:, 0]
    # the same holds: the widened reference changes exactly where the first one did
    assert np.array_equal(np.diff(r) != 0, np.diff(r2) != 0)
    # the loop (output = gain x offset) now ends its holds at the first reference's
    # levels: where the excitation put them over the region
    y2 = mid + np.where(r2 < mid, 0.8, 0.7) * (r2 - mid)
    span = REGION[1] - REGION[0]
    np.testing.assert_allclose(y2, r, atol=1e-12)
    # and never asks beyond max_widening of the span past an end
    assert r2.max() <= REGION[1] + MAX_WIDENING * span + 1e-12
    assert r2.min() >= REGION[0] - MAX_WIDENING * span - 1e-12
    assert np.array_equal(ex.signal, before)  # the user's excitation is not mutated


def test_a_side_that_followed_keeps_its_levels_and_the_clip_holds():
    ex = _reference()
    w = widen_reference(ex, _pilot(ex, 1.0, 0.2), REGION, max_widening=0.1)
    assert w.stretch[0][0] == 1.0
    mid = 0.5 * sum(REGION)
    below = ex.signal[:, 0] < mid
    assert np.array_equal(w.excitation.signal[below, 0], ex.signal[below, 0])
    assert w.excitation.signal[:, 0].max() == pytest.approx(REGION[1] + 0.1 * 1.5)
    assert w.clipped[0] > 0
    assert "stretched by 1 below the middle and 5 above" in w.describe()[0]


def test_bad_pilots_and_arguments_are_refused():
    ex = _reference()
    flat = IdentificationData.from_arrays(np.arange(800.0)[:, None] % 5, np.full((800, 1), 1.25),
                                          dt=0.05)  # fmt: skip
    with pytest.raises(DataQualityError, match="does not follow the reference"):
        widen_reference(ex, flat, REGION)
    u = excitation([(0.0, 6.0)], dt=0.05, settling_time=16.0, n_samples=3000)
    with pytest.raises(InvalidParameterError, match="kind 'reference'"):
        widen_reference(u, _pilot(ex, 0.8, 0.8), REGION)
    with pytest.raises(InvalidParameterError, match="low < high"):
        widen_reference(ex, _pilot(ex, 0.8, 0.8), (2.0, 0.5))
    with pytest.raises(InvalidParameterError, match="max_widening"):
        widen_reference(ex, _pilot(ex, 0.8, 0.8), REGION, max_widening=-0.1)
    with pytest.raises(InvalidParameterError, match="pilot has 4000 samples"):
        widen_reference(_reference(3000), _pilot(_reference(5000), 0.8, 0.8, n=4000), REGION)
