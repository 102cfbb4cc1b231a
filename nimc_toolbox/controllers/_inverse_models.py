"""Inverse models (the controller C of Fig. 3.4): the exact one derived from a CasADi plant."""

from __future__ import annotations

import copy
import itertools
import math
import weakref
from typing import Any

import casadi as ca
import numpy as np

from .._validation import check_finite_scalar
from ..exceptions import InvalidParameterError, NotCompilableError, NotInvertibleError
from ..filters import NumberedBlock
from ..plants import (
    ROOT_FOUND,
    Plant,
    PlantInverse,
    StateSpacePlant,
    bracket_check,
    inverse_agrees,
    newton_inverse,
)
from ._inverse_template import affine_inverse_block, affine_inverse_function
from ._state_inverse import StateInverse

__all__ = ["RELATIVE_AUTHORITY", "ExactInverse", "nominal_authority"]

RELATIVE_AUTHORITY = 1e-3
"""Default loss-of-authority threshold, relative to the plant's authority over its
operating range (:func:`nominal_authority`)."""


def nominal_authority(plant: Plant, inverse: PlantInverse) -> float:
    """The largest authority |det df/du| / |det df/dy^(n)| at rest over the operating range.

    Evaluated with all derivatives zero at the low end, the middle and the high end of
    every output's ``operating_range`` (points where no equilibrium exists are skipped).

    Parameters
    ----------
    plant : Plant
        The plant.
    inverse : PlantInverse
        Its exact inverse, whose ``function`` gives the authority.

    Returns
    -------
    float
        0.0 when the inputs have no authority at any of those points.
    """
    lo, hi = np.array(plant.operating_range, dtype=float).T
    best = 0.0
    for level in (lo, 0.5 * (lo + hi), hi):
        D = np.zeros((plant.n_outputs, plant.order + 1))
        D[:, 0] = level
        d = D.T.reshape(-1, 1)
        try:
            _, authority = inverse.function(d, plant.p)
        except RuntimeError:  # e.g. no root of a non-affine residual there
            continue
        value = float(np.asarray(authority).ravel()[0])
        if math.isfinite(value):
            best = max(best, value)
    return best


_FUNCTIONS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
"""Each :class:`ExactInverse`'s last :meth:`~ExactInverse.casadi_function`, with what it
was built from (kept beside the inverse, not in it: copies and pickles stay as they were)."""


