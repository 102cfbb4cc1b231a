"""``identify_from_data(n_mf="auto")``: the fewest terms within the order's tolerance."""

from __future__ import annotations

import re

import pytest

from nimc_toolbox.design import IdentificationData, identify_from_data
from nimc_toolbox.design._from_data import _n_mf_tries
from nimc_toolbox.design._order import CV_TOLERANCE, fewest_within
from nimc_toolbox.experiments import build_controller, scenario
from nimc_toolbox.filters import design_filter
from nimc_toolbox.simulation import simulate


@pytest.mark.parametrize(
    ("errors", "expected"),
    [
        ([0.0276, 0.0264, 0.0361], 0),  # 4.5 % above the best: the simplest wins
        ([0.0300, 0.0264, 0.0361], 1),  # 13.6 % above: not within 10 %
        ([0.05, 0.04, 0.0361], 2),  # 0.04 is 10.8 % above 0.0361
        ([0.1, 0.2, 0.05], 2),
        ([0.0, 0.0, 0.0], 0),
        ([0.3], 0),
    ],
)
def test_fewest_within_by_hand(errors, expected):
    assert fewest_within(errors) == expected


def test_fewest_within_takes_the_given_tolerance():
    assert fewest_within([0.0300, 0.0264], tolerance=0.2) == 0
    assert fewest_within([0.0300, 0.0264], tolerance=0.1) == 1


def _pendulum_pid_log() -> IdentificationData:
    """The Table 4.1 run of the shipped PID, sensor noise 0.1 % of the span, seed 1."""
    sc = scenario("4.1/inverted_pendulum")
    pid = build_controller("pid", sc, "realistic")
    lo, hi = sc.plant.operating_range[0]
    res = simulate(
        sc.plant,
        pid,
        sc.reference,
        sc.dt,
        sc.t_final,
        "cvodes",
        measurement_noise=0.001 * (hi - lo),
        seed=1,
    )
    return IdentificationData.from_simresult(res, source="Table 4.1 PID run")


def test_auto_takes_fewest_terms_within_tolerance_not_the_minimum():
    # On this log, with the data's own domain and no ridge (the fit before reach and
    # ridge became defaults), 4 terms hold out a hair better than 3
    # (benchmarks/pendulum_from_log.py --noise 0.001 --seed 1): the minimum's inverse
    # made the adaptive NIMC fall over on Table 4.2, the parsimonious one tracked.
    res = identify_from_data(
        _pendulum_pid_log(),
        design_filter(1.0, 0.9, order=4),
        order=2,
        closed_loop=True,
        reach=None,
        ridge=None,
    )
    note = next(n for n in res.notes if n.startswith("terms per feature by the held-out"))
    errors = [float(v) for v in re.findall(r"\d: ([0-9.e+-]+)", note)]
    tried = _n_mf_tries("auto", res.features.shape[1] * res.features.shape[2], res.n_train)
    assert len(errors) == len(tried)
    chosen = res.inverse.models[0].n_mf
    simplest = next(
        k for k, e in zip(tried, errors, strict=True) if e <= (1 + CV_TOLERANCE) * min(errors)
    )
    assert chosen == simplest
    # the case the rule is for: the minimum is not the simplest acceptable one
    assert tried[errors.index(min(errors))] != chosen
