"""Extended Kalman filter on a plant's CasADi model, with an input-disturbance state.

State z = (x, d): x = (y, ..., y^(n-1)) level by level as the plant's steppers hold it,
d an input disturbance (a random walk) that makes the estimate offset-free when the
model differs from the plant (the role d̂ plays in the NMPC). With F the model's
zero-order-hold step (:func:`~nimc_toolbox.plants.make_stepper`, ``"rk"`` by default):

    predict   z⁻ = (F(x, u + d), d),         P⁻ = J P Jᵀ + Q,   J = ∂(F, d)/∂(x, d)
    correct   z = z⁻ + K (y - x⁻[:q]),        K = P⁻ Cᵀ (C P⁻ Cᵀ + R)⁻¹

(python-control's ``dlqe`` conventions: Q the process, R the measurement noise
covariance). Q is the input disturbance's step variance mapped through ∂F/∂u on x and
put on d; R = σ². The estimate's highest level y^(n) is the model's, f(x̂, u + d̂).

:meth:`ExtendedKalman.casadi_update` is the same update as a CasADi function of the
state (ẑ, P) (the Jacobians symbolic, the gain from ``ca.solve`` of the q x q S), so a
NIMC with it compiles, runs on the C loop and exports to C; it agrees with
:meth:`~ExtendedKalman.update` to round-off (``tests/estimation/test_ekf_symbolic.py``).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .._validation import as_real_array, check_positive
from ..exceptions import InvalidParameterError, NotCompilableError
from ..plants import Plant, make_stepper

__all__ = ["ExtendedKalman"]


class ExtendedKalman:
    """EKF of the plant model's state (see the module docstring).

    Parameters
    ----------
    model : Plant
        The design model (its order and outputs are the estimator's).
    noise_sd : float or array of shape (q,)
        σ of the measurement noise per output (e.g. from
        :func:`~nimc_toolbox.estimation.estimate_noise_sd`).
    input_sd : float or array of shape (q,), optional
        Standard deviation of the unmodelled input per sample (how much the model is
        distrusted); default 5 % of each input range's half span, or, for an unbounded
        input, 20 % of the largest input that holds the outputs at the ends of the
        operating range.
    disturbance_sd : float or array of shape (q,), optional
        Per-sample step of the input-disturbance random walk; default ``input_sd``.
    integrator : str, default "rk"
        The model's stepper.
    """

    def __init__(
        self,
        model: Plant,
        noise_sd: float | np.ndarray,
        *,
        input_sd: float | np.ndarray | None = None,
        disturbance_sd: float | np.ndarray | None = None,
        integrator: str = "rk",
    ) -> None:
        if not isinstance(model, Plant):
            raise InvalidParameterError(f"model must be a Plant, got {type(model).__name__}")
        self.model = model
        self.order = model.order
        q = model.n_outputs
        self.noise_sd = _per(noise_sd, q, "noise_sd", positive=True)
        if input_sd is None:
            input_sd = _default_input_sd(model)
        self.input_sd = _per(input_sd, q, "input_sd")
        self.disturbance_sd = (
            self.input_sd if disturbance_sd is None else _per(disturbance_sd, q, "disturbance_sd")
        )
        self.integrator = integrator

    def reset(self, dt: float, y0: np.ndarray) -> None:
        """Start at rest at ``y0`` with the stationary-free covariance of one sample."""
        self.dt = dt = check_positive(dt, "dt")
        model = self.model
        q, ns = model.n_outputs, model.n_states
        stepper = make_stepper(model, dt, self.integrator)
        s = ca.SX.sym("s", ns)
        d = ca.SX.sym("d", q)
        u = ca.SX.sym("u", q)
        p = ca.DM(model.p)
        nxt = stepper.step_function(s, u + d, p)
        z = ca.vertcat(s, d)
        J = ca.jacobian(ca.vertcat(nxt, d), z)
        G = ca.jacobian(nxt, u)
        self._f = ca.Function("ekf_predict", [z, u], [ca.vertcat(nxt, d), J, G])
        self._ode = model.ode_function
        self._p = model.p
        y0 = np.asarray(y0, dtype=float).reshape(q)
        self._z = np.concatenate([y0, np.zeros(ns - q), np.zeros(q)])
        self.R = np.diag(self.noise_sd**2)
        self._Qd = np.diag(self.disturbance_sd**2)
        self._Qu = np.diag(self.input_sd**2)
        nz = ns + q
        self.P = np.zeros((nz, nz))
        self.P[:q, :q] = self.R
        self.P[ns:, ns:] = self._Qd
        self._C = np.zeros((q, nz))
        self._C[:, :q] = np.eye(q)

    def update(self, y: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Predict with ``u`` (q,), correct with ``y`` (q,); levels 0 ... n, shape (n + 1, q)."""
        q, ns = self.model.n_outputs, self.model.n_states
        zp, J, G = self._f(self._z, np.asarray(u, dtype=float).reshape(q))
        zp = np.asarray(zp).ravel()
        J, G = np.asarray(J), np.asarray(G)
        Q = np.zeros_like(self.P)
        Q[:ns, :ns] = G @ self._Qu @ G.T
        Q[ns:, ns:] = self._Qd
        P = J @ self.P @ J.T + Q
        C = self._C
        S = C @ P @ C.T + self.R
        K = np.linalg.solve(S, C @ P).T
        self._z = zp + K @ (np.asarray(y, dtype=float).reshape(q) - zp[:q])
        IKC = np.eye(P.shape[0]) - K @ C
        self.P = IKC @ P @ IKC.T + K @ self.R @ K.T  # Joseph form
        x = self._z[:ns]
        top = np.asarray(self._ode(x, np.asarray(u).reshape(q) + self._z[ns:], self._p)).ravel()
        return np.vstack([x.reshape(self.order, q), top[-q:][None, :]])

    def casadi_update(self, q: int) -> tuple[ca.Function, np.ndarray]:
        """The update as ``(x, y, u) -> (x_next, X)`` and the state :meth:`reset` left.

        Parameters
        ----------
        q : int
            Number of outputs (the model's).

        Returns
        -------
        casadi.Function
            ``x`` holds ẑ (n_states + q) then P column by column ((n_states + q)²),
            ``y`` and ``u`` are (q,); ``X`` is (n + 1, q), the levels of :meth:`update`.
        numpy.ndarray of shape (n_states + q + (n_states + q)²,)
            The state after :meth:`reset`.

        Raises
        ------
        NotCompilableError
            Before the first :meth:`reset`, or with a model stepper that has no symbolic
            step (e.g. ``integrator="cvodes"``).
        InvalidParameterError
            If ``q`` is not the model's number of outputs.
        """
        if not hasattr(self, "_f"):
            raise NotCompilableError("ExtendedKalman.casadi_update needs a reset(dt, y0) first")
        model = self.model
        if q != model.n_outputs:
            raise InvalidParameterError(
                f"q must be the model's number of outputs ({model.n_outputs}), got {q!r}"
            )
        if not self._f.is_a("SXFunction"):
            raise NotCompilableError(
                f"ExtendedKalman(integrator={self.integrator!r}) has no symbolic step; "
                "the NIMC with it runs on the Python path"
            )
        ns = model.n_states
        nz = ns + q
        x = ca.SX.sym("x", nz + nz * nz)
        y = ca.SX.sym("y", q)
        u = ca.SX.sym("u", q)
        z = x[:nz]
        P = ca.reshape(x[nz:], nz, nz)
        zp, J, G = self._f(z, u)
        Q = ca.diagcat(ca.mtimes([G, ca.DM(self._Qu), G.T]), ca.DM(self._Qd))
        Pp = ca.mtimes([J, P, J.T]) + Q
        C = ca.DM(self._C)
        S = ca.mtimes([C, Pp, C.T]) + ca.DM(self.R)
        K = ca.solve(S, ca.mtimes(C, Pp)).T
        z_new = zp + ca.mtimes(K, y - zp[:q])
        IKC = ca.DM.eye(nz) - ca.mtimes(K, C)
        P_new = ca.mtimes([IKC, Pp, IKC.T]) + ca.mtimes([K, ca.DM(self.R), K.T])
        xs = z_new[:ns]
        top = self._ode(xs, u + z_new[ns:], ca.DM(self._p))
        levels = ca.vertcat(ca.reshape(xs, q, self.order).T, top[-q:].T)
        f = ca.Function(
            "extended_kalman",
            [x, y, u],
            [ca.vertcat(z_new, ca.reshape(P_new, nz * nz, 1)), levels],
            ["x", "y", "u"],
            ["x_next", "X"],
        )
        return f, np.concatenate([self._z, self.P.ravel(order="F")])

    @property
    def disturbance(self) -> np.ndarray:
        """The input-disturbance estimate d̂ (q,)."""
        return self._z[self.model.n_states :].copy()

    def __repr__(self) -> str:
        return f"ExtendedKalman({self.model.name!r}, noise_sd={self.noise_sd.tolist()})"


def _default_input_sd(model: Plant) -> np.ndarray:
    lo, hi = np.array(model.input_range, dtype=float).T
    span = 0.5 * (hi - lo)
    if np.all(np.isfinite(span)):
        return 0.05 * span
    ends = np.array(model.operating_range, dtype=float).T  # (2, q)
    held = np.max([np.abs(model.equilibrium(y).u) for y in ends], axis=0)
    out = np.where(np.isfinite(span), 0.05 * span, 0.2 * held)
    if not np.all(out > 0):
        raise InvalidParameterError(
            f"input_sd has no default for {model.name!r} (an unbounded input that needs no "
            "effort to hold the operating range); give input_sd=..."
        )
    return out


def _per(value: float | np.ndarray, q: int, name: str, positive: bool = False) -> np.ndarray:
    arr = as_real_array(value, name)
    if arr.ndim == 0:
        arr = np.full(q, float(arr))
    if arr.shape != (q,):
        raise InvalidParameterError(
            f"{name} must be a number or one per output ({q}), got {arr.shape}"
        )
    if np.any(arr < 0) or (positive and np.any(arr <= 0)):
        raise InvalidParameterError(
            f"{name} must be {'> 0' if positive else '>= 0'}, got {arr.tolist()}"
        )
    return arr