class ExactInverse:
    """The plant's exact inverse u = phi(y, y', ..., y^(n)) as an :class:`InverseModel`.

    For a :class:`~nimc_toolbox.plants.StateSpacePlant` it returns a
    :class:`~nimc_toolbox.controllers.StateInverse` (u from the state and y^(r), refused
    for a non-minimum-phase plant).

    Parameters
    ----------
    plant : Plant
        The model the inverse is derived from. Use a plant with other parameters than
        the simulated one to study mismatch (the controller *designed* for one plant,
        run on another).
    scale : float, default 1.0
        Multiplies the inverse's output: ``scale < 1`` under-estimates the input the
        plant needs, ``scale > 1`` over-estimates it (the rho of eq 3.26's inner loop).
    authority_threshold : float, optional
        Where the inputs' authority |det df/du| / |det df/dy^(n)| falls below it, the
        inverse raises :class:`~nimc_toolbox.exceptions.NotInvertibleError` instead of
        commanding an input that grows like 1/authority (a run then ends there, with the
        time and the point recorded). Default ``RELATIVE_AUTHORITY`` (1e-3) times the
        plant's :func:`nominal_authority`, and never below the plant inverse's own
        singularity threshold.

    Attributes
    ----------
    threshold : float
        The authority threshold in use.
    """

    def __new__(
        cls,
        plant: Plant | None = None,
        scale: float = 1.0,
        *,
        authority_threshold: float | None = None,
    ) -> ExactInverse:
        """A :class:`StateInverse` for a state-space plant (it is evaluated on a state)."""
        if cls is ExactInverse and isinstance(plant, StateSpacePlant):
            inverse = StateInverse(plant, scale, authority_threshold=authority_threshold)
            return inverse  # type: ignore[return-value]
        return super().__new__(cls)

    def __init__(
        self, plant: Plant, scale: float = 1.0, *, authority_threshold: float | None = None
    ) -> None:
        if not isinstance(plant, Plant):
            raise InvalidParameterError(f"plant must be a Plant, got {type(plant).__name__}")
        self.plant = plant
        self.scale = check_finite_scalar(scale, "scale")
        if self.scale == 0.0:
            raise InvalidParameterError("scale must be non-zero, got 0.0")
        self.n_outputs = plant.n_outputs
        self.order = plant.order
        self._phi = PlantInverse(plant)
        floor = self._phi.threshold
        if authority_threshold is None:
            nominal = nominal_authority(plant, self._phi)
            self.threshold = max(floor, RELATIVE_AUTHORITY * nominal)
        else:
            value = check_finite_scalar(authority_threshold, "authority_threshold")
            if value < 0:
                raise InvalidParameterError(f"authority_threshold must be >= 0, got {value!r}")
            self.threshold = max(floor, value)
        self._phi.threshold = self.threshold

    @property
    def operating_range(self) -> tuple[tuple[float, float], ...]:
        """The plant's operating range, one (low, high) per output."""
        return self.plant.operating_range

    def __call__(self, D: np.ndarray) -> np.ndarray:
        """Compute the input u = scale * phi(D) for one derivative array.

        Parameters
        ----------
        D : numpy.ndarray of shape (q, n + 1)
            Row j is (y_j, y_j', ..., y_j^(n)).

        Returns
        -------
        numpy.ndarray of shape (q,)

        Raises
        ------
        NotInvertibleError
            Where the inputs' authority is below :attr:`threshold`, or no input inside
            the plant's ``input_range`` solves the residual.
        """
        u = self._phi(D)
        return u * self.scale if self.scale != 1.0 else u

    def __deepcopy__(self, memo: dict) -> ExactInverse:
        # the plant is shared, not copied (read-only, as StateFuzzyInverse's): copying a
        # controller (simulate's integrator check keeps one) then costs no model copy
        memo.setdefault(id(self.plant), self.plant)
        other = object.__new__(type(self))
        memo[id(self)] = other
        for key, value in self.__dict__.items():
            setattr(other, key, copy.deepcopy(value, memo))
        return other

    def casadi_function(self) -> ca.Function:
        """The inverse as a CasADi function (the compiled loop, C export).

        Returns
        -------
        casadi.Function
            ``exact_inverse(D) -> (u, fault)``: D of shape (q, n + 1), u (q,), fault 1
            where the call would raise :class:`~nimc_toolbox.exceptions.NotInvertibleError`
            (authority below :attr:`threshold`, or a non-finite input), else 0. For a
            plant that is not affine in u it is ``exact_inverse(D, root_prev) -> (u,
            fault, root)``: a fixed number of Newton iterations in SX started from the
            previous root (:func:`~nimc_toolbox.plants.newton_inverse`), fault 1 also
            where they found no accepted root, ``root`` the unscaled root (``root_prev``
            where there is none, as the Python path keeps its last root); a run on it
            is checked afterwards against the Python path's root-finder
            (:meth:`compiled_check`).
        """
        # one function per value of what it is built from (the plant, its parameters,
        # the threshold and scale): a loop builds its step every run
        plant, phi = self.plant, self._phi
        key = (np.asarray(plant.p, dtype=float).tobytes(), float(self.threshold), self.scale)
        hit = _FUNCTIONS.get(self)
        if hit is not None and hit[0] is plant and hit[1] is phi and hit[2] == key:
            return hit[3]
        fn = self._build_casadi_function()
        _FUNCTIONS[self] = (plant, phi, key, fn)  # dropped with the inverse
        return fn

    def casadi_block(self) -> ca.Function | NumberedBlock:
        """The inverse for a compiled step: numbers apart where the plant is affine in u.

        Returns
        -------
        NumberedBlock or casadi.Function
            For a plant affine in u, :meth:`casadi_function` as a
            :class:`~nimc_toolbox.filters.NumberedBlock` (one template per plant
            structure with (p, threshold[, scale]) as its input; the constant form is
            built only where it is asked for); otherwise :meth:`casadi_function`.
        """
        if not self._phi.affine:
            return self.casadi_function()
        return affine_inverse_block(
            self.plant, self._phi, self.threshold, self.scale, self.casadi_function
        )

    def _build_casadi_function(self) -> ca.Function:
        """:meth:`casadi_function` built anew."""
        if self._phi.affine:  # one template per plant structure, numbers as its input
            return affine_inverse_function(self.plant, self._phi, self.threshold, self.scale)
        q, n = self.n_outputs, self.order
        D = ca.SX.sym("D", q, n + 1)
        p = ca.DM(self.plant.p)
        if self._phi.affine:
            u, authority = self._phi.function(ca.vec(D), p)
            bad = ca.logic_not(authority >= self.threshold)
            inputs, names = [D], ["D"]
        elif self._phi.bracket is not None:  # one input, finite range: no warm start
            start = ca.SX.sym("root_prev", q)
            u, authority, status = self._phi.bracket.function(ca.vec(D), p)
            accepted = status == ROOT_FOUND
            bad = ca.logic_not(ca.logic_and(accepted, authority >= self.threshold))
            inputs, names = [D, start], ["D", "root_prev"]
        else:
            start = ca.SX.sym("root_prev", q)
            u, authority, accepted = newton_inverse(self.plant)(ca.vec(D), start, p)
            bad = ca.logic_not(ca.logic_and(accepted, authority >= self.threshold))
            inputs, names = [D, start], ["D", "root_prev"]
        root = u
        if self.scale != 1.0:
            u = u * self.scale
        for j in range(q):
            bad = ca.logic_or(bad, ca.logic_not(ca.fabs(u[j]) < ca.inf))
        outputs, out_names = [u, ca.if_else(bad, 1, 0)], ["u", "fault"]
        if not self._phi.affine:
            outputs.append(ca.if_else(bad, start, root))
            out_names.append("root")
        return ca.Function("exact_inverse", inputs, outputs, names, out_names)

    def compiled_start(self) -> np.ndarray:
        """The root the unrolled Newton inverse starts a run from: the Python path's.

        Returns
        -------
        numpy.ndarray of shape (q,)
            The last root the Python inverse found (where a Python run starts), else
            zeros (the unrolled inverse then starts from the steady input).
        """
        last = self._phi.last_root
        return np.zeros(self.n_outputs) if last is None else last

    def compiled_check(self, signals: dict[str, np.ndarray], last: int, cause: str) -> str | None:
        """Why a compiled run on the unrolled Newton inverse is not the Python path's run.

        Parameters
        ----------
        signals : dict
            The run's recorded signals (``features`` (m, q, n + 1), ``u_command`` (m,
            q) and the step's helper ``inverse_lost`` (m,), which is removed).
        last : int
            The last sample the run kept.
        cause : str
            Why it stopped ("" if it did not).

        Returns
        -------
        str or None
            None where every sample's root is the one the Python path's root-finder
            takes (:func:`~nimc_toolbox.plants.inverse_agrees`; the affine inverse is
            always None) and, saturating under ``u_limit``, the Python path finds no
            input at every sample where the compiled step found none; else the
            reason, and the run is replayed on the Python path (which also decides a
            compiled fault of the inverse: its search has more starts).
        """
        lost_signal = signals.pop("inverse_lost", None)
        if self._phi.affine:
            return None
        if self._phi.bracket is not None:
            return bracket_check(self._phi, signals, last, cause, self.scale, lost_signal)
        if cause.startswith("NotInvertibleError"):
            return f"the unrolled Newton inverse found no root at sample {last + 1}"
        if last == 0:
            return None
        D = np.asarray(signals["features"], dtype=float)[:last]
        command = np.asarray(signals["u_command"], dtype=float)[:last]
        lost = None if lost_signal is None else np.asarray(lost_signal)[:last].ravel() != 0
        bad, _ = inverse_agrees(self._phi, D, command / self.scale, lost)
        if bad is not None:
            return f"the unrolled Newton inverse left the root-finder's root at sample {bad}"
        return None

    @property
    def affine(self) -> bool:
        """Whether the plant is affine in u: a closed-form inverse, no root search."""
        return bool(self._phi.affine)

    def limit_corners(self, low: np.ndarray, high: np.ndarray) -> list[np.ndarray]:
        """The corners of the input box: ``[low, high]`` within the plant's ``input_range``.

        Parameters
        ----------
        low, high : numpy.ndarray of shape (q,)
            The controller's magnitude limits (``-inf`` / ``inf`` where unbounded).

        Returns
        -------
        list of numpy.ndarray of shape (q,)
            Every combination of each input's finite bounds; empty when some input has
            none (then it cannot saturate).
        """
        sides = []
        for lo, hi, (r_lo, r_hi) in zip(low, high, self.plant.input_range, strict=True):
            ends = [float(b) for b in (max(lo, r_lo), min(hi, r_hi)) if math.isfinite(b)]
            if not ends:
                return []
            sides.append(sorted(set(ends)))
        return [np.array(c, dtype=float) for c in itertools.product(*sides)]

    def limited_input(self, D: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
        """The limit corner that comes nearest to giving D, where the inverse has no input.

        Used by :class:`~nimc_toolbox.controllers.NIMC` under a magnitude ``u_limit``:
        where the authority is lost (or no root lies inside ``input_range``) the input
        saturates at the corner u of :meth:`limit_corners` with the smallest residual
        ||f(D, u)|| (the first corner on ties), instead of ending the run. The value is
        unscaled (``scale`` is a model of the error in the input's need, and a limit is
        a limit).

        Parameters
        ----------
        D : numpy.ndarray of shape (q, n + 1)
        low, high : numpy.ndarray of shape (q,)

        Returns
        -------
        numpy.ndarray of shape (q,)

        Raises
        ------
        NotInvertibleError
            When some input has no finite limit, or no corner gives a finite residual.
        """
        corners = self.limit_corners(low, high)
        best, value = None, math.inf
        cols = np.asarray(D, dtype=float).T.reshape(-1, 1)
        for c in corners:
            f = np.asarray(self.plant.residual_function(cols, c, self.plant.p), dtype=float)
            norm = float(np.linalg.norm(f))
            if norm < value:  # NaN never wins
                best, value = c, norm
        if best is None:
            raise NotInvertibleError(
                f"{self.plant.name}: no input at D = {np.asarray(D).tolist()} and no finite "
                "limit to saturate at"
            )
        return best.copy()

    def casadi_limited_function(self, low: np.ndarray, high: np.ndarray) -> ca.Function:
        """:meth:`casadi_function` that saturates where the authority is lost.

        Parameters
        ----------
        low, high : numpy.ndarray of shape (q,)
            The controller's magnitude limits.

        Returns
        -------
        casadi.Function
            ``exact_inverse_limited(D) -> (u, fault, lost)``: where
            :meth:`casadi_function` faults, u is :meth:`limited_input`'s corner and
            ``lost`` is 1 (fault 1 only where no corner has a finite residual).

        Raises
        ------
        NotCompilableError
            As :meth:`casadi_function`, or when some input has no finite limit.
        """
        base = self.casadi_function()
        corners = self.limit_corners(low, high)
        if not corners:
            raise NotCompilableError(
                "an input without a finite limit cannot saturate; the NIMC keeps its "
                "loss-of-authority fault"
            )
        q, n = self.n_outputs, self.order
        D = ca.SX.sym("D", q, n + 1)
        inputs, names = [D], ["D"]
        if base.n_in() == 2:  # the unrolled Newton: started from the previous root
            inputs, names = [D, ca.SX.sym("root_prev", q)], ["D", "root_prev"]
        u, bad, *root = base(*inputs)
        d = ca.vec(D)
        p = ca.DM(self.plant.p)
        best: Any = ca.DM(corners[0])
        value: Any = ca.DM(math.inf)
        for c in corners:  # the first corner of smallest residual; NaN never wins
            norm = ca.norm_2(self.plant.residual_function(d, ca.DM(c), p))
            take = norm < value
            best = ca.if_else(take, ca.DM(c), best)
            value = ca.if_else(take, norm, value)
        none = ca.logic_not(value - value == 0)
        return ca.Function(
            "exact_inverse_limited",
            inputs,
            [ca.if_else(bad, best, u), ca.if_else(ca.logic_and(bad, none), 1, 0), bad, *root],
            names,
            ["u", "fault", "lost"] + (["root"] if root else []),
        )

    def __repr__(self) -> str:
        extra = f", scale={self.scale:g}" if self.scale != 1.0 else ""
        return f"ExactInverse({self.plant.name}, {self.plant.values}{extra})"
