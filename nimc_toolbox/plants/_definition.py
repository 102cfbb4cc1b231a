"""The checks every plant constructor shares: square, parameters, values, ranges.

:class:`~nimc_toolbox.plants.Plant` (input-output residual) and
:class:`~nimc_toolbox.plants.StateSpacePlant` (states) build different models but check
their sizes, parameter values and ranges the same way, here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from .._validation import check_intervals
from ..exceptions import InvalidParameterError

__all__ = ["DEFAULT_OPERATING_RANGE", "init_square_parameters_ranges"]

DEFAULT_OPERATING_RANGE = (-0.5, 0.5)
"""Operating range of every output when a :class:`Plant` is built without one."""


def init_square_parameters_ranges(
    self: Any,
    parameters: dict[str, Any],
    values: Mapping[str, float] | None,
    operating_range: Any,
    input_range: Any,
) -> None:
    """Check and set a plant's parameters, values and ranges (its names already set).

    Parameters
    ----------
    self : Plant
        Under construction, with ``inputs`` and ``outputs`` set (bound as
        ``Plant._init_square_parameters_ranges``).
    parameters : dict of str to Parameter
        Already checked definitions.
    values : mapping of str to float, optional
        Values replacing the definitions' (``Plant(values=...)``).
    operating_range, input_range : array_like, optional
        Per output / per input ``(low, high)``; None: :data:`DEFAULT_OPERATING_RANGE`
        and unbounded.

    Raises
    ------
    InvalidParameterError
        A plant that is not square, ``values`` that are not a mapping or that a parameter
        refuses, a range that is not one interval per channel.
    """
    q = len(self.outputs)
    if len(self.inputs) != q:
        raise InvalidParameterError(
            f"the plant must be square: {q} outputs {list(self.outputs)} but "
            f"{len(self.inputs)} inputs {list(self.inputs)}"
        )
    self.parameters = parameters
    self._names = tuple(parameters)
    self._values = {k: p.check(k, p.value) for k, p in parameters.items()}
    if values is not None and not isinstance(values, Mapping):
        raise InvalidParameterError(
            f"values must be a mapping of parameter name to value, got {values!r}"
        )
    if values:
        self._set_values(values)
    self._operating_range_given = operating_range is not None
    self._operating_range = check_intervals(
        DEFAULT_OPERATING_RANGE if operating_range is None else operating_range,
        "operating_range",
        self.outputs,
        finite=True,
    )
    self._input_range_given = input_range is not None
    self._input_range = check_intervals(
        (-math.inf, math.inf) if input_range is None else input_range,
        "input_range",
        self.inputs,
        finite=False,
    )
