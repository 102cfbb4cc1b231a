"""What the report says is reproduced: the printed numbers, the claims, every comparison.

The printed numbers are checked against the dissertation's table text kept verbatim in
``tests/data`` (parsed here, not read from the package's copy); every comparison the
claims and the findings make is checked in both directions on hand-made results.
"""

import re
from pathlib import Path

import pytest

from nimc_toolbox.experiments import plant_spec
from nimc_toolbox.experiments.reproduction._claims import (
    check_claims,
    claims_section,
    headline,
    mse_ratios,
    same_run,
)
from nimc_toolbox.experiments.reproduction._findings import (
    comparison_findings,
    findings,
    table_findings,
)
from nimc_toolbox.experiments.reproduction._report_tables import Index

DATA = Path(__file__).parents[1] / "data" / "dissertation_tables_4_1_4_3.txt"
NAMES = {
    "Inverted Pendulum": "inverted_pendulum",
    "Pendulum": "pendulum",
    "Forced Van der Pol": "van_der_pol",
    "two-link robot": "cylindrical_robot",
}
NUMBER = re.compile(r"^(\d*\.\d+|-)$")


def _value(cell):
    return None if cell == "-" else float(cell)


def parse_tables(text):
    """table -> plant -> (non-adaptive, adaptive), from the dissertation's table text.

    A SISO row has two MSE cells. The robot's rows are one line per channel ("r", then
    "$\\theta$"); a line with one MSE cell is read as the adaptive column (the
    non-adaptive one is "-"). Robot entries are (theta, r) pairs, like the package's.
    """
    tables, table, robot = {}, None, {}
    for line in text.splitlines():
        if line.startswith("# ") or not line.strip():
            continue
        m = re.match(r"Table (4\.[123]) ", line)
        if m:
            table = m[1]
            tables[table] = {}
            continue
        cells = [c.strip() for c in line.split("\t")]
        values = [_value(c) for c in cells if NUMBER.match(c)]
        name = next((v for k, v in NAMES.items() if cells[0].startswith(k + " ")), None)
        if name == "cylindrical_robot" or (cells[0] == "" and cells[1] == "$\\theta$"):
            channel = "r" if name else "theta"
            robot[channel] = values if len(values) == 2 else [None, values[0]]
            if channel == "theta":
                th, r = robot["theta"], robot["r"]
                tables[table][NAMES["two-link robot"]] = ((th[0], r[0]), (th[1], r[1]))
            continue
        if name is not None:
            assert len(values) == 2, line
            tables[table][name] = tuple(values)
    return tables


def test_the_parser_reads_every_row_of_the_three_tables():
    tables = parse_tables(DATA.read_text())
    assert sorted(tables) == ["4.1", "4.2", "4.3"]
    for rows in tables.values():
        assert sorted(rows) == sorted(NAMES.values())
    assert tables["4.2"]["cylindrical_robot"] == ((0.015, 0.0169), (0.0051, 0.0044))
    assert tables["4.3"]["pendulum"] == (None, 0.0009)


@pytest.mark.parametrize("plant", sorted(NAMES.values()))
def test_the_printed_mse_copy_is_the_dissertations_table_text(plant):
    tables = parse_tables(DATA.read_text())
    copy = plant_spec(plant).printed_mse
    assert sorted(copy) == sorted(tables)
    for table, rows in tables.items():
        got = copy[table]
        assert tuple(tuple(v) if isinstance(v, tuple) else v for v in got) == rows[plant], table


def test_the_printed_transients_are_the_dissertations_sentence():
    sentence = next(line for line in DATA.read_text().splitlines() if "approximately" in line)
    percents = [float(x) for x in re.findall(r"(\d+)%", sentence)]
    order = ["inverted_pendulum", "pendulum", "van_der_pol", "cylindrical_robot"]
    assert [plant_spec(p).printed_transient for p in order] == percents


# --- hand-made results -------------------------------------------------------------


