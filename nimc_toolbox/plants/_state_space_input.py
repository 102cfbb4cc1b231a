"""Reading the user's definition of a state-space plant: names, symbols, expressions.

Helpers of :class:`~nimc_toolbox.plants.StateSpacePlant`: ``states``/``inputs`` given as
names or as CasADi symbols, ``f``/``h`` results as SX columns of the right size, and
the parameter mapping.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

import casadi as ca
import numpy as np

from .._validation import check_names, check_real
from ..exceptions import InvalidParameterError
from ._plant import Parameter

__all__ = ["as_column", "casadi_identifier", "definition_symbols", "parameter_definitions"]


def casadi_identifier(text: str) -> str:
    out = re.sub(r"_+", "_", re.sub(r"[^0-9A-Za-z_]", "_", text)).strip("_")
    out = out if out[:1].isalpha() else f"plant_{out}".rstrip("_")
    return f"{out}_plant" if out in ("null", "jac", "hess") else out


def definition_symbols(spec: Any, name: str, what: str) -> tuple[tuple[str, ...], ca.SX | None]:
    """Names, and the symbols when ``spec`` holds CasADi symbols (the expression form)."""
    if isinstance(spec, ca.SX):
        items = [spec[i] for i in range(spec.numel())]
    elif isinstance(spec, list | tuple) and spec and all(isinstance(s, ca.SX) for s in spec):
        items = [s[i] for s in spec for i in range(s.numel())]
    else:
        return check_names(spec, name, what=what), None
    for i, s in enumerate(items):
        if not s.is_symbolic():
            raise InvalidParameterError(f"{name}[{i}] must be a CasADi symbol, got {s}")
    names = check_names([s.name() for s in items], name, what=what)
    return names, ca.vertcat(*items)


def as_column(out: Any, size: int, what: str, plant: str) -> ca.SX:
    try:
        if isinstance(out, list | tuple):
            out = ca.vertcat(*out)
        elif isinstance(out, np.ndarray) and out.dtype == object:
            out = ca.vertcat(*out.ravel().tolist())
        col = ca.SX(out)
    except (NotImplementedError, TypeError, RuntimeError):
        raise InvalidParameterError(
            f"{what} of {plant!r} must give {size} CasADi SX expression(s), got "
            f"{type(out).__name__}: {str(out)[:200]}"
        ) from None
    if col.numel() != size:
        raise InvalidParameterError(
            f"{what} of {plant!r} must give {size} expression(s), got shape {col.shape}"
        )
    return ca.densify(ca.reshape(col, size, 1))


def parameter_definitions(parameters: Any) -> dict[str, Parameter]:
    if parameters is None:
        return {}
    if not isinstance(parameters, Mapping):
        raise InvalidParameterError(
            f"parameters must be a mapping of name to Parameter or float, got {parameters!r}"
        )
    out = {}
    for k, v in parameters.items():
        if not isinstance(k, str) or not k.strip():
            raise InvalidParameterError(f"parameter names must be non-empty strings, got {k!r}")
        out[k] = v if isinstance(v, Parameter) else Parameter(check_real(v, k))
    return out
