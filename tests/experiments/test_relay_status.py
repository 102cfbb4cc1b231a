"""An input driven from limit to limit is called a relay, though its chatter reads 0."""

import itertools

import numpy as np

from nimc_toolbox import simulate
from nimc_toolbox.design import baseline
from nimc_toolbox.experiments.comparison._row import ComparisonRow
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant
from nimc_toolbox.references import square
from nimc_toolbox.simulation import direction_reversals


def _reversals_by_hand(u, threshold):
    """Walk the signal; count each change of direction between moves larger than threshold."""
    last, n = 0, 0
    for a, b in itertools.pairwise(u):
        step = b - a
        if abs(step) <= threshold:
            continue
        sign = 1 if step > 0 else -1
        n += last == -sign
        last = sign
    return n


def test_direction_reversals_skip_the_holds():
    u = np.array([0, 5, 5, 5, 0, 0, 5, 5, 0, 0, 0, 5, 5.0])  # a relay: holds between moves
    assert direction_reversals(u) == 4 == _reversals_by_hand(u, 5e-3)  # + - + - +
    rng = np.random.default_rng(3)
    w = rng.normal(size=500).round(1)  # repeated values: zero moves between some samples
    assert direction_reversals(w) == _reversals_by_hand(w, 1e-3 * np.abs(w).max())


def test_a_high_gain_pid_through_a_pump_is_a_relay_in_the_status():
    plant = Plant(
        lambda d, u, p: 5.0 * d[1] + d[0] - 0.2 * u, order=1, outputs=["c"], inputs=["q"],
        parameters={}, operating_range=[(0.2, 0.8)], input_range=[(0.0, 5.0)], time_unit="min",
    )  # fmt: skip
    F = design_filter(5.0, order=1)
    pid = baseline("pid", plant, {"kp": [2e3], "ki": [0.0], "kd": [0.0]}, F, u_limit=[(0.0, 5.0)])
    res = simulate(plant, pid, square(0.3, 0.7, 30.0), 0.2, 60.0, "rk")
    row = ComparisonRow.from_result("nominal", "pid", res, 0.0, plant, [(0.0, 5.0)], "min")
    n = _reversals_by_hand(res.u[1:, 0], 5e-3)
    assert n >= 10 and row.saturated[0] >= 0.5
    assert f"relay: q at a limit {row.saturated[0]:.1%} of the samples, {n} reversals" in (
        row.status
    )
    assert "in 60 min" in row.status
