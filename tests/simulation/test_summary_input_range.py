"""SimResult.summary says when the applied input left the plant's input_range."""

import casadi as ca
import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant
from nimc_toolbox.references import square

TANK = Plant(
    lambda d, u, p: d[1] + p.k * ca.sqrt(ca.fmax(d[0], 0.0)) - 0.8 * u,
    order=1, outputs=["h"], inputs=["q"], parameters={"k": 0.5},
    operating_range=[(0.8, 1.6)], input_range=[(0.0, np.inf)], name="tank",
)  # fmt: skip


def test_summary_names_an_input_outside_the_plants_range_and_what_to_do():
    F = design_filter(0.5, order=1)  # the level must fall faster than the tank drains
    run = simulate(TANK, NIMC(F, ExactInverse(TANK)), square(0.8, 1.6, 10.0), 0.01, 8.0)
    share = float(np.mean(run.u[1:, 0] < -1e-9))
    assert share > 0  # the exact inverse commands q < 0 on the way down
    text = run.summary()
    assert f"q left the plant's input_range [0, inf] at {share:.1%} of the samples" in text
    assert f"by up to {-run.u[1:, 0].min():.3g}" in text and "u_limit" in text
    limited = NIMC(F, ExactInverse(TANK), u_limit=[(0.0, 10.0)])
    calm = simulate(TANK, limited, square(0.8, 1.6, 10.0), 0.01, 8.0)
    assert calm.outside_input_range() is None and "input_range" not in calm.summary()


def test_range_excess_by_hand():
    from nimc_toolbox.simulation import range_excess

    u = np.array([[0.5, -2.0], [1.5, np.nan], [1.0 + 1e-12, -np.inf]])
    excess, beyond = range_excess(u, np.array([0.0, -1.0]), np.array([1.0, 1.0]))
    np.testing.assert_allclose(excess, [[0.0, 1.0], [0.5, 0.0], [1e-12, np.inf]], atol=1e-15)
    assert beyond.tolist() == [[False, True], [True, False], [False, True]]


def test_input_scale_is_recomputed_for_other_parameter_values():
    from nimc_toolbox.simulation._input_scale import input_scale

    wide = Plant(
        lambda d, u, p: d[1] + p.k * ca.sqrt(ca.fmax(d[0], 0.0)) - 0.8 * u,
        order=1, outputs=["h"], inputs=["q"], parameters={"k": 0.5},
        operating_range=[(0.8, 1.6)], name="tank",
    )  # fmt: skip
    first = input_scale(wide)
    assert first == pytest.approx([0.5 * np.sqrt(1.6) / 0.8])  # the largest holding inflow
    assert input_scale(wide) == first  # the same plant object: from the cache
    assert input_scale(wide.with_parameters(k=1.0)) == pytest.approx([np.sqrt(1.6) / 0.8])


def test_summary_says_an_input_chatters():
    """A run's one line says when u rings sample to sample (a user trial: chatter 0.42 and
    the summary said only "tracking")."""
    import dataclasses

    from nimc_toolbox.simulation import CHATTERING, effort_metrics

    F = design_filter(2.0, order=1)
    run = simulate(TANK, NIMC(F, ExactInverse(TANK)), square(0.9, 1.5, 10.0), 0.01, 4.0)
    assert "chatters" not in run.summary()
    u = run.u.copy()
    u[1:, 0] += 0.05 * (-1.0) ** np.arange(u.shape[0] - 1)  # a ripple at every sample
    rung = dataclasses.replace(run, u=u)
    chatter = effort_metrics(u[1:, 0])["chatter"]
    assert chatter > CHATTERING
    assert f"the input q chatters: its rate reverses at {chatter:.0%} of the samples" in (
        rung.summary()
    )