def run(setting, table, plant, ctrl, mse=None, t=None, digest=None):
    """A run summary: bounded with ``mse`` (a list per channel), or unstable at ``t``."""
    return {
        "setting": setting,
        "table": table,
        "plant": plant,
        "controller": ctrl,
        "variant": "",
        "mse": [None] if t is not None else list(mse),
        "diverged": t is not None,
        "t_diverged": t,
        "digest": digest or f"{setting}/{table}/{plant}/{ctrl}",
        "features": None,
    }


def results(runs, plants=("pendulum",)):
    return {
        "plants": {
            p: {
                "printed_mse": {k: list(v) for k, v in plant_spec(p).printed_mse.items()},
                "tables": ["4.1", "4.2", "4.3"],
            }
            for p in plants
        },
        "runs": runs,
        "variants": [],
        "conventions": {"default_K": 1.05, "study_K": 5.0},
    }


def claim(res, table, plant, text, setting="dissertation"):
    (c,) = [
        c
        for c in check_claims(res)
        if (c.setting, c.table, c.plant) == (setting, table, plant) and c.claim.startswith(text)
    ]
    return c


@pytest.mark.parametrize("table", ["4.1", "4.2"])
def test_the_adaptive_loop_with_the_smaller_error_holds_the_claim_and_the_larger_does_not(table):
    better = results(
        [
            run("dissertation", table, "pendulum", "fuzzy", [1e-6]),
            run("dissertation", table, "pendulum", "adaptive", [1e-8]),
        ]
    )
    worse = results(
        [
            run("dissertation", table, "pendulum", "fuzzy", [1e-8]),
            run("dissertation", table, "pendulum", "adaptive", [1e-6]),
        ]
    )
    assert claim(better, table, "pendulum", "adaptive MSE below").holds
    assert not claim(worse, table, "pendulum", "adaptive MSE below").holds
    text = comparison_findings(Index(better), "dissertation", table)
    assert text == [
        f"dissertation, Table {table}: the adaptive loop has the smaller error on every "
        "channel (or is the only bounded one) for 1 of 1 plants (pendulum)."
    ]
    text = comparison_findings(Index(worse), "dissertation", table)
    assert text == [
        f"dissertation, Table {table}: the adaptive loop has the smaller error on every "
        "channel (or is the only bounded one) for 0 of 1 plants; its error is not the "
        "smaller one for pendulum (1e-06 vs 1e-08)."
    ]


def test_bit_identical_runs_do_not_hold_the_claim_and_are_called_bit_identical():
    same = results(
        [
            run("dissertation", "4.1", "pendulum", "fuzzy", [1e-10], digest="x"),
            run("dissertation", "4.1", "pendulum", "adaptive", [1e-10], digest="x"),
        ]
    )
    c = claim(same, "4.1", "pendulum", "adaptive MSE below")
    assert not c.holds and c.evidence == "bit-identical runs (1e-10)"
    (text,) = comparison_findings(Index(same), "dissertation", "4.1")
    assert "for 0 of 1 plants; it is bit-identical to the non-adaptive loop for pendulum" in text
    # equal MSEs with different trajectories are not "identical"
    alike = results(
        [
            run("dissertation", "4.1", "pendulum", "fuzzy", [1e-10], digest="x"),
            run("dissertation", "4.1", "pendulum", "adaptive", [1e-10], digest="y"),
        ]
    )
    assert "bit-identical" not in claim(alike, "4.1", "pendulum", "adaptive MSE below").evidence
    assert not same_run({"digest": None}, {"digest": None})


def test_a_bounded_adaptive_loop_beats_an_unstable_fixed_one_and_an_unstable_one_beats_nothing():
    saved = results(
        [
            run("realistic", "4.2", "pendulum", "fuzzy", t=1.5),
            run("realistic", "4.2", "pendulum", "adaptive", [1e-3]),
        ]
    )
    lost = results(
        [
            run("realistic", "4.2", "pendulum", "fuzzy", [1e-3]),
            run("realistic", "4.2", "pendulum", "adaptive", t=2.0),
        ]
    )
    assert claim(saved, "4.2", "pendulum", "adaptive MSE below", "realistic").holds
    assert not claim(saved, "4.2", "pendulum", "non-adaptive loop bounded", "realistic").holds
    assert not claim(lost, "4.2", "pendulum", "adaptive MSE below", "realistic").holds
    assert not claim(lost, "4.2", "pendulum", "adaptive loop bounded", "realistic").holds
    assert claim(lost, "4.2", "pendulum", "non-adaptive loop bounded", "realistic").holds


