"""The partial RK4-vs-CVODES check: a run that leaves a stored region at few steps.

Only those steps get a CVODES step (``PARTIAL_SAMPLES`` at most); the run passes on the
larger of the stored and the new differences, and its own box is stored with it. A run
that leaves the region at many steps is checked in full, as before.
"""

from __future__ import annotations

import numpy as np
import pytest

from nimc_toolbox.plants import checked_step_error, clear_check_cache, make_stepper
from nimc_toolbox.plants._rk_check import CHECK_SAMPLES, errors_at, run_states, state_scales
from nimc_toolbox.plants._rk_check_cache import PARTIAL_SAMPLES

from ..own_plants import square_input, stiff_plant


@pytest.fixture(autouse=True)
def _fresh_cache():
    clear_check_cache()
    yield
    clear_check_cache()


SPIKES = np.array([99, 299])  # the last sample of a plateau: out for a step or two


def test_a_run_outside_at_few_steps_is_checked_only_there():
    stepper = make_stepper(stiff_plant(), 0.01, "rk")
    U = square_input()
    first = checked_step_error(stepper, U, np.zeros(1))
    assert first.samples == CHECK_SAMPLES and not first.reused
    V = U.copy()
    V[SPIKES] *= 1.3  # two samples beyond the stored box
    second = checked_step_error(stepper, V, np.zeros(1))
    assert not second.reused and second.samples == PARTIAL_SAMPLES
    # the larger of the stored differences and those measured at the steps outside
    S1, S2 = run_states(stepper, U, np.zeros(1)), run_states(stepper, V, np.zeros(1))
    s_lo, s_hi = S1.min(axis=0), S1.max(axis=0)
    out = np.any((S2 < s_lo) | (S2 > s_hi), axis=1)
    moves1 = np.max(np.abs(np.diff(S1, axis=0)), axis=0)
    ks = np.flatnonzero(
        out[:-1]
        | out[1:]
        | (np.abs(V[:, 0]) > 0.5)
        | np.any(np.abs(np.diff(S2, axis=0)) > moves1, axis=1)
    )
    assert 0 < ks.size <= PARTIAL_SAMPLES  # all of them measured
    stored = errors_at(stepper, U, S1, _full_ks(S1), CHECK_SAMPLES)
    new = errors_at(stepper, V, S2, ks, PARTIAL_SAMPLES)
    want = float(np.max(np.maximum(stored, new) / state_scales(S2)))
    assert second.error == pytest.approx(want, rel=1e-12)
    # its own box is stored: a run inside it reuses the check
    assert checked_step_error(stepper, 0.95 * V, np.zeros(1)).reused


def test_a_run_outside_at_many_steps_is_checked_in_full():
    stepper = make_stepper(stiff_plant(), 0.01, "rk")
    checked_step_error(stepper, square_input(), np.zeros(1))
    wider = checked_step_error(stepper, square_input(level=0.6), np.zeros(1))
    assert not wider.reused and wider.samples == CHECK_SAMPLES


def _full_ks(S: np.ndarray) -> np.ndarray:
    """The steps the full check measures (as ``step_errors`` picks them)."""
    N = S.shape[0] - 1
    half = CHECK_SAMPLES // 2
    spread = np.linspace(0, N - 1, min(N, half)).round().astype(int)
    move = np.abs(np.diff(S, axis=0))
    fastest = np.argsort(np.max(move / state_scales(S), axis=1))[-half:]
    return np.unique(np.concatenate([spread, fastest]))


def test_a_run_whose_state_alone_leaves_the_box_is_checked_there():
    # the same inputs from a start below the stored box: out for its first steps only
    stepper = make_stepper(stiff_plant(), 0.01, "rk")
    U = square_input()
    checked_step_error(stepper, U, np.zeros(1))
    low = run_states(stepper, U, np.zeros(1)).min()
    start = checked_step_error(stepper, U, np.array([1.1 * low]))
    assert not start.reused and start.samples == PARTIAL_SAMPLES


def test_the_stored_region_keeps_the_larger_differences():
    from nimc_toolbox.plants import _rk_check_cache as cache

    stepper = make_stepper(stiff_plant(), 0.01, "rk")
    U = square_input()
    checked_step_error(stepper, U, np.zeros(1))
    V = U.copy()
    V[SPIKES] *= 1.3
    checked_step_error(stepper, V, np.zeros(1))
    (regions,) = [r for _, r in cache._REGIONS.values()]
    assert len(regions) == 2
    assert np.all(regions[1].abs_error >= regions[0].abs_error)


def test_a_small_excursion_passes_on_the_stored_differences_not_on_its_own():
    # one input sample just beyond the box, mid-plateau: its own difference is far below
    # the stored one (measured at the square's edges), which therefore decides
    stepper = make_stepper(stiff_plant(), 0.01, "rk")
    U = square_input()
    checked_step_error(stepper, U, np.zeros(1))
    V = 0.9 * U
    V[50] = 0.55
    check = checked_step_error(stepper, V, np.zeros(1))
    assert check.samples == PARTIAL_SAMPLES
    S1, S2 = run_states(stepper, U, np.zeros(1)), run_states(stepper, V, np.zeros(1))
    stored = errors_at(stepper, U, S1, _full_ks(S1), CHECK_SAMPLES)
    own = errors_at(stepper, V, S2, np.array([50]), PARTIAL_SAMPLES)
    assert np.all(own < 0.1 * stored)
    assert check.error == pytest.approx(float(np.max(stored / state_scales(S2))), rel=1e-12)
