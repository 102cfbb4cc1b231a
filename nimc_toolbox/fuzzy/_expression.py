"""Rule premises with ``and``, ``or``, parentheses and hedges, as fuzzylite reads them.

A premise is a tree of :class:`Clause` (``variable is [hedges] term``; ``variable is
any``) and :class:`Connective` (``and`` / ``or``); ``and`` binds tighter than ``or``,
both group to the left, as in fuzzylite. Hedges apply right to left
(``x is very not A`` is very(not(A(x)))).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..exceptions import InvalidParameterError
from ._norms import HEDGES

__all__ = ["Clause", "Connective", "evaluate_premise", "parse_premise", "parse_proposition"]


@dataclass(frozen=True)
class Clause:
    """``variable is [hedges] term`` (``term`` None: ``variable is [hedges] any``)."""

    variable: str
    term: str | None
    hedges: tuple[str, ...] = ()


@dataclass(frozen=True)
class Connective:
    """``left and right`` or ``left or right``."""

    op: str
    left: Clause | Connective
    right: Clause | Connective


def _tokens(text: str) -> list[str]:
    return re.sub(r"([()])", r" \1 ", text).split()


def parse_proposition(
    tokens: Sequence[str], terms: Mapping[str, Sequence[str]], where: str
) -> Clause:
    """``variable is [hedges] term`` from its tokens.

    Parameters
    ----------
    tokens : sequence of str
    terms : mapping of str to sequence of str
        Each variable's term names.
    where : str
        For the message (``"premise"``, ``"consequent"``).

    Returns
    -------
    Clause

    Raises
    ------
    InvalidParameterError
        Naming the unknown variable, hedge or term.
    """
    if len(tokens) < 3 or tokens[1] != "is":
        raise InvalidParameterError(f"expected 'variable is term' in the {where}, got {tokens}")
    var, *middle, last = tokens[0], *tokens[2:]
    if var not in terms:
        raise InvalidParameterError(
            f"unknown variable {var!r} in the {where}; variables: {list(terms)}"
        )
    bad = [h for h in middle if h not in HEDGES or h == "any"]
    if bad:
        raise InvalidParameterError(
            f"{bad[0]!r} in '{' '.join(tokens)}' is not a hedge; hedges: {sorted(HEDGES)}"
        )
    if last == "any":
        return Clause(var, None, (*middle, "any"))
    if last not in terms[var]:
        raise InvalidParameterError(
            f"variable {var!r} has no term {last!r}; its terms: {list(terms[var])}"
        )
    return Clause(var, last, tuple(middle))


def parse_premise(text: str, terms: Mapping[str, Sequence[str]]) -> Clause | Connective:
    """The premise tree of fuzzylite's ``if`` part.

    Parameters
    ----------
    text : str
        The text between ``if`` and ``then``.
    terms : mapping of str to sequence of str
        Each variable's term names (inputs, and outputs for chained engines).

    Returns
    -------
    Clause or Connective

    Raises
    ------
    InvalidParameterError
        For unbalanced parentheses, a missing operand or an unknown name.
    """
    toks = _tokens(text)
    pos = 0

    def atom() -> Clause | Connective:
        nonlocal pos
        if pos < len(toks) and toks[pos] == "(":
            pos += 1
            node = disjunction()
            if pos >= len(toks) or toks[pos] != ")":
                raise InvalidParameterError(f"unbalanced parentheses in {text!r}")
            pos += 1
            return node
        end = pos
        while end < len(toks) and toks[end] not in ("and", "or", "(", ")"):
            end += 1
        clause = parse_proposition(toks[pos:end], terms, "premise")
        pos = end
        return clause

    def chain(op: str, sub: Callable[[], Clause | Connective]) -> Clause | Connective:
        nonlocal pos
        node = sub()
        while pos < len(toks) and toks[pos] == op:
            pos += 1
            node = Connective(op, node, sub())
        return node

    def conjunction() -> Clause | Connective:
        return chain("and", atom)

    def disjunction() -> Clause | Connective:
        return chain("or", conjunction)

    node = disjunction()
    if pos != len(toks):
        raise InvalidParameterError(f"unexpected {toks[pos]!r} in the premise {text!r}")
    return node


def apply_hedges(hedges: Sequence[str], mu: np.ndarray) -> np.ndarray:
    """Apply ``hedges`` right to left to the membership ``mu``."""
    for h in reversed(hedges):
        mu = HEDGES[h](mu)
    return mu


def evaluate_premise(
    node: Clause | Connective,
    membership: Callable[[Clause], np.ndarray],
    conjunction: Callable[[np.ndarray, np.ndarray], np.ndarray] | None,
    disjunction: Callable[[np.ndarray, np.ndarray], np.ndarray] | None,
) -> np.ndarray:
    """The degree of a premise.

    Parameters
    ----------
    node : Clause or Connective
    membership : callable
        ``Clause -> array of shape (n_samples,)``: the term's membership at the inputs
        (before hedges).
    conjunction, disjunction : callable or None
        The t-norm and s-norm of the rule block.

    Returns
    -------
    numpy.ndarray of shape (n_samples,)
    """
    if isinstance(node, Clause):
        if node.term is None:  # 'any': fuzzylite applies the hedges to nan
            return apply_hedges(node.hedges, np.full_like(membership(node), np.nan))
        return apply_hedges(node.hedges, membership(node))
    left = evaluate_premise(node.left, membership, conjunction, disjunction)
    right = evaluate_premise(node.right, membership, conjunction, disjunction)
    norm = conjunction if node.op == "and" else disjunction
    if norm is None:
        raise InvalidParameterError(f"the rule uses {node.op!r} but the rule block has none")
    return norm(left, right)
