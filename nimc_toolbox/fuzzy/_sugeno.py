"""Takagi-Sugeno systems: constant and linear consequents, weighted average or sum.

:class:`SugenoSystem` is the :class:`~nimc_toolbox.fuzzy.FuzzyEngine` whose every output
is a Takagi-Sugeno output (MATLAB ``'sugeno'``, fuzzylite ``WeightedAverage`` /
``WeightedSum`` of ``Constant`` and ``Linear`` terms). The output is
``sum_l w_l z_l / sum_l w_l`` (``WeightedSum``: ``sum_l w_l z_l``) with ``w_l`` the
rule's activation (weight times premise degree) and ``z_l`` its consequent at the
input: the constant, or ``c . x + c_0``. Any input terms, ``or`` and hedges are
allowed. The FBF (:class:`~nimc_toolbox.fuzzy.FBFRegressor`) is the special case of
a complete grid of Gaussians with product conjunction and constant consequents; it
stays the NIMC's model.
"""

from __future__ import annotations

from collections.abc import Sequence

from ..exceptions import InvalidParameterError
from ._engine import EngineOutput, FuzzyEngine, LinearTerm
from ._shapes import ShapeTerm

__all__ = ["SugenoSystem", "is_sugeno"]


def _sugeno_term(term: object) -> bool:
    return isinstance(term, LinearTerm) or (isinstance(term, ShapeTerm) and term.kind == "Constant")


def is_sugeno(outputs: Sequence[EngineOutput]) -> bool:
    """Whether every output is weighted with Constant / Linear terms only.

    Parameters
    ----------
    outputs : sequence of EngineOutput

    Returns
    -------
    bool
    """
    return bool(outputs) and all(
        not o.integral and o.terms and all(_sugeno_term(t) for t in o.terms.values())
        for o in outputs
    )


class SugenoSystem(FuzzyEngine):
    r"""A Takagi-Sugeno fuzzy system (zero or first order, several outputs allowed).

    Parameters
    ----------
    inputs : sequence of EngineVariable
        Any input terms.
    outputs : sequence of EngineOutput
        Weighted (``WeightedAverage`` / ``WeightedSum``) with Constant / Linear terms.
    blocks : sequence of RuleBlock
    name : str, default "engine"
    semantics : {"fuzzylite", "matlab"}, default "fuzzylite"
        As for :class:`FuzzyEngine` (where no rule fires: NaN or the default, or
        MATLAB's middle of the output range).

    Raises
    ------
    InvalidParameterError
        If an output is integrated or has a term that is neither Constant nor Linear.

    Examples
    --------
    >>> from nimc_toolbox.fuzzy.io import from_fis
    >>> fis = "\n".join([
    ...     "[System]", "Name='s'", "Type='sugeno'", "NumInputs=1", "NumOutputs=1",
    ...     "NumRules=2", "AndMethod='prod'", "OrMethod='max'", "ImpMethod='prod'",
    ...     "AggMethod='sum'", "DefuzzMethod='wtaver'",
    ...     "[Input1]", "Name='x'", "Range=[0 1]", "NumMFs=2",
    ...     "MF1='lo':'trimf',[-1 0 1]", "MF2='hi':'trimf',[0 1 2]",
    ...     "[Output1]", "Name='y'", "Range=[0 2]", "NumMFs=2",
    ...     "MF1='a':'constant',[0]", "MF2='b':'linear',[2 0]",
    ...     "[Rules]", "1, 1 (1) : 1", "2, 2 (1) : 1"])
    >>> s = from_fis(fis)
    >>> type(s).__name__, float(s.evaluate([[0.5]])[0, 0])
    ('SugenoSystem', 0.5)
    """

    def _check(self) -> None:
        super()._check()
        if not is_sugeno(self.outputs):
            raise InvalidParameterError(
                "a SugenoSystem's outputs are weighted (WeightedAverage / WeightedSum) with "
                "Constant or Linear terms only; use FuzzyEngine for the others"
            )
