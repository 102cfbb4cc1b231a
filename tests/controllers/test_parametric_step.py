"""The NIMC step with its numbers as inputs (issue 32): one function per structure.

A run with another filter of the same order, other gains, other limits or another
plant parameter in the inverse reuses the composed step (and the loop, chunk and JIT
library below it) with its own numbers, and gives to the bit what a step composed anew
with those numbers as constants gives; another structure builds its own.
"""

from __future__ import annotations

import numpy as np
import pytest

import nimc_toolbox.controllers._nimc_symbolic as symbolic
from nimc_toolbox import simulate
from nimc_toolbox.controllers import NIMC, ExactInverse, FuzzyInverse
from nimc_toolbox.filters import design_filter
from nimc_toolbox.fuzzy import FBFRegressor
from nimc_toolbox.plants import seed_plant
from nimc_toolbox.references import square

from ..own_plants import readme_tank


def _step(controller, y0):
    controller.reset(0.01, np.asarray(y0, dtype=float))
    return controller.casadi_step()


def _run(plant, make, reference, t_final, monkeypatch=None):
    """A compiled run; with ``monkeypatch`` the step composed with its numbers as constants."""
    symbolic._STEPS.clear()  # no step of an earlier run by value
    if monkeypatch is None:
        return simulate(plant, make(), reference, 0.01, t_final, "rk", engine="casadi")
    with monkeypatch.context() as m:
        m.setattr(symbolic, "parametric_blocks", lambda b: None)
        return simulate(plant, make(), reference, 0.01, t_final, "rk", engine="casadi")


def _same(a, b):
    for name in ("y", "u", "v", "d"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


TANK_VARIANTS = [
    ({"ts": 2.0}, {}),
    ({"ts": 2.7}, {}),  # another filter of the same order
    ({"ts": 2.0}, {"a": 0.5}),  # another feedback gain
    ({"ts": 2.0}, {"inner_bandwidth": 0.2}),  # another inner gain
    ({"ts": 2.0, "k": 0.7}, {}),  # another parameter in the inverse's model
    ({"ts": 2.0}, {"u_limit": [(0.0, 1.4)], "du_limit": 0.4}),
    ({"ts": 2.0}, {"u_limit": [(0.0, 1.1)], "du_limit": 0.6}),
    ({"ts": 2.0}, {"u_limit": [(0.0, 1.2)]}),  # no rate limit: another structure
    ({"ts": 2.0}, {"u_limit": [(0.0, 1.3)]}),
]


def _tank_make(spec, kw):
    def make():
        F = design_filter(spec["ts"], order=1)
        return NIMC(F, ExactInverse(readme_tank(k=spec.get("k", 0.5))), **kw)

    return make


def test_new_numbers_reuse_the_step_and_give_a_fresh_builds_numbers(monkeypatch):
    drifted = readme_tank(k=0.9)
    ref = square(0.8, 1.6, 10.0)
    functions = {}
    for spec, kw in TANK_VARIANTS:
        make = _tank_make(spec, kw)
        step = _step(make(), [0.8])
        assert step.parametric is not None
        kind = ("u_limit" in kw, "du_limit" in kw)
        functions.setdefault(kind, set()).add(id(step.parametric.function))
        reused = _run(drifted, make, ref, 6.0)
        fresh = _run(drifted, make, ref, 6.0, monkeypatch)
        assert reused.meta["engine"] == fresh.meta["engine"] == "casadi"
        _same(reused, fresh)
    # one function per kind of limits (their bounds and rates are numbers)
    assert [len(v) for v in functions.values()] == [1, 1, 1]
    assert len(set().union(*functions.values())) == 3


def test_the_constant_form_is_built_only_when_asked_and_agrees():
    c = _tank_make({"ts": 2.4}, {"u_limit": [(0.0, 1.3)]})()
    step = _step(c, [1.0])
    par = step.parametric
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = step.x0 + 0.1 * rng.normal(size=step.x0.size)
        r, y = rng.uniform(0.8, 1.6, 1), rng.uniform(0.8, 1.6, 1)
        want = step.function(x, r, y)
        got = par.function(x, r, y, par.numbers)
        for w, g in zip(want, got, strict=True):
            np.testing.assert_array_equal(np.asarray(g), np.asarray(w))
    with pytest.raises(ValueError, match="read-only"):
        par.numbers[0] = 1.0


@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"u_limit": 30.0},
        {"formulation": "dissertation"},
        {"anti_windup": False, "u_limit": 30.0},
        {"smooth_command": True},
    ],
    ids=["plain", "limits", "dissertation", "no-anti-windup", "smoother"],
)
def test_pendulum_runs_equal_a_fresh_build(kw, monkeypatch):
    plant = seed_plant("inverted_pendulum")
    inverse = ExactInverse(plant)
    steps = []
    for ts in (1.5, 2.0):

        def make(ts=ts):
            return NIMC(design_filter(ts, 0.9), inverse, **kw)

        steps.append(_step(make(), [0.0]))
        _same(_run(plant, make, "square", 4.0), _run(plant, make, "square", 4.0, monkeypatch))
    assert steps[0].parametric.function is steps[1].parametric.function
    assert not np.array_equal(steps[0].parametric.numbers, steps[1].parametric.numbers)


