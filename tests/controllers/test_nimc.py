"""Chapter 3's properties of the NIMC structure, measured with the exact CasADi inverse."""

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse, InverseModel
from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.filters import DiscreteFilter, design_filter, filter_report
from nimc_toolbox.plants import seed_plant

F = design_filter(1.5, 0.9, rule="dissertation")  # eq 4.3
F_ROBOT = design_filter(4 / (0.9 * 4.5), 0.9, rule="dissertation")  # §4.4
PLANTS = ["inverted_pendulum", "pendulum", "van_der_pol", "cylindrical_robot"]


def seed_filter(name):
    return F_ROBOT if name == "cylindrical_robot" else F


def constant(level):
    return lambda t: level


def test_exact_inverse_is_an_inverse_model():
    assert isinstance(ExactInverse(seed_plant("pendulum")), InverseModel)


@pytest.mark.parametrize("name", PLANTS)
def test_property_1_perfect_model_means_no_feedback_signal(name):
    plant = seed_plant(name)
    for formulation, integrator in (("dissertation", "backward_difference"), ("robust", "rk")):
        c = NIMC(
            seed_filter(name),
            ExactInverse(plant),
            formulation=formulation,
            structure="classic",
            model=plant,
            model_integrator=integrator,
        )
        res = simulate(plant, c, "square", 0.01, 12.0, integrator)
        assert not res.diverged
        assert np.abs(res.d).max() < 1e-12, (formulation, np.abs(res.d).max())


@pytest.mark.parametrize("name", PLANTS)
def test_property_2_perfect_control_under_the_seed_discretisation(name):
    plant = seed_plant(name)
    c = NIMC(seed_filter(name), ExactInverse(plant), formulation="dissertation")
    res = simulate(plant, c, "square", 0.01, 20.0, "backward_difference")
    np.testing.assert_allclose(res.y, res.v, atol=1e-10)
    np.testing.assert_allclose(res.y, res.y_d, atol=1e-10)


@pytest.mark.parametrize(
    ("formulation", "integrator"), [("dissertation", "backward_difference"), ("robust", "cvodes")]
)
@pytest.mark.parametrize("name", ["pendulum", "van_der_pol", "cylindrical_robot"])
def test_property_3_no_steady_state_error_under_mismatch(name, formulation, integrator):
    true_plant = seed_plant(name, "4.2")  # the controller stays designed for Table 4.1
    c = NIMC(seed_filter(name), ExactInverse(seed_plant(name, "4.1")), formulation=formulation)
    level = [0.3] if name != "cylindrical_robot" else [0.3, 1.2]
    x0 = np.zeros(true_plant.n_states)
    if name == "cylindrical_robot":
        x0[1] = 1.0
    res = simulate(true_plant, c, constant(level), 0.01, 25.0, integrator, x0=x0)
    assert not res.diverged
    assert np.abs(res.d).max() > 1e-4  # the mismatch is real: d = y - v is not zero
    np.testing.assert_allclose(res.y[-1], level, atol=1e-6)


@pytest.mark.parametrize(
    ("formulation", "integrator"), [("robust", "rk"), ("dissertation", "backward_difference")]
)
def test_eq_3_15_output_disturbance_in_the_classic_structure(formulation, integrator):
    plant = seed_plant("pendulum")
    a, d0, r = 0.5, 0.1, 0.3
    c = NIMC(
        F,
        ExactInverse(plant),
        a=a,
        formulation=formulation,
        structure="classic",
        model=plant,
        model_integrator=integrator,
    )
    res = simulate(
        plant,
        c,
        constant(r),
        0.01,
        20.0,
        integrator,
        x0=np.zeros(2),  # from rest at 0: a step to r
        output_disturbance=lambda t: d0 if t >= 5.0 else 0.0,
    )
    assert res.y[-1, 0] == pytest.approx(r + (1 - a) * d0, abs=1e-6)
    assert res.d[-1, 0] == pytest.approx(d0, abs=1e-6)


def test_modified_structure_rejects_an_output_disturbance_in_its_inner_loop():
    """Not eq 3.15: its controller sees the measured y, so the disturbance is fought inside."""
    plant = seed_plant("pendulum")
    c = NIMC(F, ExactInverse(plant), a=0.5)
    res = simulate(
        plant,
        c,
        constant(0.3),
        0.01,
        20.0,
        "cvodes",
        x0=np.zeros(2),
        output_disturbance=lambda t: 0.1 if t >= 5.0 else 0.0,
    )
    assert abs(res.y[-1, 0] - 0.3) < 0.01  # eq 3.15 would say 0.35