def test_the_robot_needs_the_smaller_error_on_every_channel():
    mixed = results(
        [
            run("dissertation", "4.2", "cylindrical_robot", "fuzzy", [1e-6, 1e-6]),
            run("dissertation", "4.2", "cylindrical_robot", "adaptive", [1e-8, 1e-5]),
        ],
        ("cylindrical_robot",),
    )
    both = results(
        [
            run("dissertation", "4.2", "cylindrical_robot", "fuzzy", [1e-6, 1e-6]),
            run("dissertation", "4.2", "cylindrical_robot", "adaptive", [1e-8, 1e-7]),
        ],
        ("cylindrical_robot",),
    )
    assert not claim(mixed, "4.2", "cylindrical_robot", "adaptive MSE below").holds
    assert claim(both, "4.2", "cylindrical_robot", "adaptive MSE below").holds
    # Table 4.1's robot row prints no non-adaptive value: no comparison is claimed
    one = results(
        [
            run("dissertation", "4.1", "cylindrical_robot", "fuzzy", [1e-6, 1e-6]),
            run("dissertation", "4.1", "cylindrical_robot", "adaptive", [1e-8, 1e-7]),
        ],
        ("cylindrical_robot",),
    )
    assert [c.claim for c in check_claims(one)] == ["adaptive loop bounded"]


def test_table_4_3_holds_only_with_the_fixed_loop_unstable_and_the_adaptive_one_bounded():
    printed = results(
        [
            run("dissertation", "4.3", "pendulum", "fuzzy", t=4.9),
            run("dissertation", "4.3", "pendulum", "adaptive", [2e-4]),
            run("dissertation", "4.3", "pendulum", "exact", [1e-9]),
        ]
    )
    other = results(
        [
            run("dissertation", "4.3", "pendulum", "fuzzy", [0.2]),
            run("dissertation", "4.3", "pendulum", "adaptive", t=3.0),
            run("dissertation", "4.3", "pendulum", "exact", t=2.0),
        ]
    )
    assert claim(printed, "4.3", "pendulum", "non-adaptive loop unstable").holds
    assert claim(printed, "4.3", "pendulum", "adaptive loop bounded").holds
    assert not claim(other, "4.3", "pendulum", "non-adaptive loop unstable").holds
    assert not claim(other, "4.3", "pendulum", "adaptive loop bounded").holds
    said = table_findings(Index(printed), "dissertation")
    assert "here that holds for 1 of 1 plants (pendulum)." in said[0]
    assert said[1] == (
        "dissertation, Table 4.3: the exact inverse of the Table 4.1 plant keeps 1 of 1 "
        "loops in their band; the fuzzy inverse of the same plant leaves it for 1 of 1 "
        "(pendulum)."
    )
    said = table_findings(Index(other), "dissertation")
    assert "here that holds for 0 of 1 plants (none); not for pendulum" in said[0]
    assert said[1] == (
        "dissertation, Table 4.3: the exact inverse of the Table 4.1 plant keeps 0 of 1 "
        "loops in their band and leaves it for pendulum (unstable at 2.00 s); the fuzzy "
        "inverse of the same plant leaves it for 0 of 1 (none)."
    )


