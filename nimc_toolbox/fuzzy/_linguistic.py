"""Linguistic variables with named terms, and "IF ... THEN ..." rules (§2.3.1)."""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import casadi as ca
import numpy as np

from .._validation import check_choice, check_int, check_real
from ..exceptions import InvalidParameterError
from ._labels import term_labels
from ._membership import Gaussian, MembershipFunction, Trapezoidal, Triangular
from ._symbolic import clip_symbolic, linear_membership_symbolic, membership_symbolic

__all__ = ["LinguisticVariable", "Rule", "TermShape"]


class TermShape(str, Enum):
    """Term shapes of :meth:`LinguisticVariable.uniform`."""

    TRIANGULAR = "triangular"
    """Complementary triangles: memberships sum to one over the universe."""
    GAUSSIAN = "gaussian"
    """Gaussians of eq 2.16 with width equal to the spacing."""


def _universe(universe: Any, owner: str) -> tuple[float, float]:
    if isinstance(universe, str | bytes) or not isinstance(universe, Sequence | np.ndarray):
        raise InvalidParameterError(
            f"{owner}: universe must be a pair (low, high), got {universe!r}"
        )
    if len(universe) != 2:
        raise InvalidParameterError(
            f"{owner}: universe must be a pair (low, high), got {universe!r}"
        )
    lo = check_real(universe[0], f"{owner}: universe[0]")
    hi = check_real(universe[1], f"{owner}: universe[1]")
    if not lo < hi:
        raise InvalidParameterError(f"{owner}: universe must have low < high, got {universe!r}")
    return lo, hi


