"""The fuzzy inverse (§3.5-3.6): one FBF expansion per plant input over chosen features."""

from __future__ import annotations

import hashlib
import os
import weakref
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from .._files import check_destination, read_npz, write_npz
from .._limits import LIMITS, load_json, read_text_file
from ..exceptions import FileFormatError, InvalidParameterError, NimcError, ShapeError
from ..filters import NumberedBlock
from ..fuzzy import FBFRegressor
from ..plants import Plant
from ._domain import DOMAIN_TOLERANCE, DomainEvent, excursions, feature_name
from ._fuzzy_template import fuzzy_inverse_block

__all__ = ["FeatureIndex", "FuzzyInverse", "inverse_structure", "seed_robot_structure"]

INVERSE_KIND = "FuzzyInverse"
"""The ``kind`` of FuzzyInverse files."""
INVERSE_VERSION = 1
"""The version of the FuzzyInverse layout written now."""

FeatureIndex = tuple[int, int]
"""(output channel j, derivative level i): the entry D[j, i] of a derivative array."""


def inverse_structure(plant: Plant) -> list[list[FeatureIndex]]:
    """Which entries of D each exact input u_i = phi_i(D) depends on, found symbolically.

    For the seed's robot with the Lagrangian Coriolis term this gives
    tau1 = phi1(r, r', theta', theta'') and tau2 = phi2(r, r'', theta'); eq 4.12 also
    feeds r'' to phi1 (see :func:`seed_robot_structure`).

    Parameters
    ----------
    plant : Plant
        The plant; its exact inverse (or, for a root-finding inverse, its residual) is
        inspected.

    Returns
    -------
    list of list of (int, int)
        For each input i, the (output channel j, derivative level) pairs u_i depends on.

    Raises
    ------
    NotInvertibleError
        If the plant's df/du is structurally singular.
    """
    import casadi as ca

    fn = plant.inverse().function
    q, n = plant.n_outputs, plant.order
    if fn.is_a("SXFunction"):
        d = ca.SX.sym("d", fn.size1_in(0))
        u = fn(d, ca.SX.sym("p", fn.size1_in(1)))[0]
    else:  # root-finder inverse: use the residual's dependence instead
        d = ca.vertcat(*plant.derivative_symbols)
        u = plant.residual_expression
    out = []
    for i in range(q):
        deps = []
        for j in range(q):
            for level in range(n + 1):
                if ca.depends_on(u[i], d[level * q + j]):
                    deps.append((j, level))
        out.append(deps)
    return out


def seed_robot_structure() -> list[list[FeatureIndex]]:
    """Eq 4.12: tau1 = phi1(r, r', r'', theta', theta''), tau2 = phi2(r, r'', theta')."""
    theta, r = 0, 1
    return [
        [(r, 0), (r, 1), (r, 2), (theta, 1), (theta, 2)],
        [(r, 0), (r, 2), (theta, 1)],
    ]


_FUNCTIONS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
"""Each :class:`FuzzyInverse`'s last :meth:`~FuzzyInverse.casadi_function` with the value
of everything it was built from (beside the inverse: copies and pickles stay as they were)."""


def _fingerprint(value: Any) -> Any:
    """A hashable value of ``value``: arrays by a digest, objects by their attributes.

    An object's RLS covariance ``Q_`` is left out (no prediction reads it), and a key
    holds no copy of an array: a 3125-rule model's Q_ is 78 MB, and keys of its bytes kept
    one beside each inverse (``nimc reproduce``'s peak RSS 827 -> 905 MB).

    Raises
    ------
    TypeError
        For a value of a kind it does not know (the caller then does not cache).
    """
    if value is None or isinstance(value, bool | int | float | str | complex):
        return (type(value).__name__, value)
    if isinstance(value, np.ndarray):
        data = np.ascontiguousarray(value).view(np.uint8).ravel()
        return ("array", value.shape, value.dtype.str, hashlib.blake2b(data).digest())
    if isinstance(value, np.generic):
        return ("scalar", value.dtype.str, value.tobytes())
    if isinstance(value, list | tuple):
        return (type(value).__name__, tuple(_fingerprint(v) for v in value))
    if isinstance(value, dict):
        return ("dict", tuple((k, _fingerprint(v)) for k, v in sorted(value.items())))
    if hasattr(value, "__dict__") and not callable(value):
        attrs = {k: v for k, v in vars(value).items() if k != "Q_"}
        return (type(value).__qualname__, _fingerprint(attrs))
    raise TypeError(f"no value key for {type(value).__name__}")


