import numpy as np
import pytest

from nimc_toolbox.controllers import Adaptation, StabilityMonitor
from nimc_toolbox.exceptions import InvalidParameterError


def feed(monitor, ds, es):
    return [
        monitor.observe(k + 1, (k + 1) * 0.01, np.atleast_1d(d), np.atleast_1d(e))
        for k, (d, e) in enumerate(zip(ds, es, strict=True))
    ]


def test_pseudo_gain_is_eq_3_35_with_a_floor_on_maxe():
    mon = StabilityMonitor(Adaptation(maxe_floor=0.05))
    feed(mon, [0.001, 0.002, 0.0015], [0.01, 0.02, 0.03])
    assert mon.maxd == 0.002 and mon.maxe == 0.03
    assert mon.pcf == pytest.approx(0.002 / 0.05)  # maxe below the floor
    feed(mon, [0.002], [0.5])
    assert mon.pcf == pytest.approx(0.002 / 0.5)
    mon2 = StabilityMonitor(Adaptation())
    feed(mon2, [[0.01, -0.3]], [[0.5, 0.2]])  # MIMO: one scalar, max over channels
    assert mon2.pcf == pytest.approx(0.3 / 0.5)


def test_stability_criterion_reduces_a_holds_it_then_restores_it():
    s = Adaptation(K=1.1, hold_steps=5, error_threshold=10.0)
    mon = StabilityMonitor(s)
    adapt = feed(mon, [0.6], [0.5])  # pcf = 1.2: a pcf K = 1.32 >= 1
    assert mon.a == pytest.approx(1 / (1.2 * 1.1))  # eq 3.34
    assert adapt == [True]
    assert [e.kind for e in mon.events] == ["stability"]
    a_held = [feed(mon, [0.0], [0.5]) and mon.a for _ in range(5)]
    assert a_held[:4] == [pytest.approx(1 / 1.32)] * 4 and a_held[4] == 1.0
    kinds = [e.kind for e in mon.events]
    assert kinds == ["stability", "episode_end"]
    assert mon.maxd == s.maxd0  # reset once per episode


def test_large_error_criterion_adapts_while_d_is_large():
    mon = StabilityMonitor(Adaptation(error_threshold=0.01))
    adapt = feed(mon, [0.001, 0.02, 0.03, 0.001], [1.0] * 4)
    assert adapt == [False, True, True, False]
    assert [e.kind for e in mon.events] == ["large_error", "episode_end"]


def test_reset_modes():
    lit = StabilityMonitor(Adaptation(reset="update", error_threshold=0.0))
    feed(lit, [0.2], [1.0])
    lit.updated()
    assert lit.maxd == lit.settings.maxd0  # the seed's literal reset blinds the monitor
    epi = StabilityMonitor(Adaptation(error_threshold=0.0))
    feed(epi, [0.2], [1.0])
    epi.updated()
    assert epi.maxd == 0.2


def test_learning_and_a_reduction_can_be_switched_off():
    mon = StabilityMonitor(Adaptation(learn=False, error_threshold=0.0))
    assert feed(mon, [0.6], [0.5]) == [False]
    assert mon.a < 1
    mon = StabilityMonitor(Adaptation(reduce_a=False, error_threshold=10.0))
    feed(mon, [0.6], [0.5])
    assert mon.a == 1.0 and mon.events == []


def test_without_the_floor_equal_initial_maxima_fail_eq_3_33_at_the_first_sample():
    """The printed eq 3.35 with maxd0 = maxe0: pcf = 1 before anything moved."""
    mon = StabilityMonitor(Adaptation(maxe_floor=None, error_threshold=None))
    feed(mon, [0.0], [0.0])
    assert mon.pcf == 1.0 and [e.kind for e in mon.events] == ["stability"]
    assert mon.a == pytest.approx(1 / 1.05)
    small = StabilityMonitor(Adaptation(maxe_floor=None, maxd0=1e-9, error_threshold=None))
    feed(small, [0.0, 0.001], [0.0, 0.5])  # pcf(0) = 1e-3 is "small", as the seed asks
    assert small.events == [] and small.pcf == pytest.approx(0.001 / 0.5)


def test_the_large_error_criterion_can_be_switched_off():
    mon = StabilityMonitor(Adaptation(error_threshold=None, K=5.0, hold_steps=3))
    adapt = feed(mon, [0.05, 0.06, 0.3, 0.0, 0.0, 0.0], [0.5] * 6)
    # pcf = 0.1, 0.12 (K pcf < 1), then 0.6: eq 3.33 fails and only its hold adapts
    assert adapt == [False, False, True, True, True, False]
    assert [e.kind for e in mon.events] == ["stability", "episode_end"]
    assert mon.events[0].a == pytest.approx(1 / (5.0 * 0.6))


def test_recheck_lowers_a_again_while_pcf_grows_during_the_hold():
    held = StabilityMonitor(Adaptation(K=1.1, hold_steps=5, error_threshold=None))
    re = StabilityMonitor(Adaptation(K=1.1, hold_steps=5, error_threshold=None, recheck=True))
    for mon in (held, re):
        feed(mon, [0.6, 0.6, 0.9], [0.5, 0.5, 0.5])
    assert held.a == pytest.approx(1 / (1.2 * 1.1))  # the seed: a stays for the hold
    assert re.a == pytest.approx(1 / (1.8 * 1.1))  # a follows pcf = 1.8 down
    assert [e.kind for e in re.events] == ["stability", "stability"]  # not at pcf = 1.2 again
    assert re.hold_left == 5  # the hold restarted


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"K": 0.9}, "K must be >= 1"),
        ({"hold_steps": 0}, "hold_steps"),
        ({"forgetting": 1.5}, "forgetting"),
        ({"reset": "never"}, "reset must be"),
        ({"covariance": -1.0}, "covariance must be > 0"),
        ({"maxe_floor": 0.0}, "maxe_floor must be > 0"),
        ({"error_threshold": -1.0}, "error_threshold must be >= 0 or None"),
        ({"recheck": 1}, "recheck must be True or False"),
    ],
)
def test_bad_settings_raise(kw, match):
    with pytest.raises(InvalidParameterError, match=match):
        Adaptation(**kw)
