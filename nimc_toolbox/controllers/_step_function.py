"""A controller's step as one CasADi function: what the compiled loop and C export use.

A :class:`~nimc_toolbox.controllers._protocols.Compilable` controller, after
``reset(dt, y0)``, returns a :class:`StepFunction` from ``casadi_step()``:

    step(x, r, y) -> (x_next, u, signals, fault)

with x the controller's whole state as one vector (starting at :attr:`StepFunction.x0`,
the state ``reset`` left), r = r_k, y = y_{k-1} (the runner's timing), u = u_k, the
recorded signals flattened into one vector (layout in :attr:`StepFunction.signals`) and
a fault code (0: none; i >= 1: :attr:`StepFunction.faults` ``[i - 1]``, e.g. the
inverse lost its authority), which the runner turns into the end of the run exactly
where the Python path raises. A step with state the controller keeps after a run (the
adapted inverse of an adaptive NIMC) has a :attr:`StepFunction.finish` hook that the
runner calls with the final state.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ..exceptions import InvalidParameterError
from ._step_numbers import Deferred, DeferredFunction, ParametricStep

__all__ = [
    "RLSBlock",
    "SignalSlot",
    "StagedStep",
    "StepFunction",
    "flatten_rows",
    "if_fault",
    "split_state",
]


@dataclass(frozen=True)
class SignalSlot:
    """Where one recorded signal sits in the signals vector.

    Attributes
    ----------
    name : str
        The key of the controller's ``signals()`` mapping.
    shape : tuple of int
        Its shape per step (``()`` for a scalar); stored row-major.
    dtype : str, default "float"
        "float", "bool" (stored as 0.0 / 1.0) or "int" (stored as a float, rounded).
    """

    name: str
    shape: tuple[int, ...]
    dtype: str = "float"

    @property
    def size(self) -> int:
        """Number of entries per step."""
        return math.prod(self.shape)


@dataclass(frozen=True)
class RLSBlock:
    """One RLS-adapted FBF model of a :class:`StagedStep`: where its parts are.

    Attributes
    ----------
    n_params : int
        L, the model's rules (entries of theta and of p).
    forgetting : float
        The forgetting factor lam, 0 < lam <= 1.
    max_trace : float
        The wind-up limit on trace(Q) (inf: none).
    theta_at, counts_at : int
        Offsets of theta (L entries) and of (n_updates, n_windup) in the staged state.
    request_at : int
        Offset of (flag, target, p (L entries)) in the request vector: the update runs
        where flag is not 0.
    cov_at : int
        Offset of its covariance (L x L, column by column) in the covariance vector,
        and ``full_at`` in the full state.
    full_at : int
    """

    n_params: int
    forgetting: float
    max_trace: float
    theta_at: int
    counts_at: int
    request_at: int
    cov_at: int
    full_at: int

    @property
    def windup(self) -> bool:
        """Whether the constant-trace safeguard can act (lam < 1 and a finite limit)."""
        return self.forgetting < 1.0 and bool(np.isfinite(self.max_trace))


@dataclass(frozen=True)
class StagedStep:
    """The same step with the RLS updates outside CasADi, done in place on the covariances.

    A step whose state holds L x L covariances (the adaptive NIMC) costs little only if
    nothing copies them: C code updates them in place between two CasADi functions,

        pre(xs, r, y) -> (xs_mid, request, aux)
        rls in place on the covariances and on theta, counts in xs_mid (per block)
        post(xs_mid, aux, r, y, rls_fault) -> (xs_next, u, signals, fault)

    with xs the step's state without the covariances and rls_fault 1 where an update
    broke down (p^T Q p negative or not finite; that block is left unchanged). The C
    export and the C loop of ``simulate`` use it; the CasADi function of
    :class:`StepFunction` computes the same with CasADi's matrix operations.

    Attributes
    ----------
    pre, post : casadi.Function
    blocks : tuple of RLSBlock
    kept : numpy.ndarray of int
        Indices of the full state's entries that form xs, in order.
    """

    pre: ca.Function
    post: ca.Function
    blocks: tuple[RLSBlock, ...]
    kept: np.ndarray

    @property
    def n_small(self) -> int:
        """Entries of xs."""
        return int(self.kept.size)

    @property
    def n_cov(self) -> int:
        """Entries of the covariance vector (every block's L x L)."""
        return sum(b.n_params**2 for b in self.blocks)

    def split(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A full state as (xs, covariance vector).

        Parameters
        ----------
        x : numpy.ndarray of shape (n_small + n_cov,)
            The full state (the :class:`StepFunction`'s layout).

        Returns
        -------
        xs : numpy.ndarray of shape (n_small,)
        cov : numpy.ndarray of shape (n_cov,)
            Every block's covariance, column by column, in block order.
        """
        x = np.asarray(x, dtype=float)
        cov = np.concatenate(
            [x[b.full_at : b.full_at + b.n_params**2] for b in self.blocks] or [np.zeros(0)]
        )
        return x[self.kept].copy(), cov

    def join(self, xs: np.ndarray, cov: np.ndarray) -> np.ndarray:
        """(xs, covariance vector) as the full state: :meth:`split` undone.

        Parameters
        ----------
        xs : numpy.ndarray of shape (n_small,)
        cov : numpy.ndarray of shape (n_cov,)

        Returns
        -------
        numpy.ndarray of shape (n_small + n_cov,)
        """
        x = np.empty(self.n_small + self.n_cov)
        x[self.kept] = xs
        for b in self.blocks:
            L2 = b.n_params**2
            x[b.full_at : b.full_at + L2] = cov[b.cov_at : b.cov_at + L2]
        return x


@dataclass(frozen=True)
class StepFunction:
    """One sample of a controller as a CasADi function (see the module docstring).

    Attributes
    ----------
    function : casadi.Function
        ``(x, r, y) -> (x_next, u, signals, fault)`` with shapes (n_states,), (q,), (q,)
        -> (n_states,), (q,), (n_signals,), (1,). It may be given as a
        :class:`~nimc_toolbox.controllers._step_numbers.Deferred` (built on first
        read; :attr:`parametric`, a :class:`~nimc_toolbox.controllers.ParametricStep`,
        is then the same step with its numbers as an input: what the compiled loop
        of ``simulate`` runs, one function per structure).
    x0 : numpy.ndarray of shape (n_states,)
        The state after ``reset``.
    signals : tuple of SignalSlot
        Layout of the signals vector.
    faults : tuple of str
        Message of each fault code, code 1 first; ``{name}`` fields are filled with
        that sample's signals (:meth:`fault_message`).
    finish : callable, optional
        ``finish(x_final, signals)``, called by the compiled loop after the run with the
        state after the last recorded sample (``x0`` if none) and the recorded signals
        (a dict it may edit, e.g. remove its own helper signals): it writes the state
        back into the controller (the adaptive NIMC's :attr:`adapted_inverse` and the
        law's events). None: nothing to write back.
    expand : bool, default True
        Whether the compiled loop may expand the step to SX. False for steps whose
        matrix operations are cheaper as MX loops than as straight-line scalar code
        (the RLS update of an L x L covariance: L^2 scalar operations per sample).
    staged : StagedStep, optional
        The same step with its RLS updates in place (the C export and the C loop use it).
    state_names : tuple of str, optional
        One name per state entry, as format strings of the channel names
        (``"v_prev.{y[0]}"``, ``"u_prev.{u[1]}"``: :meth:`state_labels` fills them);
        empty: unnamed.
    data : numpy.ndarray of shape (n_rows, m), optional
        A known sequence the step reads: ``function`` then takes a fourth input w (m,),
        row k - 1 at sample k (the identification's input noise). Only the compiled
        loop of ``simulate`` runs such a step (a run longer than n_rows samples runs on
        the Python path, where the controller raises as it would there); the C export
        and python-control refuse it.
    check : callable, optional
        ``check(signals, last, cause) -> str | None``, called by ``simulate``'s compiled
        loop after the run (before ``finish``): a reason where the compiled run is not
        the Python path's (e.g. the unrolled Newton inverse of a non-affine plant,
        :meth:`ExactInverse.compiled_check
        <nimc_toolbox.controllers.ExactInverse.compiled_check>`); the run is then
        replayed on the Python path. None: nothing to check.
    """

    function: ca.Function = DeferredFunction()  # type: ignore[assignment]  # noqa: RUF009
    x0: np.ndarray
    signals: tuple[SignalSlot, ...] = ()
    faults: tuple[str, ...] = ()
    finish: Callable[[np.ndarray, dict[str, np.ndarray]], None] | None = None
    expand: bool = True
    staged: StagedStep | None = None
    state_names: tuple[str, ...] = ()
    data: np.ndarray | None = None
    check: Callable[[dict[str, np.ndarray], int, str], str | None] | None = None

    def __post_init__(self) -> None:
        f = self._shapes()
        n_in = (3 if self.data is None else 4) + (self.parametric is not None)
        if f.n_in() != n_in or f.n_out() != 4:
            raise InvalidParameterError(
                "a StepFunction's function maps (x, r, y) -> (x_next, u, signals, fault) "
                f"(with data: (x, r, y, w)); got {f.n_in()} inputs and {f.n_out()} outputs"
            )
        if self.data is not None and (
            np.ndim(self.data) != 2 or f.size1_in(3) != np.shape(self.data)[1]
        ):
            raise InvalidParameterError(
                f"data must have shape (n_rows, {f.size1_in(3)}), got {np.shape(self.data)}"
            )
        nx = int(np.asarray(self.x0).size)
        if f.size1_in(0) != nx or f.size1_out(0) != nx:
            raise InvalidParameterError(
                f"x0 has {nx} entries, the function's state {f.size1_in(0)} -> {f.size1_out(0)}"
            )
        if self.state_names and len(self.state_names) != nx:
            raise InvalidParameterError(
                f"state_names has {len(self.state_names)} names for {nx} state entries"
            )
        total = sum(s.size for s in self.signals)
        if f.size1_out(2) != total:
            raise InvalidParameterError(
                f"the signal slots hold {total} entries, the function returns {f.size1_out(2)}"
            )

    @property
    def parametric(self) -> ParametricStep | None:
        """The step with its numbers as an input (None: only :attr:`function` exists)."""
        raw = _FIELD.raw(self)
        return raw.parametric if isinstance(raw, Deferred) else None

    def _shapes(self) -> ca.Function:
        """A function with this step's input and output sizes, without building one."""
        par = self.parametric
        return self.function if par is None else par.function

    def replaced(self, **changes: Any) -> StepFunction:
        """``dataclasses.replace`` that keeps an unbuilt :attr:`function` unbuilt.

        Parameters
        ----------
        **changes
            Fields to change (giving ``function`` drops :attr:`parametric`).

        Returns
        -------
        StepFunction
        """
        changes.setdefault("function", _FIELD.raw(self))
        return dataclasses.replace(self, **changes)

    @property
    def n_states(self) -> int:
        """Size of the controller state."""
        return int(self._shapes().size1_in(0))

    def state_labels(self, outputs: Sequence[str], inputs: Sequence[str]) -> list[str] | int:
        """The state's names with the plant's channel names filled in.

        Parameters
        ----------
        outputs, inputs : sequence of str
            The plant's output and input names.

        Returns
        -------
        list of str, or int
            One distinct name per entry; :attr:`n_states` where the step has no names.
        """
        labels = [n.format(y=list(outputs), u=list(inputs)) for n in self.state_names]
        if not labels or len(set(labels)) != len(labels):
            return self.n_states
        return labels

    @property
    def n_signals(self) -> int:
        """Size of the signals vector."""
        return int(self._shapes().size1_out(2))

    def unpack(self, S: np.ndarray) -> dict[str, np.ndarray]:
        """Per-step signal rows as the recorder's arrays.

        Parameters
        ----------
        S : numpy.ndarray of shape (n_steps, n_signals)

        Returns
        -------
        dict of str to numpy.ndarray
            ``{name: array of shape (n_steps, *shape)}``, bool or int where the slot says so.
        """
        out: dict[str, np.ndarray] = {}
        col = 0
        for slot in self.signals:
            block = S[:, col : col + slot.size].reshape((S.shape[0], *slot.shape))
            if slot.dtype == "bool":
                out[slot.name] = block > 0.5
            elif slot.dtype == "int":
                out[slot.name] = np.rint(block).astype(int)
            else:
                out[slot.name] = block.copy()
            col += slot.size
        return out

    def fault_message(self, code: int, row: np.ndarray | None = None) -> str:
        """The message of fault ``code`` (>= 1), its ``{signal}`` fields filled from ``row``.

        Parameters
        ----------
        code : int
            The fault code.
        row : numpy.ndarray of shape (n_signals,), optional
            The signals of the faulty sample (a message may name them, e.g.
            ``"... at D = {features}"``).

        Returns
        -------
        str
        """
        if not 1 <= code <= len(self.faults):
            return f"fault code {code}"
        message = self.faults[code - 1]
        if row is None:
            return message
        values = {k: v[0].tolist() for k, v in self.unpack(row[None, :]).items()}
        try:
            return message.format(**values)
        except (KeyError, IndexError, ValueError):
            return message


_FIELD = StepFunction.__dict__["function"]


def flatten_rows(M: ca.SX | ca.MX) -> ca.SX | ca.MX:
    """A matrix's entries row by row (numpy's order) as a column vector."""
    return ca.vec(M.T)


def if_fault(conditions: list[tuple[ca.SX | ca.MX, int]]) -> ca.SX | ca.MX:
    """The code of the first true condition, 0 if none (each a 0/1 expression)."""
    code: ca.SX | ca.MX = 0
    for cond, value in reversed(conditions):
        code = ca.if_else(cond, value, code)
    return code


def split_state(x: Any, sizes: Sequence[int]) -> list[Any]:
    """Consecutive slices of a state vector, ``sizes[i]`` entries each (symbolic or numeric)."""
    parts, pos = [], 0
    for size in sizes:
        parts.append(x[pos : pos + size])
        pos += size
    return parts
