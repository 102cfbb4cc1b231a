"""The public symbols of a plant, and that the plants package uses only public names."""

import ast
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from nimc_toolbox.plants import cylindrical_robot, inverted_pendulum, seed_plant

PLANTS_DIR = Path(__file__).resolve().parents[2] / "nimc_toolbox" / "plants"


def test_symbols_have_the_documented_shapes():
    robot = cylindrical_robot()
    q, n = 2, 2
    d = robot.derivative_symbols
    assert isinstance(d, list) and len(d) == n + 1
    assert all(isinstance(s, ca.SX) and s.shape == (q, 1) and s.is_symbolic() for s in d)
    assert robot.input_symbol.shape == (q, 1) and robot.input_symbol.is_symbolic()
    assert robot.parameter_symbol.shape == (2, 1)
    assert robot.residual_expression.shape == (q, 1)
    np.testing.assert_array_equal(robot.parameter_vector, [0.2, 2.0])  # I_theta, m2
    np.testing.assert_array_equal(robot.parameter_vector, robot.p)


def test_a_function_built_from_the_symbols_is_the_residual():
    """eq 4.11 by hand: tau1 = (I + m2 r^2) th'' + 2 m2 r r' th', tau2 = m2 (r'' - r th'^2)."""
    robot = cylindrical_robot(I_theta=0.5, m2=4.0)
    f = ca.Function(
        "f",
        [*robot.derivative_symbols, robot.input_symbol, robot.parameter_symbol],
        [robot.residual_expression],
    )
    th, r, dth, dr, ddth, ddr = 0.3, 0.9, -0.4, 0.2, 1.1, -0.6
    tau1 = (0.5 + 4.0 * r**2) * ddth + 2 * 4.0 * r * dr * dth
    tau2 = 4.0 * (ddr - r * dth**2)
    out = f([th, r], [dth, dr], [ddth, ddr], [tau1, tau2], robot.parameter_vector)
    np.testing.assert_allclose(np.asarray(out).ravel(), 0.0, atol=1e-14)


def test_the_symbols_and_the_parameter_vector_are_read_only():
    ip = inverted_pendulum()
    for name in (
        "derivative_symbols",
        "input_symbol",
        "parameter_symbol",
        "residual_expression",
        "parameter_vector",
    ):
        with pytest.raises(AttributeError):
            setattr(ip, name, None)
    ip.derivative_symbols.clear()  # a fresh list: the plant keeps its own
    assert len(ip.derivative_symbols) == 3
    ip.parameter_vector[0] = 99.0  # a fresh array
    assert ip.values["m"] == 0.1
    changed = ip.with_parameters(m=0.5)
    assert changed.parameter_vector[0] == 0.5 and ip.parameter_vector[0] == 0.1


def _private_reads(path):
    """``obj._name`` reads in a module where obj is not ``self`` (or ``other``, a copy of it)."""
    tree = ast.parse(path.read_text())
    bad = []
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Attribute)
            and node.attr.startswith("_")
            and not node.attr.startswith("__")
        ):
            base = node.value
            while isinstance(base, ast.Attribute):  # self._rest.solver is self's own
                base = base.value
            owner = base.id if isinstance(base, ast.Name) else type(base).__name__
            if owner not in ("self", "other"):
                bad.append(f"{path.name}:{node.lineno}: {owner}.{node.attr}")
    return bad


@pytest.mark.parametrize("module", sorted(p.name for p in PLANTS_DIR.glob("*.py")))
def test_no_plants_module_reads_another_objects_private_names(module):
    assert _private_reads(PLANTS_DIR / module) == []


def test_the_private_name_scan_finds_a_private_read(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text("def f(plant):\n    return plant._p.numel()\n")
    assert _private_reads(probe) == ["probe.py:2: plant._p"]


@pytest.mark.parametrize("integrator", ["rk", "backward_difference", "symplectic", "cvodes"])
def test_steppers_use_the_current_parameter_values(integrator):
    # pendulum at rest at theta = 0.2 with the torque of a heavier mass stays put
    plant = seed_plant("pendulum").with_parameters(m=1.0)
    st = plant_stepper(plant, integrator)
    u = 1.0 * 9.8 * 0.2  # m g theta
    for _ in range(20):
        y = st.step([u])
    np.testing.assert_allclose(y, [0.2], atol=1e-9)


def plant_stepper(plant, integrator):
    from nimc_toolbox.plants import make_stepper

    st = make_stepper(plant, 0.01, integrator)
    st.reset([0.2, 0.0])
    return st
