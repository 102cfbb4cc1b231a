"""A step's numbers as an input of its function, and its constant form built on first use.

A :class:`~nimc_toolbox.controllers.StepFunction` may carry, beside its ``function``
(the numbers as constants: what the C export and python-control use), a
:class:`ParametricStep`: the same step as one function per *structure*,

    parametric(x, r, y, c) = function(x, r, y)        (with data: (x, r, y, w, c))

with c the numbers (filter coefficients, gains, the inverse's parameters, limits), so
the compiled loop of ``simulate`` reuses one loop, ``mapaccum`` chunk and JIT library
for every run of that structure, whatever its numbers. The constant form is then a
:class:`Deferred`: composed only when something asks for ``step.function``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["Deferred", "DeferredFunction", "ParametricStep"]


@dataclass(frozen=True)
class ParametricStep:
    """A step with its numbers as its last input.

    Attributes
    ----------
    function : casadi.Function
        ``(x, r, y, c)`` (with data ``(x, r, y, w, c)``) ``-> (x_next, u, signals,
        fault)``, the same object for every step of its structure.
    numbers : numpy.ndarray of shape (n_numbers,)
        This step's c (read-only).
    """

    function: ca.Function
    numbers: np.ndarray


class Deferred:
    """A step's constant-form function, built by ``build()`` on first use.

    Parameters
    ----------
    build : callable
        ``build() -> casadi.Function``, called at most once.
    parametric : ParametricStep
        The same step with its numbers as an input (what ``build`` composes as constants).
    """

    def __init__(self, build: Callable[[], ca.Function], parametric: ParametricStep) -> None:
        self._build: Callable[[], ca.Function] | None = build
        self._value: ca.Function | None = None
        self.parametric = parametric

    @property
    def built(self) -> bool:
        """Whether the function exists already."""
        return self._value is not None

    def get(self) -> ca.Function:
        """The function (built now if it is not yet)."""
        if self._value is None:
            assert self._build is not None
            self._value, self._build = self._build(), None
        return self._value


class DeferredFunction:
    """The descriptor behind ``StepFunction.function``: a function or a :class:`Deferred`.

    Reading the field gives a ``casadi.Function`` (a :class:`Deferred` is built then);
    :meth:`raw` gives what was stored, so a copy of the step keeps it unbuilt.
    """

    def __set_name__(self, owner: type, name: str) -> None:
        self.slot = f"_{name}_stored"

    def __get__(self, obj: Any, owner: type | None = None) -> Any:
        if obj is None:  # dataclasses asks the class for a default: there is none
            raise AttributeError("function")
        value = obj.__dict__[self.slot]
        return value.get() if isinstance(value, Deferred) else value

    def __set__(self, obj: Any, value: Any) -> None:
        obj.__dict__[self.slot] = value

    def raw(self, obj: Any) -> Any:
        """The stored value (a function or a :class:`Deferred`)."""
        return obj.__dict__[self.slot]
