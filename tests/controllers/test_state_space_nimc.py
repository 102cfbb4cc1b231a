"""The NIMC and the NMPC on a plant with an internal state (the van de Vusse reactor)."""

import warnings

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import (
    NIMC,
    NMPC,
    Adaptation,
    ExactInverse,
    FuzzyInverse,
    StateFuzzyInverse,
    StateInverse,
)
from nimc_toolbox.design import identify_state
from nimc_toolbox.exceptions import (
    InvalidParameterError,
    NonMinimumPhaseError,
    NonMinimumPhaseWarning,
    RLSWindupWarning,
)
from nimc_toolbox.filters import design_filter
from nimc_toolbox.fuzzy import FBFRegressor
from nimc_toolbox.plants import as_state_space, pendulum, van_de_vusse
from nimc_toolbox.references import square
from nimc_toolbox.simulation import internal_states, plot_internal_states

TS = 0.02  # h: the filter's settling time in the reactor's own time unit


@pytest.fixture(scope="module")
def reactor():
    return van_de_vusse("high")


def test_exact_nimc_on_the_model_state_tracks_the_filter(reactor):
    inverse = ExactInverse(reactor)
    assert isinstance(inverse, StateInverse) and inverse.order == 1
    controller = NIMC(design_filter(TS, order=1), inverse, structure="classic", model=reactor)
    res = simulate(reactor, controller, square(0.85, 1.15, 0.1), dt=TS / 50, t_final=0.2)
    ((lo, hi),) = reactor.operating_range
    assert not res.diverged
    assert res.mse[0] / (hi - lo) ** 2 < 1e-5
    assert res.y.max() > 1.1  # it did follow the square wave up
    y_m = np.asarray(res.signals["y_m"])[-1]  # the run's record (a compiled run too)
    np.testing.assert_allclose(y_m, res.y[-1], atol=1e-3)  # the model runs beside the plant


def test_a_state_inverse_needs_the_classic_structure(reactor):
    with pytest.raises(InvalidParameterError, match="structure='classic'"):
        NIMC(design_filter(TS, order=1), ExactInverse(reactor))
    with pytest.raises(InvalidParameterError, match="needs its state"):
        ExactInverse(reactor)(np.zeros((1, 2)))


def test_the_exact_nimc_refuses_the_non_minimum_phase_branch():
    with pytest.raises(NonMinimumPhaseError, match="IMC's factorisation"):
        ExactInverse(van_de_vusse("low"))


def test_an_input_output_plant_as_state_space_gives_the_same_run():
    io = pendulum()
    F = design_filter(1.5, 0.9, rule="dissertation")
    a = simulate(io, NIMC(F, ExactInverse(io)), "square", dt=0.01, t_final=3.0)
    b = simulate(as_state_space(io), NIMC(F, ExactInverse(io)), "square", dt=0.01, t_final=3.0)
    np.testing.assert_allclose(b.y, a.y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.u, a.u, rtol=0, atol=1e-9)


@pytest.mark.slow
def test_nmpc_plans_on_the_state_model(reactor):
    res = simulate(
        reactor,
        NMPC(design_filter(TS, order=1), reactor),
        square(0.85, 1.15, 0.1),
        dt=TS / 50,
        t_final=0.2,
    )
    ((lo, hi),) = reactor.operating_range
    assert not res.diverged and res.mse[0] / (hi - lo) ** 2 < 1e-4


class ConstantInverse:  # stands for a learned inverse: an InverseModel on (y, y')
    n_outputs, order = 1, 1

    def __call__(self, D):
        return np.array([20.0])


def test_a_learned_inverse_on_a_non_minimum_phase_model_is_flagged():
    low = van_de_vusse("low")
    with pytest.warns(NonMinimumPhaseWarning, match=r"non-minimum-phase at 11 operating points"):
        NIMC(design_filter(TS, order=1), ConstantInverse(), structure="classic", model=low)
    learned = StateFuzzyInverse(FuzzyInverse([FBFRegressor()], 1, 2), low)  # u = C(x, w)
    with pytest.warns(NonMinimumPhaseWarning, match=r"expect its input to grow"):
        NIMC(design_filter(TS, order=1), learned, structure="classic", model=low)


def test_identified_state_inverse_approximates_the_exact_one(reactor):
    F = design_filter(TS, order=1)
    ident = identify_state(reactor, F, dt=TS / 50, n_samples=400, sigma=3.0)
    assert ident.features.shape == (400, 1, 3)  # (c_A, c_B, w) per interval
    assert ident.relative_rms[0] < 0.05
    exact = reactor.inverse()
    inv = ident.inverse
    data, fit = [], []
    for D, u in zip(ident.features[::10], ident.inputs[::10], strict=True):
        x, w = D[0, :2], D[:, 2]
        data.append(abs(exact(x, w)[0] - u[0]) / abs(u[0]))  # mean over a hold: O(dt)
        fit.append(abs(inv.at_state(x, w)[0] - u[0]) / abs(u[0]))
    assert np.median(data) < 0.01 and np.median(fit) < 0.02
    # on-line learning: a pair whose input this inverse computed takes one RLS step
    u = inv.at_state(x, w)
    inv.update(np.array([[1.0, w[0] + 1.0]]), u)
    inv.update(np.array([[1.0, w[0]]]), u + 1.0)  # not an input it computed: no step
    assert inv.updates == 1


