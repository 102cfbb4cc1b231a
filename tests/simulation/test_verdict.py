"""The verdict maths (simulation/_verdict.py) on hand-made signals, and SimResult.verdict."""

import math

import numpy as np
import pytest

from nimc_toolbox.simulation import SimResult, VerdictKind, judge
from nimc_toolbox.simulation._verdict import (
    envelope_growth,
    follow_gain,
    region_excursion,
    relative_error,
    swings,
)

T = np.linspace(0.0, 20.0, 2001)
RANGE = [(0.0, 1.0)]


def square_yd(t=T, low=0.0, high=1.0, period=10.0):
    """A first-order-filtered square wave between low and high (the shape of y_d)."""
    r = np.where((t % period) < period / 2, low, high)
    yd = np.empty_like(r)
    yd[0] = r[0]
    for k in range(1, len(t)):
        yd[k] = yd[k - 1] + 0.05 * (r[k] - yd[k - 1])
    return yd[:, None], r[:, None]


def test_region_excursion_in_spans():
    y = np.array([[0.5], [1.5], [-2.0], [np.nan], [np.inf]])
    exc = region_excursion(y, np.array([0.0]), np.array([2.0]))
    np.testing.assert_allclose(exc[:3, 0], [0.0, 0.0, 1.0])
    assert np.isnan(exc[3, 0]) and exc[4, 0] == math.inf


def test_relative_error_and_follow_gain():
    yd, _ = square_yd()
    spread = np.sqrt(np.mean((yd - yd.mean()) ** 2))
    y = yd + 0.01
    np.testing.assert_allclose(relative_error(y, yd, np.array([1.0])), 0.01 / spread)
    np.testing.assert_allclose(follow_gain(0.5 * yd + 3.0, yd), 0.5)
    assert follow_gain(np.zeros_like(yd), yd)[0] == pytest.approx(0.0)
    assert np.isnan(follow_gain(yd, np.ones_like(yd))[0])  # y_d constant: no gain


def test_envelope_growth_and_swings():
    t = np.linspace(0, 20, 2001)
    growing = np.exp(0.2 * t) * np.sin(2 * np.pi * t)
    ratio, peak, idx, before = envelope_growth(growing)
    # 8 windows of 2.5 s: the envelope rises exp(0.2 * 2.5) per window, over 6 windows
    assert ratio == pytest.approx(math.exp(0.2 * 15.0), rel=0.05)
    assert idx > 1500 and peak == pytest.approx(abs(growing[idx])) and peak > before
    decaying = np.exp(-0.2 * t) * np.sin(2 * np.pi * t)
    assert envelope_growth(decaying)[0] == pytest.approx(math.exp(-3.0), rel=0.05)
    flat = np.sin(2 * np.pi * t)
    assert envelope_growth(flat)[0] == pytest.approx(1.0, abs=1e-3)
    assert math.isnan(envelope_growth(np.ones(10))[0])  # too short
    assert envelope_growth(np.zeros(200))[:2] == (1.0, 0.0)
    assert swings(np.sin(2 * np.pi * t[:501]), 0.5) == 10  # 5 periods: 10 turns
    assert swings(3.0 + np.sin(2 * np.pi * t[:501]), 0.5) == 10  # about an offset alike
    assert swings(np.linspace(-1, 1, 100), 0.25) == 0  # a monotonic move is no reversal
    step = 1.0 - np.exp(-3 * t[:500]) * np.cos(4 * t[:500])  # a damped step response
    assert swings(step, 0.25) <= 2


def test_tracking_and_noise():
    yd, r = square_yd()
    rng = np.random.default_rng(0)
    y = yd + 0.005 * rng.standard_normal(yd.shape)
    v = judge(T, y, yd, operating_range=RANGE, r=r)
    assert v.kind is VerdictKind.TRACKING and v.bounded and v.tracking
    assert v.error < 0.02 and v.follow == pytest.approx(1.0, abs=0.02)


def test_stuck_output():
    """y frozen while y_d swings (the fuzzy inverse flat outside its domain)."""
    yd, r = square_yd()
    y = np.full_like(yd, 0.085)
    v = judge(T, y, yd, operating_range=RANGE, r=r)
    assert v.kind is VerdictKind.STUCK and v.bounded and not v.tracking
    assert "does not follow" in v.reason


