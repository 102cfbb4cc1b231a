import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import PID, PIDFLC, Controller
from nimc_toolbox.controllers._pidflc import macvicar_whelan
from nimc_toolbox.design import baseline
from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.experiments import plant_spec, shipped_tunings, tune_seed_baseline
from nimc_toolbox.filters import design_filter
from nimc_toolbox.fuzzy import LinguisticVariable, MamdaniSystem
from nimc_toolbox.plants import seed_plant

F = design_filter(1.5, 0.9, rule="dissertation")
PLANTS = ["inverted_pendulum", "pendulum", "van_der_pol", "cylindrical_robot"]


def linear_flc():
    """Product inference, centre average, complementary triangles, linear table: (x1 + x2)/2."""
    e = LinguisticVariable.uniform("e", (-1, 1), 7)
    de = LinguisticVariable.uniform("de", (-1, 1), 7)
    u = LinguisticVariable.uniform("u", (-1, 1), 13, labels=[f"T{k}" for k in range(13)])
    lab = e.labels
    rules = [
        f"IF e is {lab[i]} and de is {lab[j]} THEN u is T{i + j}"
        for i in range(7)
        for j in range(7)
    ]
    return MamdaniSystem(
        [e, de],
        u,
        rules,
        implication="product",
        and_method="product",
        aggregation="algebraic_sum",
        defuzzifier="centre_average",
    )


def test_pd_flc_with_a_linear_table_is_a_pd_controller():
    ke, kd, ku, dt = 2.0, 0.1, 3.0, 0.01
    flc = PIDFLC(F, kind="pd", ke=ke, kd=kd, ku=ku, derivative_on="error", system=linear_flc())
    flc.reset(dt, np.zeros(1))
    k = np.arange(300)
    r = 0.2 * np.sin(0.03 * k)
    y = 0.15 * np.sin(0.03 * k - 0.3)
    from nimc_toolbox.filters import DiscreteFilter

    v_ref = DiscreteFilter(F, dt)
    v_ref.reset(np.zeros(1))
    e_prev = None
    for rk, yk in zip(r, y, strict=True):
        u = flc.step([rk], [yk])[0]
        e = v_ref.step([rk])[0, 0] - yk
        de = 0.0 if e_prev is None else (e - e_prev) / dt
        e_prev = e
        assert abs(ke * e) <= 1 and abs(kd * de) <= 1  # inside the universes
        assert u == pytest.approx(ku * (ke * e + kd * de) / 2, abs=1e-12)


def test_baselines_implement_the_controller_protocol_and_print_rules():
    assert isinstance(PID(F, 1.0), Controller)
    flc = PIDFLC(F)
    assert isinstance(flc, Controller)
    assert flc.rules_text()[0] == "IF e is NB and de is NB THEN u is NB"
    assert flc.rules_text()[24] == "IF e is ZE and de is ZE THEN u is ZE"
    assert len(macvicar_whelan().rules) == 49


@pytest.mark.parametrize("name", PLANTS)
def test_shipped_tuned_baselines_keep_each_nominal_plant_bounded(name):
    shipped = shipped_tunings()[name]
    for kind in ("pid", "pidflc"):
        res = simulate(
            seed_plant(name),
            baseline(kind, seed_plant(name), shipped[kind]["gains"], plant_spec(name).filter),
            "square",
            0.01,
            20.0,
            "rk",
        )
        assert not res.diverged, (kind, res.cause)
        assert np.all(np.isfinite(res.mse))
        np.testing.assert_allclose(res.mse, shipped[kind]["mse"], rtol=1e-6)


def test_saturation_with_anti_windup_recovers_without_windup_overshoot():
    plant = seed_plant("pendulum")
    fast = design_filter(0.4, 1.0)  # a brisk reference that makes the PID saturate
    gains = (3.0, 20.0, 0.3)
    step = lambda t: 0.5  # noqa: E731
    rest = np.zeros(2)  # from rest at 0: a step to 0.5
    free = simulate(plant, PID(fast, *gains), step, 0.01, 30.0, "rk", x0=rest)
    limit = 0.5 * (np.abs(free.u).max() + abs(free.u[-1, 0]))  # between the peak and the hold
    aw = simulate(plant, PID(fast, *gains, u_limit=limit), step, 0.01, 30.0, "rk", x0=rest)
    naive = simulate(
        plant, PID(fast, *gains, u_limit=limit, anti_windup=False), step, 0.01, 30.0, "rk", x0=rest
    )
    assert np.abs(aw.u).max() <= limit + 1e-12
    assert (np.abs(aw.u) >= limit - 1e-12).sum() > 20  # it did saturate ...
    over_aw, over_naive = aw.y.max() - 0.5, naive.y.max() - 0.5
    assert over_aw < 0.5 * over_naive  # ... and the windup overshoot shows only without the guard
    assert over_aw < free.y.max() - 0.5 + 0.01  # no worse than the unsaturated loop
    assert abs(aw.y[-1, 0] - 0.5) < 0.02  # back at the reference (the loop is lightly damped)


def test_bad_baseline_settings_raise():
    with pytest.raises(InvalidParameterError, match="kind must be"):
        PIDFLC(F, kind="p")
    with pytest.raises(InvalidParameterError, match="u_limit must be > 0"):
        PID(F, 1.0, u_limit=0.0)
    with pytest.raises(InvalidParameterError, match="derivative_on"):
        PIDFLC(F, derivative_on="both")


@pytest.mark.slow
def test_rerunning_the_tuner_reproduces_the_shipped_mse():
    shipped = shipped_tunings()["pendulum"]["pidflc"]
    again = tune_seed_baseline("pidflc", "pendulum")
    assert again.mse[0] == pytest.approx(shipped["mse"][0], rel=0.05)
