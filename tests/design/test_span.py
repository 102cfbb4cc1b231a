"""The logged span of each output against the operating region (design._span)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from nimc_toolbox.design import (
    MIN_SPAN_SHARE,
    IdentificationData,
    excitation,
    identify_from_data,
    span_coverage,
)
from nimc_toolbox.exceptions import CoverageWarning, InvalidParameterError, ShapeError
from nimc_toolbox.filters import design_filter


def test_share_of_a_uniform_log_by_hand():
    y = np.linspace(-1.0, 1.0, 2001)[:, None]
    # the 1st and 99th percentiles of an even grid over [-1, 1] are -0.98 and 0.98
    s = span_coverage(y, [(-2.0, 2.0)], ["x"])
    assert s.logged[0] == pytest.approx((-0.98, 0.98))
    assert s.share[0] == pytest.approx(1.96 / 4.0)
    assert not s.ok
    assert "49%" in s.describe()[0] and "'x'" in s.describe()[0]


def test_share_counts_only_the_overlap_and_two_outputs_apart():
    y = np.column_stack([np.linspace(0.0, 1.0, 1001), np.linspace(5.0, 6.0, 1001)])
    s = span_coverage(y, [(-1.0, 0.5), (5.0, 6.0)], ["a", "b"])
    assert s.share[0] == pytest.approx((0.5 - 0.01) / 1.5)
    assert s.share[1] == pytest.approx(0.98)
    far = span_coverage(y[:, :1], [(10.0, 11.0)], ["a"])
    assert far.share == (0.0,)


def test_a_noise_spike_is_not_coverage():
    y = np.zeros((1000, 1))
    y[::100] = 1.0  # 1 % of the samples
    s = span_coverage(y, [(0.0, 1.0)], ["y"])
    assert s.share[0] < 0.05


def test_bad_arguments_are_refused():
    with pytest.raises(InvalidParameterError, match="low < high"):
        span_coverage(np.zeros((5, 1)), [(1.0, 0.0)], ["y"])
    with pytest.raises(ShapeError, match="names"):
        span_coverage(np.zeros((5, 2)), [(0.0, 1.0)], ["y"])
    with pytest.raises(InvalidParameterError, match="no samples"):
        span_coverage(np.zeros((0, 1)), [(0.0, 1.0)], ["y"])


def _log() -> IdentificationData:
    """y' = -y + u over dt 0.05 (exact ZOH), a rate-limited APRBS in [-1, 1]."""
    dt, n = 0.05, 2000
    ex = excitation([(-1.0, 1.0)], dt=dt, settling_time=4.0, order=1, n_samples=n, seed=2,
                    rate_limit=2.0 / 0.8)  # fmt: skip
    u = ex.signal[:, 0]
    y = np.zeros(n)
    for k in range(1, n):
        y[k] = y[k - 1] * np.exp(-dt) + (1 - np.exp(-dt)) * u[k]
    return IdentificationData(ex.t, ex.signal, y)


def test_identify_from_data_flags_a_log_short_of_the_region():
    data = _log()
    lo, hi = np.percentile(data.y[:, 0], [1, 99])
    F = design_filter(1.0, order=1)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CoverageWarning)
        inside = identify_from_data(data, F, order=1, n_mf=3, region=[(lo, hi)])
    assert inside.span is not None and inside.span.share[0] > MIN_SPAN_SHARE
    wide = (lo - (hi - lo), hi + (hi - lo))  # three times the logged span
    with pytest.warns(CoverageWarning, match="spans 3[0-9]% of the region"):
        res = identify_from_data(data, F, order=1, n_mf=3, region=[wide])
    assert res.span.share[0] == pytest.approx(1 / 3, abs=0.03)
    assert any("spans" in note for note in res.notes)
    assert identify_from_data(data, F, order=1, n_mf=3).span is None
    with pytest.raises(InvalidParameterError, match="region"):
        identify_from_data(data, F, order=1, n_mf=3, region=[(1.0, -1.0)])