@pytest.mark.parametrize("name", PLANTS)
def test_closed_loop_meets_the_filter_spec(name):
    plant = seed_plant(name)
    f = seed_filter(name)
    spec = filter_report(f)
    res = simulate(plant, NIMC(f, ExactInverse(plant)), "step", 0.005, 5.0)
    for ch, m in res.metrics().items():
        assert m["settling_time"] == pytest.approx(spec.settling_time, rel=0.02), ch
        assert m["overshoot"] == pytest.approx(spec.overshoot, abs=0.1), ch


@pytest.mark.parametrize("name", PLANTS)
def test_exact_inverse_under_cvodes_tracks_y_d(name):
    plant = seed_plant(name)
    res = simulate(plant, NIMC(seed_filter(name), ExactInverse(plant)), "square", 0.01, 20.0)
    assert not res.diverged
    assert res.mse.shape == (plant.n_outputs,)
    assert np.all(res.mse < 1e-4), res.mse


def test_seed_formulation_under_zoh_diverges_and_the_run_says_when():
    plant = seed_plant("pendulum")
    res = simulate(
        plant, NIMC(F, ExactInverse(plant), formulation="dissertation"), "square", 0.01, 20.0
    )
    assert res.diverged
    assert 0.5 < res.t_diverged < 5.0
    assert "bound" in res.cause
    assert np.all(np.isinf(res.mse)) and np.all(np.isfinite(res.mse_until))
    assert len(res.t) == round(res.t_diverged / 0.01) + 1


def test_classic_structure_with_an_imperfect_inverse_keeps_an_offset():
    plant = seed_plant("pendulum")
    imperfect = ExactInverse(plant, scale=0.8)  # C is not the inverse of M = P
    rest = np.zeros(2)  # from rest at 0: a step to 0.3
    classic = simulate(
        plant,
        NIMC(F, imperfect, structure="classic", model=plant),
        constant(0.3),
        0.01,
        20.0,
        "rk",
        x0=rest,
    )
    modified = simulate(plant, NIMC(F, imperfect), constant(0.3), 0.01, 20.0, "rk", x0=rest)
    assert abs(classic.y[-1, 0] - 0.3) > 1e-3
    assert modified.y[-1, 0] == pytest.approx(0.3, abs=1e-6)


def test_a_singular_inverse_ends_the_run_with_the_cause():
    """A plant whose actuator loses all authority beyond y = 1 (df/du = max(0, 1 - y))."""
    import casadi as ca

    from nimc_toolbox.plants import Plant

    plant = Plant(
        lambda d, u, p: d[2] + d[1] + d[0] - ca.fmax(0.0, 1.0 - d[0]) * u,
        order=2,
        outputs=["y"],
        inputs=["u"],
        parameters={},
    )
    res = simulate(
        plant, NIMC(F, ExactInverse(plant)), constant(1.5), 0.01, 10.0, "rk", x0=np.zeros(2)
    )
    assert res.diverged and "NotInvertibleError" in res.cause
    # it stops at the first sample whose inverse is asked for y beyond 1, keeping the rest
    assert 0.5 < res.t_diverged < 5.0
    assert len(res.t) == round(res.t_diverged / 0.01)
    assert res.y[-1, 0] < 1.0 and "[[1.00" in res.cause


def test_discrete_filter_argument_and_mimo_filters():
    plant = seed_plant("cylindrical_robot")
    both = DiscreteFilter([F_ROBOT, F], 0.01)
    res = simulate(plant, NIMC(both, ExactInverse(plant)), "square", 0.01, 5.0, "rk")
    assert not res.diverged and np.all(res.mse < 1e-4)
    with pytest.raises(InvalidParameterError, match=r"built for dt = 0\.01"):
        simulate(plant, NIMC(both, ExactInverse(plant)), "square", 0.02, 1.0, "rk")


