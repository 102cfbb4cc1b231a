"""The nonlinear IMC controller (Fig. 3.4 and 3.6; the classic structure of Fig. 3.3 as an option).

Per sample k (DESIGN.md, "Sampling and timing"), with y_{k-1} the last measured output:

    d_{k-1} = y_{k-1} - v_{k-1}        (modified structure: the model output is v itself)
    e_k     = r_k - a d_{k-1}          (Fig. 3.6, eq 3.15)
    v_k     = F(e)_k                    (the discretised reference filter, with v', ..., v^(n))
    u_k     = C(features_k)             (the inverse model, fed by the chosen formulation)

In the classic structure (Fig. 3.3) an internal model M is simulated alongside:
y_{m,k} = M(u)_k, the feedback is d = y - y_m, and the controller's features are built
from the model's outputs instead of the measured ones. With C an imperfect inverse of M
the classic structure keeps a steady-state offset; the modified one does not (§3.2).
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import Enum
from typing import Any

import control
import numpy as np

from .._validation import check_choice, check_finite_scalar, check_positive
from ..exceptions import InvalidParameterError
from ..filters import DiscreteFilter, Discretization
from ..plants import Plant, make_stepper
from .adaptation import EVENT_CODES, Adaptation, Event, StabilityMonitor
from .features import INNER_BANDWIDTH, FeatureMap, realized_weights
from .protocols import InverseModel

__all__ = ["NIMC", "Formulation", "Structure"]


class Formulation(str, Enum):
    """Which controller inputs feed the inverse (see :mod:`~nimc_toolbox.controllers.features`)."""

    ROBUST = "robust"
    """State estimated from measurements, predicted over the hold interval, PD-corrected."""
    SEED = "seed"
    """Eq 3.26 as written: exact under the seed's discretisation, fragile under ZOH."""


class Structure(str, Enum):
    """IMC structure."""

    MODIFIED = "modified"
    """Fig. 3.4/3.6: no internal model, d = y - v."""
    CLASSIC = "classic"
    """Fig. 3.3: internal model M, d = y - M(u)."""


