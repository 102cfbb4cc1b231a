"""The PID-FLC tuner's candidates share one step: lifted once, y_d computed once, same gains."""

from nimc_toolbox.controllers import _lift, _shaping
from nimc_toolbox.design import tune_baseline
from nimc_toolbox.filters import design_filter
from nimc_toolbox.references import square

from ..own_plants import squared_heater

HEATER = squared_heater()

F = design_filter(6.0, order=1)
REF = square(335.0, 365.0, 15.0)
# what the code before the shared-step caches tuned (commit e48216c), bit for bit
BEFORE = {
    "ke": [0.10582581238832517],
    "kd": [0.01593958759155117],
    "ku": [0.001515535253940169],
    "ki": [8.361492791719925],
}


def test_candidates_are_lifted_once_and_the_gains_are_unchanged(monkeypatch):
    walks, responses = [], []
    real_lift, real_response = _lift._lift, _shaping.DiscreteFilter

    def counting_lift(f):
        walks.append(f)
        return real_lift(f)

    def counting_filter(*args, **kwargs):  # a fresh filter: y_d computed anew
        responses.append(args)
        return real_response(*args, **kwargs)

    monkeypatch.setattr(_lift, "_SEEN", {})
    monkeypatch.setattr(_shaping, "_DONE", {})
    monkeypatch.setattr(_lift, "_lift", counting_lift)
    monkeypatch.setattr(_shaping, "DiscreteFilter", counting_filter)
    res = tune_baseline("pidflc", HEATER, F, REF, dt=0.01, t_final=5.0, maxiter=2, popsize=3)
    assert res.evaluations == 36
    assert res.gains == BEFORE  # the old code: 36 walks over the step's instructions
    assert len(walks) == 1
    # one y_d per distinct run length (runs that diverged stop early), not per candidate
    assert len(responses) < res.evaluations // 2
