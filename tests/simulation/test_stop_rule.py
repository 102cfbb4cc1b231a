"""simulate's default stop rule: BOUND_SPANS spans of the operating region, not |y| <= 1e6."""

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.plants import Plant
from nimc_toolbox.simulation import BOUND_SPANS, VerdictKind


class Zero:
    """A controller that never acts (the plant runs open loop)."""

    def reset(self, dt, y0):
        pass

    def step(self, r, y):
        return np.zeros(1)


def unstable(lo, hi):
    """y' = y + u in its own units: without input it leaves any range exponentially."""
    return Plant(
        lambda d, u, p: d[1] - d[0] - u[0],
        order=1,
        outputs=["y"],
        inputs=["u"],
        parameters={},
        operating_range=[(lo, hi)],
        name="unstable",
    )


@pytest.mark.parametrize("lo, hi", [(1e-3, 2e-3), (1.0, 2.0), (1e3, 2e3)])
def test_a_run_stops_far_outside_its_region_whatever_the_scale(lo, hi):
    res = simulate(unstable(lo, hi), Zero(), "square", 0.01, 30.0, "rk")
    band = res.meta["bound"]
    assert band["kind"] == "spans" and band["spans"] == BOUND_SPANS
    top = band["high"][0]
    assert top == pytest.approx(hi + BOUND_SPANS * (hi - lo))
    assert res.diverged and "spans beyond its operating region" in res.cause
    assert res.y[-1, 0] > top >= res.y[-2, 0]  # the first sample beyond, recorded
    # the same time in every scale: from rest at the range's middle, y = y0 e^t passes
    # hi + 1000 spans at t = ln((2 + 1000) / 1.5) for each of these ranges
    assert res.t_diverged == pytest.approx(np.log(1002 / 1.5), abs=0.02)
    assert res.verdict.kind is VerdictKind.DIVERGED


def test_an_explicit_bound_keeps_the_first_release_rule():
    res = simulate(unstable(1.0, 2.0), Zero(), "square", 0.01, 30.0, "rk", bound=1e6)
    assert res.meta["bound"] == {"kind": "absolute", "bound": 1e6}
    assert "|y| <= 1e+06" in res.cause and res.y[-1, 0] > 1e6
    # a run that the old default kept because it stayed below 1e6 is judged by its verdict
    short = simulate(unstable(1.0, 2.0), Zero(), "square", 0.01, 3.0, "rk")
    assert not short.diverged  # e^3 y0 is about 20 spans out: not stopped ...
    assert short.verdict.kind is VerdictKind.LEFT_REGION  # ... but not called stable
    assert short.verdict.excursion > 10
