"""compare's defaults in the plant's own time scale: a motor in milliseconds near 1e3 rpm.

With the earlier absolute defaults (dt = 0.01, horizon 20, square period 10) a filter
that settles in 100 ms saw y_d move a fraction of the way to each level and every row's
settling time was inf (a user trial, 2026-12-24).
"""

import math

import pytest

from nimc_toolbox import compare
from nimc_toolbox.filters import design_filter, run_scales
from nimc_toolbox.plants import Plant


def motor() -> Plant:
    """tau w' + w = K u: speed near 1e3 rpm, time in ms, tau = 40 ms."""
    return Plant(
        lambda d, u, p: p.tau * d[1] + d[0] - p.K * u[0],
        order=1, outputs=["w"], inputs=["v"], parameters={"tau": 40.0, "K": 100.0},
        operating_range=[(900.0, 1100.0)], input_range=[(0.0, 24.0)], time_unit="ms",
    )  # fmt: skip


def test_compare_runs_a_millisecond_plant_in_its_own_time_scale():
    P, F = motor(), design_filter(100.0, order=1)
    res = compare(P, F, "square", controllers=("exact", "pid"), progress=False, workers=1)
    s = run_scales(F)
    assert (res.settings["dt"], res.settings["t_final"]) == (s.dt, s.t_final) == (0.5, 1000.0)
    assert res.settings["reference"] == "square (period 500 ms)"
    exact = next(r for r in res.rows if r.controller == "exact")
    assert math.isfinite(exact.settling_time[0])  # every step settles inside the run
    assert exact.settling_time[0] == pytest.approx(100.0, rel=0.1)
    # the PID is tuned on one period of that square wave, not on the first 10 ms
    pid = res.runs[("nominal", "pid")]
    assert pid.verdict.kind.value == "tracking"


def test_a_horizon_shorter_than_the_filter_is_said():
    P, F = motor(), design_filter(100.0, order=1)
    res = compare(P, F, "square", t_final=50.0, controllers=("exact",), progress=False, workers=1)
    ts = res.settings["settling_time"]
    assert ts == pytest.approx(100.0, rel=1e-6)
    said = [s for s in res.findings() if s.startswith("The horizon 50 ms")]
    assert said == [
        f"The horizon 50 ms is shorter than the filter's settling time {ts:.3g} ms: no step "
        "of y_d can settle in it (settling times are inf); leave t_final unset for two "
        "periods of the standard square wave."
    ]


def test_a_dt_too_coarse_for_the_filter_is_refused_before_any_run():
    """Before, each worker process failed on it and the caller got a WorkerError or an
    InvalidParameterError, whichever process failed first (the user trial); now compare,
    sweep and the CLI refuse it in ``run_defaults``, before identifying or running."""
    from nimc_toolbox.exceptions import InvalidParameterError
    from nimc_toolbox.references import run_defaults

    F = design_filter(0.1, order=1)  # |p| = 39 rad per time unit: dt <= 0.0051
    with pytest.raises(InvalidParameterError, match=r"dt = 1\.0 is too coarse for the filter"):
        run_defaults(F, 1, dt=1.0)
    assert run_defaults(F, 1, dt=0.005).dt == 0.005
    with pytest.raises(InvalidParameterError, match="too coarse"):
        compare(motor(), F, "square", dt=1.0, t_final=3.0, progress=False)
