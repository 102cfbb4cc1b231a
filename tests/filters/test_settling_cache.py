"""settling_time remembers what it measured: by the coefficients and the band only."""

from __future__ import annotations

import control

import nimc_toolbox.filters._design as design
from nimc_toolbox.filters import settling_time


def test_a_repeated_question_gets_the_measured_answer_and_other_systems_their_own():
    design._SETTLING.clear()
    a = control.tf([2.0], [1.0, 3.0, 2.0])
    first = settling_time(a)
    assert len(design._SETTLING) == 1
    assert settling_time(control.tf([2.0], [1.0, 3.0, 2.0])) == first  # an equal system
    assert len(design._SETTLING) == 1
    slower = control.tf([0.5], [1.0, 1.5, 0.5])
    wide = settling_time(a, band=0.05)
    assert settling_time(slower) != first and wide < first
    design._SETTLING.clear()
    assert settling_time(slower) == design._settling_time(slower, 0.02)
    assert settling_time(a, band=0.05) == wide