def test_inaccurate_but_following():
    yd, r = square_yd()
    y = 0.8 * yd + 0.1  # follows with a gain error: rms error above 10 % of the spread
    assert judge(T, y, yd, operating_range=RANGE, r=r).kind is VerdictKind.INACCURATE


def test_saturated_beats_stuck():
    yd, r = square_yd()
    y = np.minimum(yd, 0.3)
    sat = np.zeros((len(T) - 1, 1), dtype=bool)
    sat[yd[1:, 0] > 0.3] = True
    v = judge(T, y, yd, operating_range=RANGE, r=r, saturated=sat)
    assert v.kind is VerdictKind.SATURATED and v.saturated == pytest.approx(sat.mean())
    assert f"held at a limit at {sat.mean():.0%} of the samples" in v.reason
    assert "u_limit, or where the inverse found no input the plant" in v.reason  # unset limits
    # the same shortfall without a limit acting is not saturation
    assert judge(T, y, yd, operating_range=RANGE, r=r).kind is not VerdictKind.SATURATED


def test_growing_oscillation_is_not_bounded():
    """The error grows like a slowly diverging loop but y stays inside the region."""
    yd, r = square_yd()
    e = 0.004 * np.exp(0.2 * T) * np.sin(2 * np.pi * 0.8 * T)
    v = judge(T, yd + e[:, None], yd, operating_range=RANGE, r=r)
    assert np.max(np.abs(e)) < 0.25  # never beyond the region's margin
    assert v.kind is VerdictKind.GROWING and not v.bounded
    assert v.growth > 2.0 and v.t > 15.0
    # the same decaying: a transient, not growth
    e2 = 0.1 * np.exp(-0.5 * T) * np.sin(2 * np.pi * 0.8 * T)
    assert judge(T, yd + e2[:, None], yd, operating_range=RANGE, r=r).kind is VerdictKind.TRACKING


def test_equal_step_transients_do_not_grow():
    """A loop with the same overshoot at every step of a square wave is not growing."""
    yd, r = square_yd()
    y = yd.copy()
    for k0 in np.flatnonzero(np.diff(r[:, 0]) != 0):
        n = min(300, len(T) - k0 - 1)
        tt = np.arange(n) * 0.01
        y[k0 + 1 : k0 + 1 + n, 0] += 0.05 * np.exp(-2 * tt) * np.sin(2 * np.pi * tt)
    assert judge(T, y, yd, operating_range=RANGE, r=r).kind is VerdictKind.TRACKING


def test_left_region_by_how_much_and_when():
    yd, r = square_yd()
    y = yd.copy()
    y[1200:, 0] += np.linspace(0, 3.0, len(T) - 1200)  # drifts off from t = 12
    v = judge(T, y, yd, operating_range=RANGE, r=r)
    assert v.kind is VerdictKind.LEFT_REGION and not v.bounded
    assert v.excursion == pytest.approx(np.max(y) - 1.0)  # spans of a range of span 1
    assert v.excursion > 2.9
    k = np.flatnonzero(y[:, 0] > 1.25)[0]
    assert v.t_left == pytest.approx(T[k]) and v.t == v.t_left
    assert "left its region" in v.reason
    # the time in the plant's unit where it is not seconds (seconds keep the old text)
    assert f"at t = {T[k]:.4g};" in v.reason
    in_h = judge(T, y, yd, operating_range=RANGE, r=r, time_unit="h")
    assert f"at t = {T[k]:.4g} h;" in in_h.reason


def test_overshoot_within_the_margin_stays():
    yd, r = square_yd()
    y = yd.copy()
    y[600:650, 0] = 1.2  # 0.2 spans above the range's top: inside the margin
    assert judge(T, y, yd, operating_range=RANGE, r=r).kind is not VerdictKind.LEFT_REGION


def test_nan_is_never_tracking():
    yd, r = square_yd()
    y = yd.copy()
    y[1500, 0] = np.nan
    v = judge(T, y, yd, operating_range=RANGE, r=r)
    assert v.kind is VerdictKind.DIVERGED and v.t == pytest.approx(T[1500])
    u = np.zeros_like(yd)
    u[700] = np.inf
    assert judge(T, yd, yd, operating_range=RANGE, r=r, u=u).kind is VerdictKind.DIVERGED


