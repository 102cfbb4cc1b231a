"""Every python-control export names its states (no anonymous x[i])."""

import re

import pytest

from nimc_toolbox.controllers import NIMC, PID, PIDFLC, ExactInverse
from nimc_toolbox.filters import design_filter
from nimc_toolbox.plants import make_stepper, seed_plant

ROBOT = seed_plant("cylindrical_robot")
PEND = seed_plant("pendulum")
F2 = [design_filter(1.5, 0.9), design_filter(1.5, 0.9)]


def _check(system, *must):
    labels = system.state_labels
    assert len(labels) == system.nstates == len(set(labels))
    assert not [s for s in labels if re.fullmatch(r"x\[\d+\]", s)], labels
    for name in must:
        assert name in labels, (name, labels)
    return labels


@pytest.mark.parametrize(
    ("controller", "must"),
    [
        (NIMC(F2, ExactInverse(ROBOT)), ("theta[k-1]", "v_prev.r", "u_prev.tau2")),
        (NIMC(F2, ExactInverse(ROBOT), u_limit=50.0), ("held_d.theta", "limit_acted")),
        (PID(F2, [1.0, 1.0], [0.1, 0.1], [0.01, 0.01], n_outputs=2), ("i.theta", "u_prev.tau1")),
    ],
    ids=["nimc", "nimc-limited", "pid"],
)
def test_controller_states_carry_the_plants_channel_names(controller, must):
    system = controller.to_iosys(0.01, [0.0, 1.0], outputs=ROBOT.outputs, inputs=ROBOT.inputs)
    labels = _check(system, *must)
    assert labels[0] == "filter[0]"


def test_pidflc_and_default_names():
    flc = PIDFLC(design_filter(1.5, 0.9))
    labels = _check(flc.to_iosys(0.01, [0.0], outputs=["theta"], inputs=["tau"]), "started")
    # the gains ride at the end of the state (one step function per structure)
    assert labels[-6:] == ["acc.theta", "u_prev.tau", "Ke.tau", "Kd.tau", "Ku.tau", "Ki.tau"]
    default = NIMC(design_filter(1.5, 0.9), ExactInverse(PEND)).to_iosys(0.01, [0.0])
    _check(default, "y[0][k-1]", "u_prev.u[0]")  # no names given: python-control's y[0], u[0]


def test_stepper_states_are_the_plants():
    assert _check(make_stepper(ROBOT, 0.01, "rk").to_iosys()) == list(ROBOT.state_names)
    history = _check(make_stepper(ROBOT, 0.01, "backward_difference").to_iosys())
    assert history == ["theta[k]", "r[k]", "theta[k-1]", "r[k-1]"]
