"""Every controller on a user's plant: :func:`compare`, its table and its report.

:func:`compare` identifies the fuzzy inverse, tunes the PID-FLC and PID fairly, runs
the exact, fuzzy and adaptive fuzzy NIMC, the baselines and the NMPC on the nominal and
a drifted plant, and returns a :class:`Comparison` (one :class:`ComparisonRow` per
controller and plant) that it can write as Markdown, HTML and JSON.
"""

from ._compare import COMPARE_CONTROLLERS, EXTRA_CONTROLLERS, Comparison, ComparisonRow, compare

__all__ = ["COMPARE_CONTROLLERS", "EXTRA_CONTROLLERS", "Comparison", "ComparisonRow", "compare"]
