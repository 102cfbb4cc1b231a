"""A symbolic block that carries its numbers apart: one function per shape, not per value.

A linear block y = M z (the filter's G [xi; e], the feature map's matrices) is, as a
CasADi function with M a constant, a new function for every new M: building it and
walking it for its constants cost more than a short compiled run. A
:class:`NumberedBlock` holds instead

* ``parametric``: the block with M as its last input, one function per shape;
* ``numbers``: this block's M (column by column);
* ``constant()``: the block with M as a constant, built on first use (the C export and
  python-control use it); calling the block calls that function.

The products with M's zero entries that the constant form leaves out add exact zeros
in the parametric one, so both give the same numbers for finite inputs.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

__all__ = ["NumberedBlock"]


class NumberedBlock:
    """A block function with its numbers as an input (see the module docstring).

    Parameters
    ----------
    parametric : casadi.Function
        The block's inputs followed by its numbers c.
    numbers : numpy.ndarray of shape (n_numbers,)
    constant : callable
        ``constant() -> casadi.Function``: the block with c as constants.
    """

    def __init__(
        self, parametric: ca.Function, numbers: np.ndarray, constant: Callable[[], ca.Function]
    ) -> None:
        self.parametric = parametric
        self.numbers = np.asarray(numbers, dtype=float)
        self.numbers.setflags(write=False)
        self._constant = constant

    def constant(self) -> ca.Function:
        """The block with its numbers as constants."""
        return self._constant()

    def __call__(self, *args: Any) -> Any:
        """Call the constant form.

        Parameters
        ----------
        *args
            The block's inputs (numbers or CasADi expressions).

        Returns
        -------
        Any
            What the constant-form function returns for them.
        """
        return self.constant()(*args)

    def n_in(self) -> int:
        """Inputs of the block (without c)."""
        return int(self.parametric.n_in()) - 1

    def size1_in(self, i: int) -> int:
        """Rows of input ``i``.

        Parameters
        ----------
        i : int
            Input index (the block's own inputs, c not counted).

        Returns
        -------
        int
        """
        return int(self.parametric.size1_in(i))
