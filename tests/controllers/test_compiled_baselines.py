"""PID and PID-FLC as CasADi steps: the compiled loop against the Python loop.

The reference is the Python engine on the same plant, integrator and reference; the
two engines may differ only by round-off (numpy's dot products and pairwise sums are
summed in another order than the straight-line CasADi code).
"""

import numpy as np
import pytest

from nimc_toolbox import simulate
from nimc_toolbox.controllers import PID, PIDFLC, macvicar_whelan
from nimc_toolbox.design import baseline
from nimc_toolbox.exceptions import NotCompilableError
from nimc_toolbox.experiments import plant_spec
from nimc_toolbox.fuzzy import LinguisticVariable, MamdaniSystem, Triangular
from nimc_toolbox.plants import seed_plant

PLANT = seed_plant("inverted_pendulum")
SPEC = plant_spec("inverted_pendulum")
F = SPEC.filter
DT, T_FINAL = 0.01, 20.0
U_LIMIT = 2.5
"""Active on the inverted pendulum's square reference (PID 4 %, PID-FLC 8 % of samples
saturated) while the loop stays upright."""


def both(controller, **kw):
    args = (PLANT, controller, "square", DT, T_FINAL, "rk")
    return simulate(*args, engine="numpy", **kw), simulate(*args, engine="casadi", **kw)


def assert_same(a, b, tol=1e-9):
    assert b.meta["engine"] == "casadi" and a.meta["engine"] == "python"
    assert a.diverged == b.diverged and a.t.shape == b.t.shape
    np.testing.assert_allclose(b.u, a.u, rtol=0, atol=tol)
    np.testing.assert_allclose(b.y, a.y, rtol=0, atol=tol)
    assert set(a.signals) == set(b.signals)
    for key, value in a.signals.items():
        other = b.signals[key]
        assert other.shape == value.shape and other.dtype == value.dtype, key
        if value.dtype == bool:
            np.testing.assert_array_equal(other, value, err_msg=key)
        else:
            np.testing.assert_allclose(other, value, rtol=0, atol=tol, err_msg=key)


@pytest.mark.parametrize("u_limit", [None, U_LIMIT])
@pytest.mark.parametrize("kind", ["pid", "pidflc"])
def test_tuned_baselines_run_the_same_on_both_engines(kind, u_limit):
    a, b = both(baseline(kind, PLANT, SPEC.tuned[kind], F, u_limit=u_limit))
    assert_same(a, b)
    assert not a.diverged and a.mse[0] < 1e-4
    saturated = a.signals["saturated"].mean()
    assert (saturated > 0.02) if u_limit else (saturated == 0.0)


TUNED = baseline("pidflc", PLANT, SPEC.tuned["pidflc"], F)
GAINS = {"ke": TUNED.ke, "kd": TUNED.kd, "ku": TUNED.ku, "ki": TUNED.ki}
"""The tuned PID-FLC's gains with the plant's input sign (``baseline`` applies it)."""


@pytest.mark.parametrize(
    "controller",
    [
        PID(F, -14.0, -2310.0, -14.2, u_limit=3.2, du_limit=300.0, anti_windup=False),
        PID(F, -14.0, -2310.0, -14.2, u_limit=[(-2.6, 4.0)], tf=0.02),
        PIDFLC(F, kind="pid", derivative_on="error", du_limit=300.0, **GAINS),
        PIDFLC(F, kind="pd", u_limit=U_LIMIT, **GAINS),
        PIDFLC(
            F,
            system=macvicar_whelan(implication="product", defuzzifier="centre_average"),
            **GAINS,
        ),
        PIDFLC(F, system=macvicar_whelan(defuzzifier="maximum", resolution=401), **GAINS),
    ],
    ids=[
        "pid-rate-no-antiwindup",
        "pid-asymmetric",
        "flc-error-rate",
        "flc-pd",
        "flc-ca",
        "flc-max",
    ],
)
def test_variants_run_the_same_on_both_engines(controller):
    a, b = both(controller)
    assert_same(a, b)


