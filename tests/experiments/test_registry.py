"""Adding a plant to the reproduction is one record."""

import casadi as ca
import pytest

from nimc_toolbox.exceptions import InvalidParameterError
from nimc_toolbox.experiments import (
    PlantSpec,
    plant_names,
    register_plant,
    reproduce,
    scenario,
    unregister_plant,
)
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import Plant


def duffing(table: str) -> Plant:
    alpha = {"4.1": 1.0, "4.2": 3.0}[table]
    return Plant(
        lambda d, u, p: (
            d[2] + p.c * d[1] + d[0] + p.alpha * d[0] ** 3 - (1 + 0.2 * ca.cos(d[0])) * u
        ),
        order=2,
        outputs=["x"],
        inputs=["F"],
        parameters={"c": 0.4, "alpha": alpha},
        name="duffing",
    )


@pytest.fixture
def toy():
    spec = register_plant(
        PlantSpec(
            "duffing",
            duffing,
            design_filter(2.0, 0.9),
            tables=("4.1", "4.2"),
            table_parameters={"4.1": {"alpha": 1.0}, "4.2": {"alpha": 3.0}},
        )
    )
    yield spec
    unregister_plant("duffing")


def test_a_registered_toy_plant_runs_in_a_quick_reproduction(toy, tmp_path):
    assert "duffing" in plant_names()
    assert scenario("4.2/duffing").parameters == {"alpha": 3.0}
    rep, paths = reproduce(
        tmp_path,
        t_final=4.0,
        progress=False,
        figures=False,
        settings=("realistic",),
        plants=("duffing",),
        controllers=("fuzzy", "adaptive", "exact"),
    )
    assert len(rep.runs) == 2 * 3
    assert {r.scenario.name for r in rep.runs} == {"4.1/duffing", "4.2/duffing"}
    for run in rep.runs:
        assert not run.result.diverged, (run.scenario.name, run.controller, run.result.cause)
        assert run.result.mse[0] < 1e-3
    md = paths["markdown"].read_text()
    assert "| duffing | alpha=3 | n/a | n/a |" in md  # no printed values for a new plant
    assert "realistic/duffing" in rep.identification


def test_registry_refuses_duplicates_and_unknown_names(toy):
    with pytest.raises(InvalidParameterError, match="registered already"):
        register_plant(toy)
    with pytest.raises(InvalidParameterError, match="unknown plant"):
        scenario("4.1/no_such_plant")
    with pytest.raises(InvalidParameterError, match="unknown table"):
        scenario("4.3/duffing")
    with pytest.raises(InvalidParameterError, match="dissertation's plants"):
        unregister_plant("pendulum")
    with pytest.raises(InvalidParameterError, match="filter must be"):
        PlantSpec("x", duffing, filter="fast")