def test_classic_structure_takes_the_models_parameters_as_numbers(monkeypatch):
    plant = seed_plant("inverted_pendulum")
    steps = []
    for m in (0.1, 0.12):
        model = plant.with_parameters(m=m)

        def make(model=model):
            return NIMC(
                design_filter(1.5, 0.9), ExactInverse(model), structure="classic", model=model
            )

        steps.append(_step(make(), [0.0]))
        _same(_run(plant, make, "square", 3.0), _run(plant, make, "square", 3.0, monkeypatch))
    assert steps[0].parametric.function is steps[1].parametric.function


def _fuzzy(plant, scale: float) -> FuzzyInverse:
    """A small FBF inverse fitted to the exact one on random features (scaled by ``scale``)."""
    rng = np.random.default_rng(0)
    box = [(-0.3, 0.3), (-1.0, 1.0), (-5.0, 5.0)]
    D = rng.uniform(*np.transpose(box), size=(400, 3))
    exact = ExactInverse(plant)
    u = np.array([exact(d[None, :])[0] for d in D]) * scale
    return FuzzyInverse([FBFRegressor(input_range=box).fit(D, u)], 1, 2)


def test_fuzzy_runs_reuse_one_step_across_filters_and_rule_weights(monkeypatch):
    plant = seed_plant("inverted_pendulum")
    steps = []
    for ts, scale in ((1.5, 1.0), (1.8, 1.02)):
        inverse = _fuzzy(plant, scale)

        def make(ts=ts, inverse=inverse):
            return NIMC(design_filter(ts, 0.9), inverse)

        steps.append(_step(make(), [0.0]))
        _same(_run(plant, make, "square", 3.0), _run(plant, make, "square", 3.0, monkeypatch))
    assert steps[0].parametric.function is steps[1].parametric.function


def test_another_structure_builds_its_own_step():
    plant = seed_plant("inverted_pendulum")
    inverse = ExactInverse(plant)
    base = _step(NIMC(design_filter(1.5, 0.9), inverse), [0.0]).parametric.function
    # (the dissertation's formulation is another feature matrix of the same shape:
    # numbers, not structure)
    others = [
        NIMC(design_filter(1.5, 0.9), inverse, smooth_command=True),
        NIMC(design_filter(1.5, 0.9), inverse, u_limit=30.0),  # limits switched on
        NIMC(design_filter(1.5, 0.9), inverse, du_limit=5.0),  # a rate limit only
        NIMC(design_filter(1.5, 0.9), inverse, anti_windup=False, u_limit=30.0),
    ]
    seen = {id(base)}
    for c in others:
        f = _step(c, [0.0]).parametric.function
        assert id(f) not in seen
        seen.add(id(f))