def test_early_end_is_diverged_with_its_cause():
    yd, r = square_yd()
    v = judge(
        T, yd, yd, operating_range=RANGE, r=r, diverged=True, t_diverged=3.0, cause="singular"
    )
    assert v.kind is VerdictKind.DIVERGED and v.t == 3.0 and "singular" in v.reason


def test_scale_free():
    """Time in hours and outputs near 1e-2 or 1e3: the same verdicts and measures."""
    yd, r = square_yd()
    rng = np.random.default_rng(1)
    cases = {
        "tracking": yd + 0.003 * rng.standard_normal(yd.shape),
        "stuck": np.full_like(yd, 0.1),
        "growing": yd + (0.004 * np.exp(0.2 * T) * np.sin(1.6 * np.pi * T))[:, None],
    }
    for kind, y in cases.items():
        base = judge(T, y, yd, operating_range=RANGE, r=r)
        for ts, ys, off in ((1 / 3600, 1e-2, 0.0), (1e-3, 1e3, 5e3)):
            v = judge(
                T * ts,
                y * ys + off,
                yd * ys + off,
                operating_range=[(off, off + ys)],
                r=r * ys + off,
            )
            assert v.kind.value == kind == base.kind.value
            assert v.error == pytest.approx(base.error, rel=1e-9)


def test_without_operating_range_the_reference_spans():
    yd, r = square_yd(low=2.0, high=6.0)
    v = judge(T, yd + 0.01, yd, r=r)
    assert v.region_source == "reference" and v.region == ((2.0, 6.0),)
    assert v.kind is VerdictKind.TRACKING
    flat = judge(T, np.full_like(yd, 5.0), np.full_like(yd, 5.0))
    assert flat.region == ((2.5, 7.5),) and flat.kind is VerdictKind.TRACKING


def _result(y, yd, r, *, meta=None, signals=None, diverged=False):
    n = len(T)
    z = np.zeros((n, 1))
    mse = np.array([np.mean((y[1:] - yd[1:]) ** 2)])
    return SimResult(
        t=T,
        r=r,
        y_d=yd,
        v=yd,
        y=y,
        u=z,
        d=y - yd,
        a=np.ones(n),
        mse=mse,
        mse_until=mse,
        diverged=diverged,
        signals=signals or {},
        meta=meta or {},
    )


def test_simresult_uses_the_recorded_operating_range_and_round_trips(tmp_path):
    yd, r = square_yd()
    y = yd * 0.5 + 3.0  # far above a range of [0, 1], but inside the reference's span x 3
    res = _result(y, yd, r, meta={"operating_range": [[0.0, 1.0]], "outputs": ["h"]})
    assert res.verdict.kind is VerdictKind.LEFT_REGION and res.verdict.channel == "h"
    assert "left_region" in res.summary() and "stable" not in res.summary()
    back = SimResult.load(res.save(tmp_path / "run"))
    assert back.verdict == res.verdict


def test_a_loaded_nan_run_is_not_stable(tmp_path):
    yd, r = square_yd()
    y = yd.copy()
    y[-5:] = np.nan
    res = _result(y, yd, r)
    back = SimResult.load(res.save(tmp_path / "nan"))
    assert back.verdict.kind is VerdictKind.DIVERGED
    assert "diverged" in back.summary() and "stable" not in back.summary()


def test_a_growing_oscillation_about_an_offset_is_growing():
    """The realistic Table 4.3 pendulum's fuzzy loop: y swings about an offset with a growing
    amplitude while y_d squares between -0.5 and 0.5 (MSE 0.22, once called bounded)."""
    yd, r = square_yd(low=-0.5, high=0.5)
    y = 0.1 * np.ones_like(yd) + (0.1 * np.exp(0.09 * T) * np.sin(2 * np.pi * T / 2.5))[:, None]
    v = judge(T, y, yd, operating_range=[(-0.5, 0.5)], r=r)
    assert np.max(np.abs(y)) < 0.5 + 0.25  # inside the region's margin all run
    assert v.kind is VerdictKind.GROWING and v.growth > 1.5
    # the same swing at a constant amplitude is bounded (and does not follow y_d)
    y2 = 0.1 + (0.3 * np.sin(2 * np.pi * T / 2.5))[:, None]
    assert judge(T, y2, yd, operating_range=[(-0.5, 0.5)], r=r).kind is VerdictKind.STUCK


