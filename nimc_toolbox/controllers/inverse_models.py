"""Inverse models (the controller C of Fig. 3.4): the exact one derived from a CasADi plant."""

from __future__ import annotations

import numpy as np

from ..plants import Plant

__all__ = ["ExactInverse"]


class ExactInverse:
    """The plant's exact inverse u = phi(y, y', ..., y^(n)) as an :class:`InverseModel`.

    Parameters
    ----------
    plant : Plant
        The model the inverse is derived from. Use a plant with other parameters than
        the simulated one to study mismatch (the controller *designed* for one plant,
        run on another).
    scale : float, default 1.0
        Multiplies the inverse's output: ``scale < 1`` under-estimates the input the
        plant needs, ``scale > 1`` over-estimates it (the rho of eq 3.26's inner loop).
    """

    def __init__(self, plant: Plant, scale: float = 1.0) -> None:
        self.plant = plant
        self.scale = float(scale)
        self.n_outputs = plant.n_outputs
        self.order = plant.order
        self._phi = plant.inverse()

    def __call__(self, D: np.ndarray) -> np.ndarray:
        u = self._phi(D)
        return u * self.scale if self.scale != 1.0 else u

    def __repr__(self) -> str:
        extra = f", scale={self.scale:g}" if self.scale != 1.0 else ""
        return f"ExactInverse({self.plant.name}, {self.plant.values}{extra})"
