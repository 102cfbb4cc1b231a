"""Whether the report counts a run as bounded: the band rule, then the run's verdict."""

import pytest

from nimc_toolbox.experiments.reproduction._outcome import is_bounded, lost_when, run_outcome


@pytest.mark.parametrize(
    ("summary", "want"),
    [
        ({"diverged": True}, "unstable"),
        ({"diverged": False}, "bounded"),  # results written before verdicts existed
        ({"diverged": False, "verdict": None}, "bounded"),
        ({"diverged": False, "verdict": {"kind": "growing"}}, "unstable"),
        ({"diverged": False, "verdict": {"kind": "diverged"}}, "unstable"),
        ({"diverged": False, "verdict": {"kind": "tracking"}}, "bounded"),
        ({"diverged": False, "verdict": {"kind": "saturated"}}, "bounded"),
        ({"diverged": True, "verdict": {"kind": "tracking"}}, "unstable"),
    ],
)
def test_the_band_and_the_verdict_decide_together(summary, want):
    assert run_outcome(summary) == want
    assert is_bounded(summary) is (want == "bounded")


def test_a_run_that_was_not_made_is_not_bounded():
    assert is_bounded(None) is False


@pytest.mark.parametrize(
    ("summary", "want"),
    [
        ({"diverged": True, "t_diverged": 2.345}, "at 2.35 s"),
        (
            {"diverged": False, "t_diverged": None, "verdict": {"kind": "growing"}},
            "with a growing error",
        ),
        ({"diverged": False, "t_diverged": None, "verdict": {"kind": "diverged"}}, "(diverged)"),
    ],
)
def test_how_a_run_was_lost_reads_its_time_or_its_verdict(summary, want):
    assert lost_when(summary) == want