@dataclass(frozen=True)
class LinguisticVariable:
    """A variable, its universe of discourse and its named terms.

    Attributes
    ----------
    name : str
    universe : (float, float)
        Inputs are clipped to it (saturation) and output sets are discretised over it.
    terms : mapping of str to MembershipFunction
        Term name (e.g. "NB") to membership function, in order.
    """

    name: str
    universe: tuple[float, float]
    terms: Mapping[str, MembershipFunction] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InvalidParameterError(
                f"a linguistic variable's name must be a non-empty str, got {self.name!r}"
            )
        lo, hi = _universe(self.universe, self.name)
        if not isinstance(self.terms, Mapping) or not self.terms:
            raise InvalidParameterError(
                f"{self.name}: a linguistic variable needs at least one term"
            )
        object.__setattr__(self, "universe", (lo, hi))
        object.__setattr__(self, "terms", dict(self.terms))
        for label, mf in self.terms.items():
            if not isinstance(label, str) or not label:
                raise InvalidParameterError(
                    f"{self.name}: term names must be non-empty str, got {label!r}"
                )
            if not isinstance(mf, MembershipFunction):
                raise InvalidParameterError(
                    f"{self.name}: term {label!r} must be a membership function, "
                    f"got {type(mf).__name__}"
                )
            if not lo <= mf.peak <= hi:
                raise InvalidParameterError(
                    f"{self.name}: the universe {self.universe} does not cover term {label!r} "
                    f"(its peak is at {mf.peak:g})"
                )
        grid = np.linspace(lo, hi, 1001)
        cover = np.max([mf(grid) for mf in self.terms.values()], axis=0)
        if cover.min() <= 0.0:
            x = grid[int(np.argmin(cover))]
            raise InvalidParameterError(
                f"{self.name}: the terms leave a gap in the universe at x = {x:g} "
                "(no term has membership there)"
            )

    @classmethod
    def uniform(
        cls,
        name: str,
        universe: tuple[float, float] = (-1.0, 1.0),
        n_terms: int = 7,
        *,
        shape: TermShape | str = "triangular",
        labels: Sequence[str] | None = None,
    ) -> LinguisticVariable:
        """Evenly spaced terms over the universe (NB ... PB for seven).

        ``shape="triangular"`` gives complementary triangles (memberships sum to one
        everywhere in the universe; the end terms peak at the ends); ``"gaussian"`` gives
        Gaussians of eq 2.16 with width equal to the spacing.

        Parameters
        ----------
        name : str
            The variable's name.
        universe : (float, float), default (-1.0, 1.0)
            Universe of discourse (low, high), low < high; the end terms peak at its ends.
        n_terms : int, default 7
            Number of terms, >= 2.
        shape : TermShape or str, default "triangular"
            "triangular" or "gaussian".
        labels : sequence of str, optional
            Term names, one per term; default :func:`~nimc_toolbox.fuzzy.term_labels`.

        Returns
        -------
        LinguisticVariable

        Raises
        ------
        InvalidParameterError
            For fewer than two terms, an unknown shape, a bad universe or a number of
            labels other than ``n_terms``.
        """
        n = check_int(n_terms, "n_terms", minimum=2)
        shape = check_choice(TermShape, shape, "shape")
        if isinstance(labels, str):
            raise InvalidParameterError(f"labels must be a sequence of str, got {labels!r}")
        labels = list(labels) if labels is not None else list(term_labels(n))
        if len(labels) != n:
            raise InvalidParameterError(f"{len(labels)} labels for {n} terms")
        lo, hi = _universe(universe, str(name))
        peaks = np.linspace(lo, hi, n)
        step = peaks[1] - peaks[0]
        if shape is TermShape.TRIANGULAR:
            mfs = [Triangular(p - step, p, p + step) for p in peaks]
        else:
            mfs = [Gaussian(p, step) for p in peaks]
        return cls(name, (lo, hi), dict(zip(labels, mfs, strict=True)))

    @property
    def labels(self) -> list[str]:
        """Term names, in order."""
        return list(self.terms)

    def memberships(self, x: np.ndarray) -> np.ndarray:
        """Memberships of clipped ``x`` in every term.

        Term sets made only of triangles and trapezoids, or only of Gaussians, are
        evaluated in one vectorised pass (same values as the term classes).

        Parameters
        ----------
        x : array_like of shape (n_samples,)
            Values of the variable; clipped to the universe first.

        Returns
        -------
        numpy.ndarray of shape (n_samples, n_terms)
            Column j is the membership in the j-th term of :attr:`terms`.
        """
        xc = np.clip(np.asarray(x, dtype=float), *self.universe)[:, None]
        kind, p = self._packed
        if kind == "linear":
            a, b, c, d, s1, s2, step1, step2 = p
            rise = np.where(step1, (xc >= b).astype(float), (xc - a) * s1)
            fall = np.where(step2, (xc <= c).astype(float), (d - xc) * s2)
            return np.clip(np.minimum(rise, fall), 0.0, 1.0)
        if kind == "gaussian":
            centre, sigma = p
            z = (xc - centre) / sigma
            return np.exp(-(z * z))
        return np.stack([mf(xc[:, 0]) for mf in self.terms.values()], axis=-1)

    def memberships_symbolic(self, x: Any) -> list[Any]:
        """:meth:`memberships` of one value as CasADi expressions (compiled loop, C export).

        Parameters
        ----------
        x : casadi.SX or casadi.MX of shape (1, 1)
            The variable's value; clipped to the universe first.

        Returns
        -------
        list of casadi.SX or casadi.MX
            The membership in every term of :attr:`terms`, in order; the operations of
            :meth:`memberships` in its order.

        Raises
        ------
        NotCompilableError
            If a term is a membership function without a symbolic form.
        """
        xc = clip_symbolic(x, *self.universe)
        kind, p = self._packed
        if kind == "linear":
            a, b, c, d, s1, s2, _, _ = p
            return [
                linear_membership_symbolic(xc, *(float(v[k]) for v in (a, b, c, d, s1, s2)))
                for k in range(a.size)
            ]
        if kind == "gaussian":
            centre, sigma = p
            out = []
            for ck, sk in zip(centre, sigma, strict=True):
                z = (xc - float(ck)) / float(sk)
                out.append(ca.exp(-(z * z)))
            return out
        return [membership_symbolic(mf, xc) for mf in self.terms.values()]

    def linear_parameters(self) -> tuple[np.ndarray, ...] | None:
        """The packed parameters of a term set of triangles and trapezoids, else None.

        Returns
        -------
        tuple of numpy.ndarray of shape (n_terms,), or None
            ``(a, b, c, d, s1, s2, step1, step2)``: corners, the slopes' reciprocals
            and where a side is vertical, as :meth:`memberships` evaluates them.
        """
        kind, p = self._packed
        return p if kind == "linear" else None

    @property
    def _packed(self) -> tuple[str, tuple]:
        cached = self.__dict__.get("_packed_cache")
        if cached is None:
            cached = _pack(list(self.terms.values()))
            object.__setattr__(self, "_packed_cache", cached)
        return cached