# ---------------------------------------------------------------- runaway inputs
def test_an_input_that_runs_away_behind_bounded_outputs_is_not_bounded():
    """y = tanh-like output still in range while u grows exponentially (trial finding:
    a learned inverse pushing where the plant has no gain, verdict 'stuck' at u = 7e11)."""
    yd, r = square_yd()
    y = yd + 0.2 * np.sin(T)[:, None]  # bounded, not tracking
    u = (0.5 + np.exp(T / 1.2))[:, None]  # 1.5 ... 1.7e7
    v = judge(T, y, yd, operating_range=RANGE, r=r, u=u, input_scale=[2.0], inputs=["q"])
    assert v.kind is VerdictKind.LEFT_REGION and not v.bounded
    assert v.channel == "q"
    first = T[np.flatnonzero(u[:, 0] > 2e6)[0]]
    assert v.t == pytest.approx(first)
    assert "ran away" in v.reason and f"reached {u.max():.3g}" in v.reason
    # without a scale, or with inputs that stay below 1000 scales: judged on y alone
    assert judge(T, y, yd, operating_range=RANGE, r=r, u=u).kind is not VerdictKind.LEFT_REGION
    # a near-integrator: holding inputs tiny (scale 1e-4), transients of 0.5 are normal
    kick = np.where(np.abs(np.diff(yd[:, 0], prepend=yd[0, 0])) > 1e-3, 0.5, 1e-4)[:, None]
    v3 = judge(T, yd, yd, operating_range=RANGE, r=r, u=kick, input_scale=[1e-4])
    assert v3.kind is VerdictKind.TRACKING
    calm = np.clip(u, None, 1.999e6)
    v2 = judge(T, y, yd, operating_range=RANGE, r=r, u=calm, input_scale=[2.0])
    assert v2.kind is not VerdictKind.LEFT_REGION


def test_a_run_that_ends_at_its_first_sample_is_judged_without_warnings():
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        v = judge(T[:1], np.zeros((1, 1)), np.zeros((1, 1)), operating_range=RANGE,
                  diverged=True, t_diverged=0.0, cause="no finite input")  # fmt: skip
    assert v.kind is VerdictKind.DIVERGED and math.isnan(v.error)


def test_input_scale_from_the_range_or_the_equilibria():
    import casadi as ca

    from nimc_toolbox.plants import Plant
    from nimc_toolbox.simulation._input_scale import input_scale

    def plant(**kw):
        return Plant(lambda d, u, p: d[1] + 2.0 * d[0] - 0.5 * ca.tanh(u), order=1,
                     outputs=["x"], inputs=["u"], parameters={}, **kw)  # fmt: skip

    assert input_scale(plant(operating_range=[(0.0, 0.2)], input_range=[(-3.0, 3.0)])) == [6.0]
    # unbounded input: the inputs holding x = 0, 0.1, 0.2 at rest are atanh(4 x)
    got = input_scale(plant(operating_range=[(0.0, 0.2)]))
    assert got == pytest.approx([math.atanh(0.8)], rel=1e-6)
    assert input_scale(plant()) is None  # no operating range: no scale, no check


def test_an_input_that_explodes_is_diverged_with_its_time():
    """Trial finding: an adaptive loop behind a tanh grew its input to 4e155 while the
    output went two spans outside: the verdict said left_region, not diverged."""
    from nimc_toolbox.simulation._verdict import INPUT_EXPLODED

    yd, r = square_yd()
    y = yd + 0.9 * np.sin(T)[:, None]  # outside the region as well (left_region before)
    u = (0.5 + np.exp(T * 40.0 / T[-1]))[:, None]  # up to 2.4e17
    v = judge(T, y, yd, operating_range=RANGE, r=r, u=u, input_scale=[3.0], inputs=["dose"],
              time_unit="min")  # fmt: skip
    assert v.kind is VerdictKind.DIVERGED and not v.bounded
    first = T[np.flatnonzero(u[:, 0] > INPUT_EXPLODED * 3.0)[0]]
    assert v.t == pytest.approx(first)
    assert v.reason.startswith("input dose exploded") and f"{first:.4g} min" in v.reason
    assert f"reached {u.max():.3g}" in v.reason
    # the same outputs with an input that stays below the limit: left its region
    calm = np.clip(u, None, 0.99 * INPUT_EXPLODED * 3.0)
    v2 = judge(T, y, yd, operating_range=RANGE, r=r, u=calm, input_scale=[3.0])
    assert v2.kind is VerdictKind.LEFT_REGION
