"""compare's u_limit takes the CLI's forms; its status cells name the cause (trial 7)."""

import math

import numpy as np
import pytest

from nimc_toolbox import compare, simulate
from nimc_toolbox.cli._common import parse_u_limit
from nimc_toolbox.controllers import PID, input_limits, u_limit_from_text
from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.experiments.comparison import ComparisonRow
from nimc_toolbox.experiments.comparison._status import no_inverse_text, outside_text, u_outside
from nimc_toolbox.filters import design_filter
from nimc_toolbox.references import square

from ..own_plants import sqrt_furnace


def test_u_limit_forms_agree_with_the_cli():
    # one parser: the CLI's text, a flat pair (one input) and nested pairs give one limit
    for form in ("0:4", (0.0, 4.0), [(0.0, 4.0)], u_limit_from_text("0:4")):
        lim = input_limits(form, 1)
        assert lim.low.tolist() == [0.0] and lim.high.tolist() == [4.0]
    assert parse_u_limit("0:4") == u_limit_from_text("0:4") == [(0.0, 4.0)]
    # two inputs: a flat pair stays two magnitudes (unchanged meaning)
    assert input_limits((1.0, 2.0), 2).low.tolist() == [-1.0, -2.0]
    with pytest.raises(InvalidParameterError, match="u_limit '4:0'"):
        input_limits("4:0", 1)
    with pytest.raises(InvalidParameterError, match="--u-limit"):
        parse_u_limit("a:b")


def test_compare_takes_pairs_and_saturates_where_the_inverse_has_no_input():
    plant, F = sqrt_furnace(), design_filter(3.0, order=1)
    ref = square(550.0, 750.0, 12.0)
    kw = {"dt": 0.02, "t_final": 0.5, "controllers": ("exact",), "progress": False}
    rows = {}
    for form in ((0.0, 4.0), "0:4", [(0.0, 4.0)]):
        r = compare(plant, F, ref, u_limit=form, **kw).rows[0]
        rows[str(form)] = (r.mse, r.u_peak)
        assert not r.diverged and r.u_peak[0] <= 4.0 + 1e-9
    assert len(set(rows.values())) == 1
    with pytest.raises(InvalidParameterError, match="u_limit"):
        compare(plant, F, ref, u_limit="0:4,0:4", **kw)
    # no u_limit: where the inverse needs u = 8.88 outside input_range [0, 4] the exact
    # NIMC saturates at the range (it stopped the run as "no inverse" before 2026-12-24)
    res = compare(plant, F, ref, **kw)
    row = res.rows[0]
    assert not row.diverged and row.u_peak[0] == 4.0
    assert row.status.startswith("saturated; u pinned at its upper limit 4 on")
    assert "from t = 0.02 h" in row.status and row.status in res.table()
    # the report's filter and reference in the plant's hours, not seconds
    assert res.settings["filter"].endswith("(settles in 3 h)")
    assert "period 12 h" in res.settings["reference"]


def test_a_bounded_row_whose_input_left_input_range_says_so():
    plant, F = sqrt_furnace(), design_filter(3.0, order=1)
    # an unlimited PID: the actuator is asked beyond the plant's input_range [0, 4]
    res = simulate(plant, PID(F, kp=0.1, ki=0.1), square(550.0, 750.0, 12.0), 0.02, 6.0)
    peak = float(np.max(res.u[1:, 0]))
    assert peak > 4.0
    row = ComparisonRow.from_result("nominal", "pid", res, 1.0, plant, None, "h")
    assert row.violation_fraction > 0
    assert f"u reached {peak:.3g} outside [0, 4]" in row.status
    assert row.status.startswith(res.verdict.kind.value)


def test_status_helpers():
    cause = (
        "NotInvertibleError: p: no input ['u'] in input_range [(0.0, 4.0)] solves f = 0 at "
        "D = [[1, 2]] (sample 0): Newton from 8 start(s) found only roots outside it, "
        "e.g. u = [8.882927237539024]"
    )
    assert no_inverse_text(cause, [(0.0, 4.0)], 0.02, "h") == (
        "no inverse: u = 8.88 outside input_range [0, 4] at t = 0.02 h; give u_limit"
    )
    assert no_inverse_text("SolverError: x", [(0.0, 4.0)], 0.02, "h") is None
    v = u_outside(np.array([[1.0, 0.0], [6.35, -0.5], [-2.0, 0.2]]), np.zeros(2), np.array([4, 1]))
    assert v[0] == 6.35 and math.isnan(v[1]) is False and v[1] == -0.5
    assert outside_text((6.35, math.nan), [(0, 4), (0, 1)], ["a", "b"]) == (
        "a reached 6.35 outside [0, 4]"
    )


def test_findings_say_the_nimcs_were_not_given_noise_sd():
    plant, F = sqrt_furnace(), design_filter(3.0, order=1)
    kw = {"dt": 0.02, "t_final": 2.0, "controllers": ("exact",), "progress": False}
    kw |= {"u_limit": "0:4", "measurement_noise": 3.0, "seed": 1}
    res = compare(plant, F, square(550.0, 750.0, 12.0), **kw)
    clean, noisy = res.row("nominal", "exact"), res.row("nominal + sensor", "exact")
    note = [f for f in res.findings() if "not given noise_sd" in f]
    assert len(note) == 1
    assert f"{clean.u_tv[0]:.3g} → {noisy.u_tv[0]:.3g}" in note[0]
    assert 'noise_sd="auto"' in note[0] and "NIMC(..., noise_sd=3)" in note[0]
    told = compare(plant, F, square(550.0, 750.0, 12.0), noise_sd="auto", **kw)
    assert not [f for f in told.findings() if "not given noise_sd" in f]
