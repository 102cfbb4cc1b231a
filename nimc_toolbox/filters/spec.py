"""What a "filter" argument may be, and one transfer function per channel from it."""

from __future__ import annotations

from collections.abc import Sequence

import control

from ..exceptions import InvalidParameterError
from .discrete import DiscreteFilter

__all__ = ["FilterSpec", "transfer_functions"]

FilterSpec = control.TransferFunction | Sequence[control.TransferFunction] | DiscreteFilter
"""A reference filter: one transfer function for every channel, one per channel, or a
:class:`~nimc_toolbox.filters.DiscreteFilter` already discretised."""


def transfer_functions(spec: object, n_channels: int) -> list[control.TransferFunction]:
    """One continuous transfer function per channel from a filter argument.

    Parameters
    ----------
    spec : control.TransferFunction or sequence of them
        One for every channel, or one per channel.
    n_channels : int
        The number of plant outputs.

    Returns
    -------
    list of control.TransferFunction, of length ``n_channels``
    """
    if isinstance(spec, control.TransferFunction):
        return [spec] * n_channels
    if isinstance(spec, Sequence) and all(isinstance(f, control.TransferFunction) for f in spec):
        if len(spec) != n_channels:
            raise InvalidParameterError(
                f"filter has {len(spec)} channels for {n_channels} plant outputs"
            )
        return list(spec)
    raise InvalidParameterError(
        "filter must be a control.TransferFunction, one per output, or a DiscreteFilter; "
        f"got {type(spec).__name__}"
    )