@pytest.mark.slow
def test_fuzzy_and_adaptive_nimc_on_the_model_state(reactor):
    F = design_filter(TS, order=1)
    ident = identify_state(reactor, F, dt=TS / 50, n_samples=1000, sigma=3.0)
    ref = square(0.85, 1.15, 0.1)
    ((lo, hi),) = reactor.operating_range
    fuzzy = NIMC(F, ident.inverse, structure="classic", model=reactor)
    res = simulate(reactor, fuzzy, ref, dt=TS / 50, t_final=0.2)
    assert not res.diverged and res.mse[0] / (hi - lo) ** 2 < 1e-4
    drifted = reactor.with_parameters(k1=55.0, k2=90.0)
    adaptive = NIMC(F, ident.inverse, structure="classic", model=reactor, adaptation=Adaptation())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RLSWindupWarning)
        res_a = simulate(drifted, adaptive, ref, dt=TS / 50, t_final=0.2)
    assert not res_a.diverged
    assert adaptive.adapted_inverse.updates > 100  # it learned from the drifted plant
    assert ident.inverse.updates == 0  # the identified inverse itself is untouched


def test_internal_states_are_replayed_and_the_model_state_recorded(reactor):
    drifted = reactor.with_parameters(k1=55.0, k2=90.0)
    F = design_filter(TS, order=1)
    c = NIMC(F, ExactInverse(reactor), structure="classic", model=reactor)
    res = simulate(drifted, c, square(0.85, 1.15, 0.1), dt=TS / 20, t_final=0.06)
    X = internal_states(drifted, res)
    np.testing.assert_allclose(X[:, 1], res.y[:, 0], atol=1e-12)  # c_B is the output
    xm = np.asarray(res.signals["x_model"])
    assert xm.shape == (res.u.shape[0] - 1, 2)
    np.testing.assert_allclose(xm[0], reactor.rest_state(res.y[0]))
    assert np.abs(X[:-1, 0] - xm[:, 0]).max() > 1e-3  # the drifted plant's c_A differs
    fig = plot_internal_states(drifted, res)
    assert len(fig.axes) == 2 and fig.axes[0].get_ylabel() == "c_A"


def test_the_compiled_step_on_the_model_state_is_the_python_one(reactor):
    F = design_filter(TS, order=1)
    ref = square(0.85, 1.15, 0.1)
    runs = [
        simulate(
            reactor,
            NIMC(F, ExactInverse(reactor), structure="classic", model=reactor),
            ref,
            dt=TS / 20,
            t_final=0.1,
            integrator="rk",
            engine=engine,
        )
        for engine in ("numpy", "casadi")
    ]
    assert [r.meta["engine"] for r in runs] == ["python", "casadi"]
    np.testing.assert_allclose(runs[1].y, runs[0].y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(runs[1].u, runs[0].u, rtol=1e-12)
    np.testing.assert_allclose(runs[1].signals["x_model"], runs[0].signals["x_model"], atol=1e-12)
    c = NIMC(F, ExactInverse(reactor), structure="classic", model=reactor)
    sys = c.to_iosys(TS / 20, y0=[1.0])
    assert (sys.ninputs, sys.noutputs) == (2, 1)  # r and y in, the dilution rate out
    labels = sys.state_labels  # named after the plant's channels and the model's states
    assert labels[0] == "filter[0]" and len(set(labels)) == sys.nstates
    assert {"v_prev.y[0]", "u_prev.u[0]", "y_model.y[0]", "x_model[0]"} <= set(labels)


def test_noise_sd_on_the_classic_structure_adds_no_estimator_and_smooths(reactor):
    """The classic structure's features are the internal model's (noise-free): noise_sd
    adds no estimator there (before, NIMC refused its own default, 'estimator is used by
    the robust formulation of the modified structure'), and the command smoother keeps
    the input's rate from flipping with the noise."""
    ((lo, hi),) = reactor.operating_range
    sd = 0.01 * (hi - lo)
    runs = {}
    for knob in (None, sd):
        c = NIMC(
            design_filter(TS, order=1),
            ExactInverse(reactor),
            structure="classic",
            model=reactor,
            noise_sd=knob,
        )
        assert c.estimator is None
        runs[knob] = simulate(
            reactor,
            c,
            square(0.85, 1.15, 0.1),
            dt=TS / 50,
            t_final=0.2,
            measurement_noise=sd,
            seed=1,
        )
    assert c.smooth_command and c.feedback == "measured"
    assert not runs[sd].diverged
    chatter = {k: r.metrics()[reactor.outputs[0]]["chatter"] for k, r in runs.items()}
    assert chatter[sd] < 0.3 < chatter[None]


def test_a_state_inverse_reports_where_the_model_state_left_its_region(reactor):
    """The trial's drifted actuator took the model's state 25 % past the learned range
    and domain_events() said nothing; now the state's name, peak and times are on record."""
    F = design_filter(TS, order=1)
    inv = identify_state(reactor, F, dt=TS / 50, n_samples=400, sigma=3.0).inverse
    (low, high) = np.asarray(inv.fuzzy.models[0].input_range_)[1]  # the second state's range
    n = 12
    t = np.arange(n) * 0.001
    x = np.tile(np.asarray(inv.fuzzy.models[0].input_range_).mean(axis=1)[:2], (n, 1))
    x[4:7, 1] = high + 0.5 * (high - low) * np.array([0.5, 1.0, 0.5])  # out, peak at 5
    w = np.asarray(inv.fuzzy.models[0].input_range_)[2].mean()
    D = np.zeros((n, 1, 2))
    D[:, 0, -1] = w
    (event,) = inv.domain_events(D, t, x)
    name = reactor.state_names[1]
    assert (event.feature, event.t_start, event.t_end) == (f"x: {name}", t[4], t[6])
    assert event.peak == pytest.approx(x[5, 1]) and event.high == pytest.approx(high)
    assert inv.domain_events(D, t) == []  # no state recorded: nothing to judge
    loop = NIMC(F, inv, structure="classic", model=reactor)
    assert loop.domain_events({"features": D, "x_model": x}, t) == [event]
