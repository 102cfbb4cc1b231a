"""A plant's named parameters and its steady states, as values."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .._validation import check_real
from ..exceptions import InvalidParameterError

__all__ = ["Equilibrium", "Parameter", "check_parameters"]


@dataclass(frozen=True)
class Parameter:
    """A named plant parameter with its unit and the values that make physical sense.

    Attributes
    ----------
    value : float
        Default value.
    unit : str
        Unit, e.g. ``"kg"``.
    description : str
    domain : {"positive", "nonnegative", "real"}
        Values accepted by :meth:`Plant.with_parameters`.
    """

    value: float
    unit: str = ""
    description: str = ""
    domain: Literal["positive", "nonnegative", "real"] = "positive"

    def __post_init__(self) -> None:
        if self.domain not in ("positive", "nonnegative", "real"):
            raise InvalidParameterError(
                f"domain must be 'positive', 'nonnegative' or 'real', got {self.domain!r}"
            )

    def check(self, name: str, value: Any) -> float:
        """Return ``value`` as a float, or raise naming ``name`` if it is not allowed.

        Booleans and strings are refused, NaN and infinity raise
        :class:`~nimc_toolbox.exceptions.NonFiniteError`.

        Parameters
        ----------
        name : str
            The parameter's name, used in error messages.
        value : int or float
            The proposed value.

        Returns
        -------
        float

        Raises
        ------
        InvalidParameterError
            If ``value`` is not a real number or lies outside :attr:`domain`.
        NonFiniteError
            For NaN or infinity.
        """
        v = check_real(value, name)
        unit = f" {self.unit}" if self.unit else ""
        if self.domain == "positive" and not v > 0.0:
            raise InvalidParameterError(f"{name} must be > 0{unit} ({self.description}), got {v!r}")
        if self.domain == "nonnegative" and not v >= 0.0:
            raise InvalidParameterError(
                f"{name} must be >= 0{unit} ({self.description}), got {v!r}"
            )
        return v


@dataclass(frozen=True, eq=False)
class Equilibrium:
    """A steady state of a plant: the constant input that holds a constant output.

    Returned by :meth:`Plant.equilibrium`; the arrays are read-only.

    Attributes
    ----------
    x : numpy.ndarray of shape (n_states,)
        The state (y, 0, ..., 0): every derivative of the outputs is zero.
    u : numpy.ndarray of shape (n_inputs,)
        The input, inside the plant's ``input_range``.
    y : numpy.ndarray of shape (n_outputs,)
        The output.
    """

    x: np.ndarray
    u: np.ndarray
    y: np.ndarray


def check_parameters(parameters: Any) -> dict[str, Parameter]:
    if not isinstance(parameters, Mapping):
        raise InvalidParameterError(
            f"parameters must be a mapping of name to Parameter or float, got {parameters!r}"
        )
    out = {}
    for k, v in parameters.items():
        if not isinstance(k, str) or not k.strip():
            raise InvalidParameterError(f"parameter names must be non-empty strings, got {k!r}")
        if isinstance(v, Parameter):
            out[k] = v
        else:
            out[k] = Parameter(check_real(v, k))
    return out