def step_both(c, steps=40, start=10):
    """Python steps, then the symbolic step from the state they left, on made-up y."""
    c.reset(DT, np.array([0.05]))
    k = np.arange(steps)
    r = np.where(k < steps // 2, 0.15, -0.1)
    y = 0.05 + 0.02 * np.sin(0.7 * k) + 0.002 * k
    for i in range(start):
        c.step(r[i : i + 1], y[i : i + 1])
    step = c.casadi_step()
    x, out = step.x0, []
    for i in range(start, steps):
        u = c.step(r[i : i + 1], y[i : i + 1])
        x, u_sym, sig, fault = step.function(x, r[i], y[i])
        assert float(fault) == 0
        sig = step.unpack(np.asarray(sig).T)
        out.append((u[0], float(u_sym), c.signals(), sig))
    return out


@pytest.mark.parametrize("derivative_on", ["error", "measurement"])
@pytest.mark.parametrize("kind", ["pd", "pi", "pid"])
def test_pidflc_casadi_step_continues_from_the_state_the_last_step_left(kind, derivative_on):
    c = PIDFLC(F, kind=kind, derivative_on=derivative_on, u_limit=1.0, du_limit=40.0, **GAINS)
    rows = step_both(c)
    for u, u_sym, py, sym in rows:
        assert u_sym == pytest.approx(u, abs=1e-12)
        for key in ("v", "e", "u_unsat"):
            assert sym[key][0] == pytest.approx(py[key], abs=1e-12)
        assert sym["saturated"][0] == py["saturated"]
    assert any(py["saturated"][0] for *_, py, _ in rows)  # the limits acted


@pytest.mark.parametrize("anti_windup", [True, False])
def test_pid_casadi_step_continues_from_the_state_the_last_step_left(anti_windup):
    c = PID(F, -14.0, -2310.0, -14.2, u_limit=1.0, du_limit=40.0, anti_windup=anti_windup)
    rows = step_both(c)
    for u, u_sym, py, sym in rows:
        assert u_sym == pytest.approx(u, abs=1e-12)
        assert sym["u_unsat"][0] == pytest.approx(py["u_unsat"], abs=1e-12)
    assert any(py["saturated"][0] for *_, py, _ in rows)


def test_before_reset_there_is_no_step():
    with pytest.raises(NotCompilableError, match="reset"):
        PID(F, 1.0).casadi_step()
    with pytest.raises(NotCompilableError, match="reset"):
        PIDFLC(F).casadi_step()


class Hat:
    """A user's membership function: a callable with a peak, no symbolic form."""

    peak = 0.0

    def __call__(self, x):
        return np.clip(1.0 - np.abs(np.asarray(x, dtype=float)), 0.0, 1.0)


def custom_flc():
    e = LinguisticVariable(
        "e", (-1.0, 1.0), {"N": Triangular(-2, -1, 0), "Z": Hat(), "P": Triangular(0, 1, 2)}
    )
    de = LinguisticVariable.uniform("de", (-1.0, 1.0), 3)
    u = LinguisticVariable.uniform("u", (-1.0, 1.0), 3)
    rules = [f"IF e is {t} and de is ZE THEN u is {t}" for t in ("N", "Z", "P")]
    rules[1] = "IF e is Z and de is ZE THEN u is ZE"
    rules += ["IF de is N THEN u is P", "IF de is P THEN u is N"]
    system = MamdaniSystem([e, de], u, rules)
    return PIDFLC(F, ke=2.0, kd=0.02, ku=-40.0, system=system)


def test_a_user_membership_function_is_not_compilable_and_auto_falls_back():
    c = custom_flc()
    c.reset(DT, np.zeros(1))
    with pytest.raises(NotCompilableError, match="Hat has no symbolic form"):
        c.casadi_step()
    with pytest.raises(NotCompilableError, match="Hat"):
        simulate(PLANT, c, "square", DT, 2.0, "rk", engine="casadi")
    auto = simulate(PLANT, c, "square", DT, 2.0, "rk", engine="auto")
    python = simulate(PLANT, c, "square", DT, 2.0, "rk", engine="numpy")
    assert auto.meta["engine"] == "python"
    np.testing.assert_array_equal(auto.u, python.u)


def test_no_rule_firing_ends_the_compiled_run_where_python_raises():
    """Rules for e >= 0 only: both runs stop at the first sample with Ke e <= -1 (1.13 s)."""
    e = LinguisticVariable.uniform("e", (-1.0, 1.0), 3, labels=["N", "Z", "P"])
    de = LinguisticVariable.uniform("de", (-1.0, 1.0), 3)
    u = LinguisticVariable.uniform("u", (-1.0, 1.0), 3)
    system = MamdaniSystem([e, de], u, ["IF e is Z THEN u is ZE", "IF e is P THEN u is P"])
    c = PIDFLC(plant_spec("pendulum").filter, ke=10.0, kd=0.0, ku=1.0, ki=5.0, system=system)
    args = (seed_plant("pendulum"), c, "square", DT, T_FINAL, "rk")
    a = simulate(*args, engine="numpy")
    b = simulate(*args, engine="casadi")
    assert a.diverged and b.diverged
    assert a.t_diverged == b.t_diverged == pytest.approx(1.13)
    assert a.cause.startswith("NumericalError: no rule fires")
    assert b.cause.startswith("NumericalError: no rule of the PID-FLC fires at e = [-0.1068")
    np.testing.assert_allclose(b.u, a.u, rtol=0, atol=1e-12)