class FuzzyInverse:
    """An :class:`~nimc_toolbox.controllers.InverseModel` made of FBF expansions.

    Parameters
    ----------
    models : sequence of FBFRegressor
        One fitted model per plant input.
    n_outputs, order : int
        q and n of the plant.
    structure : sequence of sequences of (channel, level), optional
        The D entries each model takes, in its input order. Default: every entry,
        channel by channel (y_1, y_1', ..., y_1^(n), y_2, ...).
    operating_range : sequence of (low, high), optional
        The output range the model was identified for (one pair per output);
        :func:`~nimc_toolbox.design.identify` sets it. Relative adaptation settings
        (:class:`~nimc_toolbox.controllers.Adaptation`) are fractions of its width.
    input_range : sequence of (low, high), optional
        The plant's input range (one pair per input; ``-inf`` / ``inf`` for an open
        side); :func:`~nimc_toolbox.design.identify` sets it. The adaptive strategy does
        not learn from an input outside it (``Adaptation(input_guard=True)``): there the
        plant does not take the input the learning pair would say it took.

    Notes
    -----
    :meth:`update` adapts every model by one RLS step (eq 2.51, the Foundation's
    kernel with its wind-up guard), which is what the adaptive strategy calls on line.
    """

    def __init__(
        self,
        models: Sequence[FBFRegressor],
        n_outputs: int,
        order: int,
        structure: Sequence[Sequence[FeatureIndex]] | None = None,
        operating_range: Sequence[tuple[float, float]] | None = None,
        input_range: Sequence[tuple[float, float]] | None = None,
    ) -> None:
        self.models = list(models)
        self.input_range = (
            None if input_range is None else tuple((float(lo), float(hi)) for lo, hi in input_range)
        )
        self.operating_range = (
            None
            if operating_range is None
            else tuple((float(lo), float(hi)) for lo, hi in operating_range)
        )
        self.n_outputs, self.order = int(n_outputs), int(order)
        if len(self.models) != self.n_outputs:
            raise InvalidParameterError(
                f"need one FBF model per plant input: {self.n_outputs} inputs, "
                f"{len(self.models)} models"
            )
        if structure is None:
            full = [(j, i) for j in range(self.n_outputs) for i in range(self.order + 1)]
            structure = [full] * self.n_outputs
        self.structure = [[(int(j), int(i)) for j, i in s] for s in structure]
        if len(self.structure) != self.n_outputs:
            raise InvalidParameterError("structure needs one feature list per model")
        for k, (m, s) in enumerate(zip(self.models, self.structure, strict=True)):
            for j, i in s:
                if not (0 <= j < self.n_outputs and 0 <= i <= self.order):
                    raise InvalidParameterError(
                        f"model {k}: feature ({j}, {i}) is outside D of shape "
                        f"({self.n_outputs}, {self.order + 1})"
                    )
            if hasattr(m, "n_features_in_") and m.n_features_in_ != len(s):
                raise InvalidParameterError(
                    f"model {k} was fitted on {m.n_features_in_} inputs but its structure "
                    f"lists {len(s)} features"
                )
        self._index = [
            (np.array([j for j, _ in s]), np.array([i for _, i in s])) for s in self.structure
        ]

    def features(self, D: np.ndarray, k: int) -> np.ndarray:
        """Model k's input vector (or rows, for a batch of derivative arrays).

        Parameters
        ----------
        D : numpy.ndarray of shape (q, n + 1) or (n_samples, q, n + 1)
            Derivative array(s).
        k : int
            The model (plant input).

        Returns
        -------
        numpy.ndarray of shape (n_features,) or (n_samples, n_features)
            The entries of :attr:`structure` ``[k]``, in order.
        """
        rows, cols = self._index[k]
        return D[..., rows, cols]

    def __call__(self, D: np.ndarray) -> np.ndarray:
        """Compute the plant input for one derivative array.

        Parameters
        ----------
        D : array_like of shape (q, n + 1)
            Row j is (y_j, y_j', ..., y_j^(n)).

        Returns
        -------
        numpy.ndarray of shape (q,)

        Raises
        ------
        ShapeError
            If ``D`` does not have shape (q, n + 1).
        """
        D = np.asarray(D, dtype=float)
        if D.shape != (self.n_outputs, self.order + 1):
            raise ShapeError(
                f"D must have shape ({self.n_outputs}, {self.order + 1}), got {D.shape}"
            )
        return np.array([m.predict_row(self.features(D, k)) for k, m in enumerate(self.models)])

    def casadi_function(self) -> ca.Function:
        """The inverse as a CasADi function (the compiled loop, C export).

        Returns
        -------
        casadi.Function
            ``fuzzy_inverse(D) -> (u, fault)``: D of shape (q, n + 1), u (q,), fault 1
            where an output is not finite, else 0.
        """
        # one function per value of the models: a loop builds its step every run
        try:
            key = _fingerprint((self.n_outputs, self.order, self.structure, self.models))
        except (TypeError, ValueError, RecursionError):  # a model this key cannot compare
            return self._build_casadi_function()
        hit = _FUNCTIONS.get(self)
        if hit is not None and hit[0] == key:
            return hit[1]
        fn = self._build_casadi_function()
        _FUNCTIONS[self] = (key, fn)  # dropped with the inverse
        return fn

    def casadi_block(self) -> ca.Function | NumberedBlock:
        """The inverse for a compiled step, its numbers apart (nothing built per inverse).

        Returns
        -------
        NumberedBlock or casadi.Function
            :meth:`casadi_function` as a :class:`~nimc_toolbox.filters.NumberedBlock`
            (one template per rule-base shape, every model's normalisation, centres,
            widths and theta as its input: :mod:`~nimc_toolbox.controllers._fuzzy_template`),
            or :meth:`casadi_function` itself for models of another kind.
        """
        block = fuzzy_inverse_block(
            self.models, self.n_outputs, self.order, self.structure, self.casadi_function
        )
        return self.casadi_function() if block is None else block

    def _build_casadi_function(self) -> ca.Function:
        """:meth:`casadi_function` built anew."""
        q, n = self.n_outputs, self.order
        D = ca.SX.sym("D", q, n + 1)
        outs = []
        for m, s in zip(self.models, self.structure, strict=True):
            x = ca.vertcat(*[D[j, i] for j, i in s])
            outs.append(m.predict_symbolic(x))
        u = ca.vertcat(*outs)
        bad = ca.logic_not(ca.fabs(u[0]) < ca.inf)
        for j in range(1, q):
            bad = ca.logic_or(bad, ca.logic_not(ca.fabs(u[j]) < ca.inf))
        return ca.Function("fuzzy_inverse", [D], [u, ca.if_else(bad, 1, 0)], ["D"], ["u", "fault"])

    def predict(self, D: np.ndarray) -> np.ndarray:
        """Evaluate the inverse on a batch of derivative arrays.

        Parameters
        ----------
        D : numpy.ndarray of shape (n_samples, q, n + 1)
            Derivative arrays.

        Returns
        -------
        numpy.ndarray of shape (n_samples, q)
            The inputs.
        """
        return np.column_stack([m.predict(self.features(D, k)) for k, m in enumerate(self.models)])

    def domain_events(self, D: np.ndarray, t: np.ndarray) -> list[DomainEvent]:
        """Where the features of ``D`` leave each model's region (its ``input_range_``).

        A feature is outside when it passes an end of its range by more than
        :data:`~nimc_toolbox.controllers._domain.DOMAIN_TOLERANCE` of the range's width.

        Parameters
        ----------
        D : numpy.ndarray of shape (n_samples, q, n + 1)
            The derivative arrays the inverse saw, one per sample.
        t : numpy.ndarray of shape (n_samples,)
            Their times.

        Returns
        -------
        list of DomainEvent
            One per stretch outside, ordered by its start.
        """
        D = np.asarray(D, dtype=float)
        t = np.asarray(t, dtype=float)
        events = []
        for k, m in enumerate(self.models):
            rng = np.asarray(m.input_range_, dtype=float)
            slack = DOMAIN_TOLERANCE * (rng[:, 1] - rng[:, 0])
            X = self.features(D, k)
            for a, b, col, peak in excursions(X, rng[:, 0] - slack, rng[:, 1] + slack):
                j, level = self.structure[k][col]
                events.append(
                    DomainEvent(
                        float(t[a]),
                        float(t[b]),
                        k,
                        feature_name(j, level),
                        peak,
                        float(rng[col, 0]),
                        float(rng[col, 1]),
                    )
                )
        events.sort(key=lambda e: (e.t_start, e.model))
        return events

    def update(self, D: np.ndarray, u: np.ndarray, lam: float | None = None) -> bool:
        """Take one RLS step of every model towards (features of ``D``, ``u``).

        Parameters
        ----------
        D : numpy.ndarray of shape (q, n + 1)
            Derivative array.
        u : numpy.ndarray of shape (q,)
            Target input; entry k is model k's target.
        lam : float, optional
            Forgetting factor in (0, 1]; default each model's ``forgetting``.

        Returns
        -------
        bool
            True if the wind-up safeguard acted in any model.

        Raises
        ------
        NonFiniteError
            If a target, or the basis row computed from ``D``, is NaN or infinite.
        """
        acted = False
        for k, m in enumerate(self.models):
            p = m.basis_row(self.features(D, k))
            acted |= m.update(p, float(u[k]), lam)
        return acted

    def reset_covariance(self, value: float) -> None:
        """Set every model's RLS covariance to ``value * I`` (a covariance reset).

        Parameters
        ----------
        value : float
            The new covariance's diagonal.
        """
        for m in self.models:
            m.Q_ = np.eye(m.n_rules_) * float(value)

    @property
    def n_rules(self) -> list[int]:
        """Rules per model (5^3 = 125 for the pendulums, 3125 + 125 for the robot)."""
        return [m.n_rules_ for m in self.models]

    def save(self, path: str | os.PathLike[str], *, overwrite: bool = False) -> Path:
        """Write the models and the structure to one ``.npz`` file (no pickle, atomic).

        The file is a nimc_toolbox archive of kind ``"FuzzyInverse"`` (version 1): the
        structure, the ``input_range`` and the ``operating_range`` (the span relative
        adaptation settings are fractions of) in the header, each model's state
        (``FBFRegressor.get_state``) under ``model<k>.``. An existing file is refused
        unless ``overwrite``.

        Parameters
        ----------
        path : str or path-like
            Destination (``.npz`` appended if missing).
        overwrite : bool, default False

        Returns
        -------
        pathlib.Path
        """
        meta: dict[str, Any] = {
            "n_outputs": self.n_outputs,
            "order": self.order,
            "structure": self.structure,
            "operating_range": None
            if self.operating_range is None
            else [list(pair) for pair in self.operating_range],
            "input_range": None
            if self.input_range is None
            else [[_json_bound(b) for b in pair] for pair in self.input_range],
            "models": [],
        }
        arrays: dict[str, np.ndarray] = {}
        for k, m in enumerate(self.models):
            m_meta, m_arrays = m.get_state()
            meta["models"].append(m_meta)
            arrays.update({f"model{k}.{name}": a for name, a in m_arrays.items()})
        target = check_destination(path, overwrite=overwrite, suffix=".npz")
        return write_npz(target, INVERSE_KIND, INVERSE_VERSION, meta, arrays, overwrite=overwrite)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> FuzzyInverse:
        """Read a FuzzyInverse written by :meth:`save` (or the first release's folder).

        Parameters
        ----------
        path : str or path-like
            The ``.npz`` file, or a folder with ``inverse.json`` and ``model_<k>.npz``.

        Returns
        -------
        FuzzyInverse

        Raises
        ------
        FileFormatError
            Naming the file when it is not a FuzzyInverse file or is damaged.
        """
        p = Path(path)
        if p.is_dir():  # the first release wrote a folder
            where = str(p / "inverse.json")
            meta = load_json(read_text_file(where, "an inverse.json file"), repr(where))
            n = meta.get("n_outputs") if isinstance(meta, dict) else None
            if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= LIMITS.inputs:
                raise FileFormatError(
                    f"{where!r}: n_outputs must be an integer in 1 ... {LIMITS.inputs} "
                    f"(limit inputs), got {n!r}"
                )
            files = [p / f"model_{k}.npz" for k in range(n)]
            missing = [str(f) for f in files if not f.is_file()]
            if missing:
                raise FileFormatError(f"{str(p)!r}: a saved FuzzyInverse without {missing[0]!r}")
            models = [FBFRegressor.load(f) for f in files]
            try:
                return cls(models, n, meta["order"], meta["structure"])
            except (KeyError, TypeError, ValueError) as err:
                raise FileFormatError(f"{where!r}: a damaged inverse.json ({err!r})") from None
        meta, arrays = read_npz(p, INVERSE_KIND, max_version=INVERSE_VERSION)
        try:
            models = []
            for k, m_meta in enumerate(meta["models"]):
                prefix = f"model{k}."
                own = {n[len(prefix) :]: a for n, a in arrays.items() if n.startswith(prefix)}
                models.append(FBFRegressor.from_state(m_meta["params"], own, {**m_meta, **own}))
            return cls(
                models,
                meta["n_outputs"],
                meta["order"],
                meta["structure"],
                operating_range=meta.get("operating_range"),
                input_range=_read_range(meta.get("input_range")),
            )
        except (KeyError, TypeError, ValueError, NimcError) as err:
            raise FileFormatError(f"{str(p)!r}: a damaged FuzzyInverse file ({err})") from None

    def __repr__(self) -> str:
        return f"FuzzyInverse({self.n_rules} rules, structure={self.structure})"


def _json_bound(b: float) -> float | str:
    """A range bound for JSON (which has no infinity): "inf" / "-inf" as text."""
    return b if np.isfinite(b) else ("inf" if b > 0 else "-inf")


def _read_range(rng: Any) -> list[tuple[float, float]] | None:
    """A saved ``input_range`` back to numbers (None: the file has none)."""
    if rng is None:
        return None
    return [(float(lo), float(hi)) for lo, hi in rng]