def test_every_ratio_is_the_mse_over_the_printed_one_and_the_headline_counts_them():
    res = results(
        [
            run("dissertation", "4.2", "pendulum", "fuzzy", [0.0189 * 1.5]),
            run("dissertation", "4.2", "pendulum", "adaptive", [0.0014 * 1e-4]),
            run("dissertation", "4.3", "pendulum", "fuzzy", t=1.0),
            run("dissertation", "4.3", "pendulum", "adaptive", [0.0009 * 20]),
        ]
    )
    ratios = {(r.table, r.kind): r.ratio for r in mse_ratios(res)}
    assert ratios == pytest.approx(
        {("4.2", "fuzzy"): 1.5, ("4.2", "adaptive"): 1e-4, ("4.3", "adaptive"): 20.0}
    )
    text = "\n".join(headline(res))
    assert "and 1 of the 3 printed MSEs" in text  # 1.5 is within a factor of 2
    assert (
        "1 of these are within a factor of 2 of the printed value and 1 within a factor of 10"
        in text
    )
    assert "the ratio MSE / printed runs from 0.0001 to 20" in text
    far = results(
        [
            run("dissertation", "4.2", "pendulum", "fuzzy", [0.0189 * 1e-6]),
            run("dissertation", "4.2", "pendulum", "adaptive", [0.0014 * 1e-7]),
        ]
    )
    assert "not the printed numbers" in "\n".join(headline(far))
    assert (
        "**What this run reproduces: the qualitative claims of chapter 4, not the printed "
        "numbers.**" in headline(far)
    )


def test_the_headline_names_every_claim_that_does_not_hold():
    res = results(
        [
            run("realistic", "4.1", "pendulum", "fuzzy", [1e-7]),
            run("realistic", "4.1", "pendulum", "adaptive", [2e-7]),
        ]
    )
    text = "\n".join(claims_section(res))
    assert "2 of the 3 qualitative claims of chapter 4 checked" in text
    assert (
        "Claims that do not hold here: realistic 4.1 pendulum: adaptive MSE below "
        "non-adaptive (0.00023 < 0.00095) — adaptive 2e-07, non-adaptive 1e-07." in text
    )
    assert (
        "| 4.1 | pendulum | adaptive MSE below non-adaptive (0.00023 < 0.00095) | **no**: "
        "adaptive 2e-07, non-adaptive 1e-07 |" in text
    )


def test_ablation_findings_call_runs_identical_only_when_their_digests_are_equal():
    def variant(name, mse, digest):
        return {
            **run("dissertation", "4.3", "pendulum", "fuzzy", [mse], digest=digest),
            "variant": name,
            "events": {"stability": 0, "large_error": 1},
            "first_event": None,
            "a_min": 1.0,
            "pcf_max": 0.1,
            "pcf_max_t": 1.0,
        }

    res = results([])
    res["variants"] = [
        variant("none", 1.0e-4, "n"),
        variant("a_only", 1.0e-4, "n"),  # the same trajectory
        variant("full", 1.00001e-4, "f"),  # prints like the others at 3 digits
        variant("rls_only", 1.00001e-4, "r"),  # not the full run's trajectory
    ]
    text = "\n".join(findings(res))
    assert "in 1 row a only is bit-identical to the non-adaptive run" in text
    assert "a only is not bit-identical to the full strategy in 1 of 1 rows (4.3 pendulum)" in text
    assert "bit-identical to the full strategy in 0 of 1 rows; different in 4.3 pendulum" in text
    res["variants"][1]["digest"] = "a"  # equal MSE, another trajectory
    text = "\n".join(findings(res))
    assert "in 0 rows a only is bit-identical to the non-adaptive run" in text


def test_a_run_lost_by_its_verdict_alone_counts_its_features_leaving_range_first():
    """Failed before: a growing run (inside the band, no t_diverged) crashed the findings
    with None < float, after every run of ``nimc reproduce`` had been made."""
    growing = run("dissertation", "4.3", "pendulum", "fuzzy", mse=[1e-3])
    growing["verdict"] = {"kind": "growing"}
    growing["features"] = {"first_outside_t": 3.0, "max_ratio": 2.0, "feature": "theta'"}
    fell = run("dissertation", "4.2", "pendulum", "fuzzy", t=2.0)
    fell["features"] = {"first_outside_t": 0.0, "max_ratio": 5.0, "feature": "theta''"}
    res = results([growing, fell])
    (said,) = [f for f in table_findings(Index(res), "dissertation") if "training" in f]
    # both count (the one at t = 0.0 too), the lead only from the run with a time
    assert "in 2 of the 2 non-adaptive runs" in said
    assert "2.00 s before" in said, said