def _pack(mfs: list) -> tuple[str, tuple]:
    """Parameters of a homogeneous term set as arrays, for the vectorised path."""
    if all(isinstance(m, Triangular | Trapezoidal) for m in mfs):
        abcd = np.array(
            [
                (m.a, m.b, m.b, m.c) if isinstance(m, Triangular) else (m.a, m.b, m.c, m.d)
                for m in mfs
            ]
        )
        a, b, c, d = abcd.T
        step1, step2 = b <= a, d <= c
        s1 = np.divide(1.0, b - a, out=np.zeros_like(a), where=~step1)
        s2 = np.divide(1.0, d - c, out=np.zeros_like(a), where=~step2)
        return "linear", (a, b, c, d, s1, s2, step1, step2)
    if all(isinstance(m, Gaussian) for m in mfs):
        return "gaussian", (np.array([m.c for m in mfs]), np.array([m.sigma for m in mfs]))
    return "generic", ()


_RULE = re.compile(
    r"^\s*IF\s+(?P<premise>.+?)\s+THEN\s+(?P<out>\w+)\s+is\s+(?P<term>\w+)\s*$", re.I
)
_CLAUSE = re.compile(r"^\s*(?P<var>\w+)\s+is\s+(?P<term>\w+)\s*$", re.I)


@dataclass(frozen=True)
class Rule:
    """A rule "IF x1 is A1 and ... and xn is An THEN y is B" (§2.3.1), with an optional weight.

    Attributes
    ----------
    premise : mapping of str to str
        Input variable name to term name (inputs left out are "don't care").
    consequent : str
        Output term name.
    weight : float, default 1.0
        Multiplies the premise degree, in [0, 1].
    """

    premise: Mapping[str, str]
    consequent: str
    weight: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.premise, Mapping) or not all(
            isinstance(k, str) and k and isinstance(v, str) and v for k, v in self.premise.items()
        ):
            raise InvalidParameterError(
                "a rule's premise must map variable names to term names (non-empty str), "
                f"got {self.premise!r}"
            )
        if not self.premise:
            raise InvalidParameterError("a rule needs at least one premise clause")
        if not isinstance(self.consequent, str) or not self.consequent:
            raise InvalidParameterError(
                f"a rule's consequent must be a non-empty str (a term name), got "
                f"{self.consequent!r}"
            )
        w = check_real(self.weight, "weight")
        if not 0.0 <= w <= 1.0:
            raise InvalidParameterError(f"rule weight must lie in [0, 1], got {w!r}")
        object.__setattr__(self, "premise", dict(self.premise))
        object.__setattr__(self, "weight", w)

    @classmethod
    def parse(cls, text: str, weight: float = 1.0) -> Rule:
        """Read ``"IF e is NB and de is ZE THEN u is NM"`` (case-insensitive keywords).

        Parameters
        ----------
        text : str
            The rule; the output variable's name after THEN is not stored.
        weight : float, default 1.0
            The rule's weight, in [0, 1].

        Returns
        -------
        Rule

        Raises
        ------
        InvalidParameterError
            If the text cannot be read, or names one variable in two clauses (``"IF e is
            NB and e is PB ..."``: a premise is a conjunction over distinct variables), or
            if ``weight`` lies outside [0, 1].
        """
        if not isinstance(text, str):
            raise InvalidParameterError(f"rule text must be a str, got {text!r}")
        m = _RULE.match(text)
        if m is None:
            raise InvalidParameterError(
                f"cannot read rule {text!r}; expected 'IF x is A and y is B THEN z is C'"
            )
        premise: dict[str, str] = {}
        for clause in re.split(r"\s+and\s+", m["premise"], flags=re.I):
            c = _CLAUSE.match(clause)
            if c is None:
                raise InvalidParameterError(f"cannot read clause {clause!r} of rule {text!r}")
            if c["var"] in premise:
                raise InvalidParameterError(
                    f"rule {text!r} names {c['var']} twice in its premise ({c['var']} is "
                    f"{premise[c['var']]} and {c['var']} is {c['term']}); each input may "
                    "appear once"
                )
            premise[c["var"]] = c["term"]
        return cls(premise, m["term"], weight)

    def text(self, output: str = "y") -> str:
        """The rule as a sentence (the inverse of :meth:`parse`, with a weight other than one).

        Parameters
        ----------
        output : str, default "y"
            Name of the output variable after THEN.

        Returns
        -------
        str
            ``"IF e is NB and de is ZE THEN u is NM"``, then ``" (weight 0.5)"`` if the
            weight is not one.
        """
        body = " and ".join(f"{v} is {t}" for v, t in self.premise.items())
        tail = f" (weight {self.weight:g})" if self.weight != 1.0 else ""
        return f"IF {body} THEN {output} is {self.consequent}{tail}"
