"""The exact inverse u = phi(y, y', ..., y^(n)) of a plant (eq 3.8, 3.13)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from .._validation import as_float_array
from ..exceptions import NotInvertibleError, NumericalError, ShapeError
from ._bracket import OUT_OF_REACH, ROOT_FOUND, UNDECIDED, BracketSolver, bracketable
from ._newton_replica import NewtonReplica
from ._pyfunc import python_function
from ._roots import (
    NEWTON_OPTIONS,
    ROOT_RTOL,
    SINGULAR_TOLERANCE,
    RestSolver,
    RootSearch,
    default_start,
    derivative_columns,
    in_range,
    screen,
    start_candidates,
)

if TYPE_CHECKING:
    from ._plant import Plant

__all__ = ["PlantInverse"]


class PlantInverse:
    """The exact inverse u = phi(y, y', ..., y^(n)) (eq 3.8, 3.13) of a :class:`Plant`.

    When f is affine in u (detected symbolically) phi is the solution of the linear
    system ``(df/du) u = -f(., u = 0)``, evaluated on the fast path (straight-line
    Python, about 1-3 µs) for one point and by CasADi for batches; its root is unique,
    so the plant's ``input_range`` has no branch to choose and is not applied.

    Otherwise phi is CasADi's Newton root-finder. For one point it starts from the
    previous call's solution, then from the equilibrium input at the point's outputs
    (:meth:`Plant.equilibrium`), then from a fixed list of other starts; for a batch
    every sample starts from the equilibrium input at its own outputs (so the result
    does not depend on earlier calls), then from the other starts. The first root
    inside the plant's ``input_range`` is taken, which picks the physical branch of an
    input that enters squared (u >= 0) or through a saturation.

    For one input with a finite ``input_range`` the root-finding inverse is first a
    bracketed search (:func:`~nimc_toolbox.plants.bracket_inverse`: a sign scan of f
    over the range, then safeguarded Newton inside the one cell where f changes sign),
    microseconds a call and independent of earlier calls; no sign change means the
    demand is out of the input's reach (NotInvertibleError at once, where the
    multi-start search took ~20 ms to fail). Only where the scan is undecided (several
    sign changes, a value that is not finite, a root touched but not crossed) does the
    multi-start search above run.

    Call it with a derivative array ``D`` of shape ``(q, n + 1)`` (one point) or
    ``(n_samples, q, n + 1)`` (a batch); it returns u of shape ``(q,)`` or
    ``(n_samples, q)``. It raises :class:`~nimc_toolbox.exceptions.NotInvertibleError`
    where df/du is singular (the authority |det df/du| / |det df/dy^(n)| is below
    ``SINGULAR_TOLERANCE**q``, e.g. the inverted pendulum at theta = ±pi/2), or where
    no input inside ``input_range`` solves f = 0.

    Parameters
    ----------
    plant : Plant
        The plant to invert (usually reached as :attr:`Plant.inverse`).

    Attributes
    ----------
    plant : Plant
        The inverted plant.
    function : casadi.Function
        ``(d, p) -> (u, authority)``. For the root-finding inverse this is the
        single-start form: Newton started from the equilibrium input found by Newton
        from the default start; calling the object adds the other starts and the range.
    affine : bool
        True when f is affine in u and phi is closed-form.
    threshold : float
        The authority below which a call raises
        :class:`~nimc_toolbox.exceptions.NotInvertibleError` (default
        ``SINGULAR_TOLERANCE**q``; :class:`~nimc_toolbox.controllers.ExactInverse` raises
        it relative to the plant's authority over its operating range).

    Raises
    ------
    NotInvertibleError
        If df/du is structurally singular (some outputs cannot be steered independently).
    """

    def __init__(self, plant: Plant) -> None:
        self.plant = plant
        f, u, p = plant.residual_expression, plant.input_symbol, plant.parameter_symbol
        levels = plant.derivative_symbols
        q = plant.n_outputs
        ju = ca.jacobian(f, u)
        self.threshold = SINGULAR_TOLERANCE**q
        if ca.sprank(ju) < q:
            raise NotInvertibleError(
                f"df/du of {plant.name} is structurally singular (inputs {list(plant.inputs)}): "
                "the authority |det df/du| / |det df/dy^(n)| is identically 0, below the "
                f"threshold {self.threshold:g} at every point; some outputs cannot be "
                "steered independently"
            )
        d = ca.vertcat(*levels)
        self._jacobian = ca.Function("dfdu", [d, u, p], [ca.densify(ju)])
        # singularity measure |det df/du| / |det df/dy^(n)|: the input's authority over
        # the highest derivative, relative to the inertia it has to move
        jtop = ca.jacobian(f, levels[-1])
        self.affine = not ca.depends_on(ju, u)
        """True when f is affine in u and phi is closed-form."""
        name = plant.casadi_name
        if self.affine:
            f0 = ca.substitute(f, u, ca.DM.zeros(q))
            ju0 = ca.substitute(ju, u, ca.DM.zeros(q))
            linear = -f0 / ju0 if q == 1 else ca.solve(ju0, -f0)
            measure = ca.fabs(ca.det(ju0)) / ca.fabs(ca.det(jtop))
            self.function = ca.Function(
                f"{name}_phi",
                [d, p],
                [ca.densify(linear), measure],
                ["d", "p"],
                ["u", "authority"],
            )
            self._fast = python_function(self.function)
            self._shape = (q, plant.order + 1)
            self._p_list = plant.p.tolist()
        else:
            g = ca.Function("g", [u, ca.vertcat(d, p)], [f])
            solver = ca.rootfinder(f"{name}_newton", "newton", g, NEWTON_OPTIONS)
            measure = ca.Function(
                "authority", [d, u, p], [ca.fabs(ca.det(ju)) / ca.fabs(ca.det(jtop))]
            )
            u0m, dm, pm = ca.MX.sym("u0", q), ca.MX.sym("d", d.numel()), ca.MX.sym("p", p.numel())
            dp = ca.vertcat(dm, pm)
            um = solver(u0m, dp)
            self._rootfinder = ca.Function(
                "phi_from", [u0m, dm, pm], [um, g(um, dp), measure(dm, um, pm)]
            )
            """CasADi's root-finder from a start: ``(u0, d, p) -> (u, f, authority)``."""
            self._newton: ca.Function | NewtonReplica = self._rootfinder
            if q == 1:  # the same iterates at a fraction of the cost (its own 1x1 solve)
                self._newton = NewtonReplica(
                    plant.residual_function, self._rootfinder, q, NEWTON_OPTIONS["max_iter"]
                )
            self._screen = screen(f, u, [u, d, p])
            self._rest = RestSolver(plant)
            start = ca.DM(default_start(plant.input_range))
            if self._rest.problem is None:
                start = self._rest.solver(start, ca.vertcat(dm[:q], pm))
            u_single = solver(start, dp)
            self.function = ca.Function(
                f"{name}_phi",
                [dm, pm],
                [u_single, measure(dm, u_single, pm)],
                ["d", "p"],
                ["u", "authority"],
            )
            self._fast = None
            self._last: np.ndarray | None = None
            self.bracket = BracketSolver(plant) if bracketable(plant) else None
            """The bracketed scalar search (one input, finite range), else None."""

    def __call__(self, D: ArrayLike) -> np.ndarray:
        """Compute u = phi(D) for one derivative array or a batch.

        Parameters
        ----------
        D : array_like of shape (q, n + 1) or (n_samples, q, n + 1)
            Derivative array(s): row j is (y_j, y_j', ..., y_j^(n)).

        Returns
        -------
        numpy.ndarray of shape (q,) or (n_samples, q)

        Raises
        ------
        NotInvertibleError
            Where df/du is singular or (root-finding inverse) no input inside the plant's
            ``input_range`` solves f = 0.
        ShapeError, NonFiniteError
            For a ``D`` of the wrong shape or not finite.
        """
        plant = self.plant
        if not self.affine:
            return self._solve(D)
        if (
            self._fast is not None
            and isinstance(D, np.ndarray)
            and D.shape == self._shape
            and D.dtype == np.float64
        ):  # the loop's path: one point, already an array; finiteness is checked below
            try:
                u, (authority,) = self._fast(D.T.ravel().tolist(), self._p_list)
            except NumericalError:
                u, authority = [math.nan], 0.0
            if authority >= self.threshold and all(map(math.isfinite, u)):
                return np.array(u)
        cols, single = derivative_columns(plant, D)
        p = plant.p
        fast = None
        if single:
            try:
                fast = self._fast(cols[:, 0].tolist(), p.tolist())
            except NumericalError:  # CasADi below returns the inf/NaN and the authority
                pass
        if fast is not None:
            u, authority = np.array(fast[0]), np.array(fast[1])
        else:
            u, authority = self.function(cols, p)
            u, authority = np.asarray(u).T, np.asarray(authority).ravel()
            u = u[0] if single else u
        self._check(D, u.reshape(authority.size, -1), authority)
        return u

    def _solve(self, D: ArrayLike) -> np.ndarray:
        """The root-finding inverse (see the class docstring for the starts)."""
        plant = self.plant
        cols, single = derivative_columns(plant, D)
        p = plant.p
        bracket = getattr(self, "bracket", None)
        if bracket is not None:
            if single:
                u, authority, status = bracket(cols[:, 0], p)
                if status != UNDECIDED:
                    found = np.array([u])
                    if status != ROOT_FOUND or not authority >= self.threshold:
                        self._bracket_check(D, [status], [authority], found[None, :])
                    self._last = found
                    return found.copy()
            else:
                return self._bracket_batch(D, cols)
        if single and self._last is not None:
            u = self._warm(cols, p)
            if u is not None:
                return u
        search = self.search(
            cols, self._last[:, None] if single and self._last is not None else None
        )
        if not search.done.all():
            bad = int(search.todo()[0])
            self._raise_unsolved(D, search, bad, bad)
        self._last = search.U[:, -1].copy()
        return search.U[:, 0].copy() if single else search.U.T.copy()

    def _bracket_batch(self, D: ArrayLike, cols: np.ndarray) -> np.ndarray:
        """A batch on the bracketed search; undecided columns by the multi-start search."""
        U, A, S = self.bracket.batch(cols, self.plant.p)
        U, A = U[:, None], A.copy()
        undecided = np.flatnonzero(S == UNDECIDED)
        if undecided.size:
            search = self.search(cols[:, undecided])
            done = search.done
            U[undecided[done], 0] = search.U[0, done]
            A[undecided[done]] = self.threshold  # the search checked its authority
            S[undecided[done]] = ROOT_FOUND
            if not done.all():  # the search's own error, at its first failing sample
                first = int(undecided[np.flatnonzero(~done)[0]])
                if not (S[:first] == OUT_OF_REACH).any():
                    self._raise_unsolved(D, search, int(np.flatnonzero(~done)[0]), first)
        self._bracket_check(D, S, A, U)
        self._last = U[-1].copy()
        return U.copy()

    def _bracket_check(self, D: ArrayLike, status, authority, U: np.ndarray) -> None:
        """Raise at the first sample out of reach or of too little authority."""
        status = np.asarray(status)
        authority = np.asarray(authority, dtype=float)
        bad = (status == OUT_OF_REACH) | ~(authority >= self.threshold)
        if not bad.any():
            return
        k = int(np.flatnonzero(bad)[0])
        plant = self.plant
        rows = np.asarray(D, dtype=float).reshape(-1, 1, plant.order + 1)
        if status[k] != OUT_OF_REACH:
            self._raise_singular(rows, k, float(authority[k]), U[k])
        (lo, hi), u_end = plant.input_range[0], float(U[k, 0])
        raise NotInvertibleError(
            f"{plant.name}: no input {list(plant.inputs)} in input_range "
            f"{list(plant.input_range)} solves f = 0 at D = {rows[k].tolist()} (sample "
            f"{k}): f keeps one sign over [{lo:g}, {hi:g}] (a scan of "
            f"{self.bracket.cells + 1} points), so the demand is beyond the input's "
            f"reach; |f| is smallest at u = {u_end:g}"
        )

    @property
    def last_root(self) -> np.ndarray | None:
        """The root a single call starts from (the previous call's; None before any).

        Settable (a copy is kept): :func:`~nimc_toolbox.plants.inverse_agrees` sets it
        where a Python run would have left it. Always None for the affine inverse.
        """
        last = getattr(self, "_last", None)
        return None if last is None else last.copy()

    @last_root.setter
    def last_root(self, value: np.ndarray | None) -> None:
        if not self.affine:
            self._last = None if value is None else np.array(value, dtype=float).ravel()

    def newton_from(self, starts: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, ...]:
        """CasADi's Newton (the single call's) from ``starts``, column by column.

        Parameters
        ----------
        starts : numpy.ndarray of shape (q, m)
        cols : numpy.ndarray of shape (q (n + 1), m)
            Derivative arrays as columns (level-major).

        Returns
        -------
        (u, f, authority) : numpy.ndarray of shapes (q, m), (q, m), (m,)
        """
        m = cols.shape[1]
        q = self.plant.n_outputs
        us, fs, auth = self._newton.map(m)(starts, cols, self.plant.p)
        return (
            np.asarray(us).reshape(q, m),
            np.asarray(fs).reshape(q, m),
            np.asarray(auth).ravel(),
        )

    def search(self, cols: np.ndarray, last: np.ndarray | None = None) -> RootSearch:
        """The multi-start search of the root-finding inverse, column by column.

        Parameters
        ----------
        cols : numpy.ndarray of shape (q (n + 1), m)
            Derivative arrays as columns (level-major).
        last : numpy.ndarray of shape (q, m), optional
            A first start per column (a single call's previous root).

        Returns
        -------
        RootSearch
            Its ``done`` and ``U``: the first good root of every column, from ``last``,
            then the steady input at the column's outputs, then the start candidates.
        """
        q = self.plant.n_outputs
        p, ranges = self.plant.p, self.plant.input_range
        search = RootSearch(self._newton, self._screen, [cols], [p], ranges, self.threshold)
        if last is not None:
            search.attempt(last, np.arange(cols.shape[1]))
        idx = search.todo()
        if idx.size and self._rest.problem is None:
            rest = self._rest.search(cols[:q, idx], p, start_candidates(ranges), ranges)
            search.attempt(rest.U[:, rest.done], idx[rest.done])
        for s in start_candidates(ranges):
            idx = search.todo()
            if idx.size == 0:
                break
            search.attempt(np.tile(s[:, None], (1, idx.size)), idx)
        return search

    def _warm(self, cols: np.ndarray, p: np.ndarray) -> np.ndarray | None:
        """One point from the last solution: the loop's path (one CasADi call)."""
        us, fs, auth = self._newton(self._last, cols, p)
        u, f = np.asarray(us).ravel(), np.asarray(fs).ravel()
        auth = np.asarray(auth).ravel()[0]
        scale = max(float(np.abs(cols).max()), float(np.abs(u).max()))
        if (
            np.isfinite(u).all()
            and float(np.abs(f).max()) <= ROOT_RTOL * (1.0 + scale)
            and float(auth) >= self.threshold
            and in_range(u[:, None], self.plant.input_range)[0]
        ):
            self._last = u
            return u.copy()
        return None

    def _check(self, D: ArrayLike, u: np.ndarray, authority: np.ndarray) -> None:
        """Raise at the first sample whose u is not finite or whose authority is too low."""
        ok = np.isfinite(u).all(axis=1) & (authority >= self.threshold)
        if not ok.all():
            bad = int(np.flatnonzero(~ok)[0])
            self._raise_singular(np.asarray(D, dtype=float), bad, float(authority[bad]), u[bad])

    def jacobian(self, D: ArrayLike, u: ArrayLike) -> np.ndarray:
        """df/du at one point (the matrix of eq 3.10).

        Parameters
        ----------
        D : array_like of shape (q, n + 1)
            Derivative array of the outputs, [y, y', ..., y^(n)] per row.
        u : array_like of shape (q,)
            The input.

        Returns
        -------
        numpy.ndarray of shape (q, q)

        Raises
        ------
        ShapeError
            If ``D`` is a batch or ``u`` has the wrong shape.
        """
        cols, single = derivative_columns(self.plant, D)
        if not single:
            raise ShapeError("jacobian takes one derivative array of shape (q, n + 1)")
        u = as_float_array(u, "u", shape=(self.plant.n_outputs,))
        return np.asarray(self._jacobian(cols, u, self.plant.p))

    def _raise_unsolved(self, D: ArrayLike, search: RootSearch, k: int, sample: int) -> None:
        """The error of the search's column ``k`` that failed, at the batch's ``sample``."""
        plant = self.plant
        rows = np.asarray(D, dtype=float).reshape(-1, plant.n_outputs, plant.order + 1)
        if search.singular[k] is not None:
            u_bad, authority = search.singular[k]
            self._raise_singular(rows, sample, authority, u_bad)
        raise NotInvertibleError(
            f"{plant.name}: no input {list(plant.inputs)} in input_range "
            f"{list(plant.input_range)} solves f = 0 at D = {rows[sample].tolist()} "
            f"(sample {sample}): {search.report(k)}"
        )

    def _raise_singular(self, D: np.ndarray, bad: int, authority: float, u: np.ndarray) -> None:
        plant = self.plant
        rows = D.reshape(-1, plant.n_outputs, plant.order + 1)
        default = SINGULAR_TOLERANCE**plant.n_outputs
        origin = (
            f" = SINGULAR_TOLERANCE**{plant.n_outputs}"
            if self.threshold == default
            else ", the loss-of-authority threshold"
        )
        measure = (
            f"the authority |det df/du| / |det df/dy^(n)| = {authority:.3g} (threshold "
            f"{self.threshold:g}{origin})"
        )
        if authority >= self.threshold:  # regular, but the residual is not finite there
            raise NotInvertibleError(
                f"u = phi(D) of {plant.name} is not finite at D = {rows[bad].tolist()} "
                f"(sample {bad}): u = {u.tolist()}, {measure}; the residual is not defined "
                "there"
            )
        raise NotInvertibleError(
            f"df/du of {plant.name} is singular at D = {rows[bad].tolist()} "
            f"(sample {bad}): {measure} is below the threshold, so the inputs "
            f"{list(plant.inputs)} have no authority over the highest derivative there and "
            "no finite input produces it (§3.3)"
        )