def test_bad_settings_raise():
    plant = seed_plant("pendulum")
    inv = ExactInverse(plant)
    with pytest.raises(InvalidParameterError, match=r"a must lie in \[0, 1\]"):
        NIMC(F, inv, a=1.5)
    with pytest.raises(InvalidParameterError, match="formulation must be one of"):
        NIMC(F, inv, formulation="fast")
    with pytest.raises(InvalidParameterError, match="needs model"):
        NIMC(F, inv, structure="classic")
    with pytest.raises(InvalidParameterError, match="only used by structure='classic'"):
        NIMC(F, inv, model=plant)
    with pytest.raises(InvalidParameterError, match="must implement InverseModel"):
        NIMC(F, lambda D: D[:, 0])
    with pytest.raises(InvalidParameterError, match="filter order 1 differs"):
        simulate(plant, NIMC(design_filter(1.0, order=1), inv), "step", 0.01, 1.0)
    with pytest.raises(InvalidParameterError, match="2 channels for 1 plant outputs"):
        NIMC([F, F], inv).reset(0.01, np.zeros(1))


def test_inner_bandwidth_rule_gives_a_smooth_input_on_a_third_order_plant():
    """The first release's λΔt = 0.3 made the input ring after every step at order 3."""
    import casadi as ca

    from nimc_toolbox.controllers import inner_bandwidth_rule
    from nimc_toolbox.plants import Plant

    plant = Plant(
        lambda d, u, p: d[3] + 2 * d[2] + 2 * d[1] + ca.sin(d[0]) - (1 + 0.5 * ca.cos(d[0])) * u,
        order=3,
        outputs=["y"],
        inputs=["u"],
        parameters={},
    )
    F3 = design_filter(3.0, 0.9, order=3)
    default = NIMC(F3, ExactInverse(plant))
    smooth = simulate(plant, default, "square", 0.01, 20.0)
    assert default.inner_bandwidth_used == pytest.approx(0.3 * (2 / 3) ** 2)
    assert smooth.metrics()["y"]["chatter"] <= 0.1
    assert smooth.mse[0] < 1e-6
    old = simulate(plant, NIMC(F3, ExactInverse(plant), inner_bandwidth=0.3), "square", 0.01, 20.0)
    assert old.metrics()["y"]["chatter"] > 0.3  # measured 0.44
    assert inner_bandwidth_rule(2, 0.01, 3.13) == pytest.approx(0.3)  # the cap, orders 1-2
    assert inner_bandwidth_rule(2, 0.001, 3.13) == pytest.approx(10 * 3.13 * 0.001)
    assert inner_bandwidth_rule(4, 0.01, 7.8) == pytest.approx(0.075)


def test_loss_of_authority_ends_the_run_instead_of_commanding_huge_inputs():
    """x'' + x - x u = 0 at x = 0: u cannot act; the first release commanded 80001."""
    from nimc_toolbox.plants import Plant

    plant = Plant(
        lambda d, u, p: d[2] + d[0] - d[0] * u, order=2, outputs=["x"], inputs=["u"], parameters={}
    )
    inv = ExactInverse(plant)
    assert inv.threshold == pytest.approx(1e-3 * 0.5)  # authority |x|, largest 0.5 at the edge
    res = simulate(plant, NIMC(F, inv), "square", 0.01, 5.0, "cvodes")  # the Python path
    assert res.diverged and res.t_diverged == pytest.approx(0.01)
    assert "loss-of-authority threshold" in res.cause and "NotInvertibleError" in res.cause
    assert np.all(np.isfinite(res.u)) and np.abs(res.u).max() == 0.0
    compiled = simulate(plant, NIMC(F, inv), "square", 0.01, 5.0)  # the default compiles
    assert compiled.meta["engine"] == "casadi"
    assert compiled.diverged and compiled.t_diverged == pytest.approx(0.01)
    assert "authority below its threshold" in compiled.cause
    assert "NotInvertibleError" in compiled.cause
    blind = simulate(
        plant, NIMC(F, ExactInverse(plant, authority_threshold=0.0)), "square", 0.01, 1.0
    )
    assert not blind.diverged and np.abs(blind.u).max() > 1e4  # what the floor alone allows


def test_a_filter_of_another_order_than_the_plant_is_refused_at_construction():
    with pytest.raises(
        InvalidParameterError, match="filter order 3 differs from the plant order 2"
    ):
        NIMC(design_filter(3.0, 0.9, order=3), ExactInverse(seed_plant("pendulum")))
    with pytest.raises(InvalidParameterError, match="2 channels for 1 plant outputs"):
        NIMC([F, F], ExactInverse(seed_plant("pendulum")))