class NIMC:
    """Nonlinear internal model controller with the gain ``a`` of Fig. 3.6.

    Parameters
    ----------
    filter : control.TransferFunction, sequence of them, or DiscreteFilter
        The reference filter F (one channel per plant output; a single transfer
        function is used for every channel). Continuous filters are discretised at the
        run's dt with ``discretization``.
    inverse : InverseModel
        The controller C, e.g. :class:`~nimc_toolbox.controllers.ExactInverse`.
    formulation : {"robust", "seed"}, default "robust"
    a : float, default 1.0
        Feedback gain of Fig. 3.6, in [0, 1] (eq 3.15: y = F r + (I - aF) d).
    structure : {"modified", "classic"}, default "modified"
    model : Plant, optional
        The internal model M, required by the classic structure.
    model_integrator : str, default "rk"
        How the internal model is simulated (any ``integrator`` of
        :func:`~nimc_toolbox.plants.make_stepper`).
    discretization : {"backward_diff", "zoh", "tustin"}, default "backward_diff"
        Discretisation of a continuous filter (eq 3.31 by default).
    inner_bandwidth : float, default 0.3
        λΔt of the robust formulation's inner loop.
    adaptation : Adaptation, optional
        The adaptive strategy of §3.8 (stability monitor, ``a`` reduction, on-line RLS
        of an inverse that has ``update``, e.g. :class:`FuzzyInverse`). None: fixed ``a``.
    """

    def __init__(
        self,
        filter: Any,
        inverse: InverseModel,
        *,
        formulation: Formulation | str = "robust",
        a: float = 1.0,
        structure: Structure | str = "modified",
        model: Plant | None = None,
        model_integrator: str = "rk",
        discretization: Discretization | str = "backward_diff",
        inner_bandwidth: float = INNER_BANDWIDTH,
        adaptation: Adaptation | None = None,
    ) -> None:
        self.formulation = check_choice(Formulation, formulation, "formulation")
        self.structure = check_choice(Structure, structure, "structure")
        self.discretization = check_choice(Discretization, discretization, "discretization")
        self.a0 = check_finite_scalar(a, "a")
        if not 0.0 <= self.a0 <= 1.0:
            raise InvalidParameterError(f"a must lie in [0, 1], got {self.a0!r}")
        self.inner_bandwidth = check_positive(inner_bandwidth, "inner_bandwidth")
        if not isinstance(inverse, InverseModel):
            raise InvalidParameterError(
                "inverse must implement InverseModel (n_outputs, order, __call__(D) -> u), "
                f"got {type(inverse).__name__}"
            )
        self.inverse = inverse
        self.q, self.n = inverse.n_outputs, inverse.order
        self._filter_spec = filter
        if isinstance(filter, DiscreteFilter):
            _check_filter(filter.n_channels, filter.order, self.q, self.n)
        if self.structure is Structure.CLASSIC:
            if not isinstance(model, Plant):
                raise InvalidParameterError(
                    "structure='classic' needs model=<Plant> (the M of Fig. 3.3)"
                )
            if (model.n_outputs, model.order) != (self.q, self.n):
                raise InvalidParameterError(
                    f"model has {model.n_outputs} outputs of order {model.order}; the inverse "
                    f"expects {self.q} of order {self.n}"
                )
        elif model is not None:
            raise InvalidParameterError("model is only used by structure='classic'")
        self.model = model
        self.model_integrator = model_integrator
        if adaptation is not None and not isinstance(adaptation, Adaptation):
            raise InvalidParameterError(
                f"adaptation must be an Adaptation, got {type(adaptation).__name__}"
            )
        self.adaptation = adaptation
        self.monitor = StabilityMonitor(adaptation) if adaptation is not None else None
        self.discrete_filter: DiscreteFilter | None = None

    # ------------------------------------------------------------------ run
    def reset(self, dt: float, y0: np.ndarray) -> None:
        """Start a run: discretise the filter at ``dt``, put it at rest at ``y0``."""
        self.dt = dt = check_positive(dt, "dt")
        y0 = np.asarray(y0, dtype=float).reshape(self.q)
        spec = self._filter_spec
        if isinstance(spec, DiscreteFilter):
            if not np.isclose(spec.dt, dt, rtol=1e-12):
                raise InvalidParameterError(
                    f"the DiscreteFilter was built for dt = {spec.dt}, the run uses dt = {dt}"
                )
            self.discrete_filter = spec
        else:
            tfs = _filter_list(spec, self.q)
            self.discrete_filter = DiscreteFilter(tfs, dt, method=self.discretization)
            _check_filter(
                self.discrete_filter.n_channels, self.discrete_filter.order, self.q, self.n
            )
        self.discrete_filter.reset(y0)
        depth = self.n + 1
        self._past = np.tile(y0, (depth, 1))  # newest first: feature-source outputs
        self._v = y0.copy()
        self._w = np.zeros(self.q)
        self.a = self.a0
        if self.formulation is Formulation.ROBUST:
            self._features = FeatureMap.robust(self.n, dt, self.inner_bandwidth / dt)
        else:
            self._features = FeatureMap.seed(self.n, dt)
        if self.structure is Structure.CLASSIC:
            self._model_stepper = make_stepper(self.model, dt, self.model_integrator)
            x0 = np.concatenate([y0, np.zeros(self.q * (self.n - 1))])
            self._ym = self._model_stepper.reset(x0)
        self._rec: dict[str, list] = {
            k: [] for k in ("e", "V", "features", "u", "d", "a", "y_m", "pcf", "adapting")
        }
        self._k = 0
        self._e = np.zeros(self.q)
        if self.monitor is not None:
            self.monitor.reset()
            W, lead = realized_weights(self.n, self.formulation.value)
            self._learn_W = W * (dt ** -np.arange(self.n + 1))[:, None]
            self._learn_lead = lead
            self._ybuf = np.tile(y0, (W.shape[1], 1))  # oldest first
            self._ubuf: list[np.ndarray] = []
            self._can_learn = hasattr(self.inverse, "update")
            if hasattr(self.inverse, "reset_covariance") and self.adaptation.covariance:
                self.inverse.reset_covariance(self.adaptation.covariance)

    def _reference_output(self) -> np.ndarray:
        return self._ym if self.structure is Structure.CLASSIC else self._v

    def step(self, r: np.ndarray, y: np.ndarray) -> np.ndarray:
        """u_k from r_k and the last measured outputs y_{k-1}."""
        r = np.asarray(r, dtype=float).reshape(self.q)
        y = np.asarray(y, dtype=float).reshape(self.q)
        d_prev = y - self._reference_output()  # d_{k-1}
        rec = self._rec
        if rec["e"]:
            rec["d"].append(d_prev)
        past = self._past
        past[1:] = past[:-1]
        past[0] = self._ym if self.structure is Structure.CLASSIC else y
        self._k += 1
        if self.monitor is not None:
            self._adapt(d_prev, y)
        e = r - self.a * d_prev
        V = self.discrete_filter.step_unchecked(e)
        D = self._features(V, past, self._w)
        u = np.asarray(self.inverse(D), dtype=float).reshape(self.q)
        self._w = D[:, self.n]
        self._v = V[:, 0].copy()
        if self.structure is Structure.CLASSIC:
            self._ym = self._model_stepper.step(u)
            rec["y_m"].append(self._ym)
        self._e = e
        if self.monitor is not None:
            self._ubuf.append(u)
            rec["pcf"].append(self.monitor.pcf)
        rec["e"].append(e)
        rec["V"].append(V)
        rec["features"].append(D)
        rec["u"].append(u)
        rec["a"].append(self.a)
        return u

    def _adapt(self, d_prev: np.ndarray, y_prev: np.ndarray) -> None:
        """The adaptive strategy for this sample (see :mod:`.adaptation`)."""
        mon = self.monitor
        buf = self._ybuf
        buf[:-1] = buf[1:]
        buf[-1] = y_prev
        adapt = mon.observe(self._k, self._k * self.dt, d_prev, self._e)
        self.a = mon.a
        self._rec["adapting"].append(adapt)
        # the newest complete interval j = k - 1 - lead, its input u_j
        j = len(self._ubuf) - self._learn_lead
        if adapt and self._can_learn and j >= 1:
            D = (self._learn_W @ buf).T  # (q, n + 1)
            self.inverse.update(D, self._ubuf[j - 1], self.adaptation.forgetting)
            mon.updated()
        if len(self._ubuf) > self._learn_lead + 1:
            del self._ubuf[0 : len(self._ubuf) - self._learn_lead - 1]

    @property
    def events(self) -> list[Event]:
        """The adaptive strategy's decisions in the last run (empty without adaptation)."""
        return list(self.monitor.events) if self.monitor is not None else []

    def finish(self, y: np.ndarray) -> dict[str, np.ndarray]:
        """Close the run with the last measured outputs y_N; returns the recorded signals.

        Returns
        -------
        dict of str to numpy.ndarray
            ``e``, ``v`` (shape (N, q)), ``V`` (N, q, n + 1: v and its derivatives),
            ``features`` (N, q, n + 1: what the inverse saw), ``u``, ``d`` (d_k for
            k = 1 ... N), ``a`` (N,), and ``y_m`` for the classic structure.
        """
        y = np.asarray(y, dtype=float).reshape(self.q)
        rec = self._rec
        if len(rec["d"]) < len(rec["e"]):
            rec["d"].append(y - self._reference_output())
        out = {k: np.array(v) for k, v in rec.items() if v}
        if "V" in out:
            out["v"] = out["V"][:, :, 0]
        if self.monitor is not None:
            ev = self.monitor.events
            out["event_time"] = np.array([x.t for x in ev], dtype=float)
            out["event_kind"] = np.array([EVENT_CODES[x.kind] for x in ev], dtype=int)
        return out

    def __repr__(self) -> str:
        extra = ", adaptive" if self.adaptation is not None else ""
        return (
            f"NIMC({self.inverse!r}, formulation={self.formulation.value!r}, a={self.a0:g}, "
            f"structure={self.structure.value!r}{extra})"
        )


def _filter_list(spec: Any, q: int) -> list[control.TransferFunction]:
    if isinstance(spec, control.TransferFunction):
        return [spec] * q
    if isinstance(spec, Sequence) and all(isinstance(f, control.TransferFunction) for f in spec):
        if len(spec) != q:
            raise InvalidParameterError(f"filter has {len(spec)} channels for {q} plant outputs")
        return list(spec)
    raise InvalidParameterError(
        "filter must be a control.TransferFunction, one per output, or a DiscreteFilter; "
        f"got {type(spec).__name__}"
    )


def _check_filter(channels: int, order: int, q: int, n: int) -> None:
    if channels != q:
        raise InvalidParameterError(f"filter has {channels} channels for {q} plant outputs")
    if order != n:
        raise InvalidParameterError(
            f"filter order {order} differs from the plant order {n}; §3.7 asks for equal orders"
        )
