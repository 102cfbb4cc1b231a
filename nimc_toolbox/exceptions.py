"""Exceptions and warnings raised by nimc_toolbox.

Every error names the argument at fault, what was expected and what came, so a
user can fix the call without reading the source. Each class also derives from
the matching built-in (``ValueError`` or ``RuntimeError``), so ``except
ValueError`` keeps working for callers that do not know this module.
"""

from __future__ import annotations

__all__ = [
    "CompileCacheWarning",
    "ConcurrentUseError",
    "CoverageWarning",
    "DataQualityError",
    "FileFormatError",
    "FolderRecoveryWarning",
    "IdentificationError",
    "IllConditionedWarning",
    "IntegrationError",
    "InvalidParameterError",
    "InverseMismatchWarning",
    "MissingDependencyError",
    "NimcError",
    "NoEquilibriumError",
    "NonFiniteError",
    "NonFiniteWarning",
    "NonMinimumPhaseError",
    "NonMinimumPhaseWarning",
    "NotCompilableError",
    "NotFittedError",
    "NotInvertibleError",
    "NumericalError",
    "RLSWindupWarning",
    "ReferencePeriodWarning",
    "ReproductionLaneError",
    "SensorScaleWarning",
    "ShapeError",
    "UnitScaleWarning",
    "ValidationWarning",
    "WorkerError",
]


class NimcError(Exception):
    """Base class of every error raised by nimc_toolbox."""


class InvalidParameterError(NimcError, ValueError):
    """A setting or argument lies outside its accepted range or set of choices."""


class ShapeError(NimcError, ValueError):
    """An array argument has the wrong number of dimensions or the wrong size."""


class NonFiniteError(NimcError, ValueError):
    """An array argument holds NaN or infinity where finite numbers are required."""


class NotFittedError(NimcError, RuntimeError):
    """A model was used (``predict``, ``partial_fit`` without data range) before fitting."""


class RLSWindupWarning(RuntimeWarning):
    """The recursive-least-squares wind-up safeguard acted.

    With a forgetting factor below one and poor excitation the covariance ``Q``
    grows without bound (estimator wind-up). The safeguard rescales ``Q`` so that
    its trace stays at the configured limit; this warning says it happened.
    """


class NumericalError(NimcError, RuntimeError):
    """A numerical algorithm broke down (e.g. RLS covariance lost positive definiteness)."""


class NotInvertibleError(NimcError, ValueError):
    """The plant has no inverse u = phi(y, y', ..., y^(n)) (eq 3.8) where it was asked for.

    Either the input does not appear in f (df/du is structurally zero) or the Jacobian
    df/du is singular at the point (the implicit function theorem of §3.3 fails).
    """


class NonMinimumPhaseError(NotInvertibleError):
    """The plant's zero dynamics are unstable somewhere in its operating range.

    An exact inverse would cancel the unstable zeros and its input would grow without
    bound while the output tracks: the inverse exists but is not admissible. Raised by
    the exact inverse of a state-space plant, with the operating points and the zeros
    (``points``: a list of :class:`~nimc_toolbox.plants.ZeroDynamics`).

    Parameters
    ----------
    message : str
    points : list of ZeroDynamics, optional
        The operating points with unstable zeros.
    """

    def __init__(self, message: str, points: list | None = None) -> None:
        super().__init__(message)
        self.points = list(points or [])


class NonMinimumPhaseWarning(UserWarning):
    """A learned (fuzzy) inverse is asked of a plant with unstable zero dynamics."""


class NotCompilableError(NimcError, TypeError):
    """A block has no symbolic (CasADi) step, so a loop with it cannot be compiled.

    Raised by ``casadi_step()`` / ``casadi_function()`` of a block whose configuration has
    no symbolic form (e.g. a root-finding inverse or a user-written adaptation law), and
    by ``simulate(engine="casadi")`` for such a controller; ``engine="auto"`` then runs
    the Python loop instead.
    """


class IntegrationError(NimcError, RuntimeError):
    """Advancing a plant failed: the integrator gave up or the state stopped being finite."""


class NoEquilibriumError(NimcError, ValueError):
    """No constant input holds the plant at rest at the requested constant output.

    Raised by :meth:`~nimc_toolbox.plants.Plant.equilibrium` when f(y, 0, ..., 0, u) = 0
    has no root u (inside the plant's ``input_range``), or when the inputs do not act on
    the plant at rest, so the steady input is not determined.
    """


class FileFormatError(NimcError, ValueError):
    """A file is not what it should be.

    Not an archive nimc_toolbox wrote, one of another kind, one written by a newer
    version, or a truncated or corrupt one.

    The message says what the file is; it never suggests loading pickles.
    """


class MissingDependencyError(NimcError, ImportError):
    """An optional dependency is not installed.

    The message names the extra that installs it (``pip install "nimc_toolbox[sweep]"``).
    """


class DataQualityError(NimcError, ValueError):
    """A log of inputs and outputs cannot support identification, and why.

    ``problem`` names the defect: ``"too_short"``, ``"not_increasing"``,
    ``"uneven_sampling"``, ``"gap"``, ``"non_finite"``, ``"no_excitation"``,
    ``"saturation"`` or ``"unsupported"`` (a fit the data cannot hold); the message
    says where (signal, sample, time) and what to do.

    Parameters
    ----------
    message : str
        What is wrong, where, and what to do.
    problem : str, default ""
        The defect's name (above), kept as the ``problem`` attribute.
    """

    def __init__(self, message: str, problem: str = "") -> None:
        super().__init__(message)
        self.problem = problem


class WorkerError(NimcError, RuntimeError):
    """A task run in a worker process failed, or the worker died; the message names the task.

    The task's own exception, where it could travel back, is the ``__cause__``.
    """


class IdentificationError(NimcError, RuntimeError):
    """Identification produced no model that holds the loop (its validation diverged).

    The message lists every attempt (samples, terms per feature, validation error).
    """


class InverseMismatchWarning(UserWarning):
    """A controller's inverse states an operating range that cannot be the plant's.

    E.g. a fuzzy inverse learned in kPa over [175, 423] run on a plant near 1e-3 mol/L:
    the run goes ahead (it may be meant), the warning says what does not match.
    """


class UnitScaleWarning(UserWarning):
    """Relative settings fell back to output units: no operating span was known.

    E.g. an :class:`~nimc_toolbox.controllers.Adaptation` without ``scale`` on an
    inverse that states no ``operating_range``: its thresholds are then fractions of 1
    output unit, which on a plant whose outputs live near 1e-3 or 1e3 means never or
    always.
    """


class ReferencePeriodWarning(UserWarning):
    """A named reference flips before the controller's filter settles.

    ``simulate(..., "square", ...)`` takes the default period (10 time units) whatever
    the filter; the warning names the filter's settling time and the period in its time
    scale (:func:`~nimc_toolbox.references.run_defaults`).
    """


class SensorScaleWarning(UserWarning):
    """A sensor figure as large as the output's whole operating span: a unit slip.

    The measurement noise's sd, the quantiser step or a controller's ``noise_sd`` at or
    above the span (e.g. a sd in % for an output in fractions). The run goes ahead; the
    warning names the output and the ratio.
    """


class ReproductionLaneError(NimcError, RuntimeError):
    """A lane of ``nimc reproduce`` on several processes failed or its process died.

    The message names the lane's (setting, plant) groups and the error it raised.
    """


class ValidationWarning(UserWarning):
    """An identified model stays bounded in its validation but tracks worse than asked."""


class CoverageWarning(UserWarning):
    """A log's outputs span less of the operating region than the inverse is asked for.

    Beyond the logged span the learned inverse extrapolates (its rules there hold no
    samples): the message names the output, the logged and the asked span.
    """


class IllConditionedWarning(UserWarning):
    """A fit is ill-conditioned: the data do not excite every parameter.

    The result is then exact on the data and arbitrary elsewhere (e.g. a huge
    ``cond(P^T P)``).
    """


class FolderRecoveryWarning(UserWarning):
    """An output folder was left half-published by a killed run and has been repaired.

    The message says what was done (the new or the previous report put in place, the
    user's files moved back, an unfinished stage folder removed).
    """


class CompileCacheWarning(RuntimeWarning):
    """The compiled-code cache could not be used, or held a library that failed its check.

    A library whose content hash, owner or permissions differ from what was recorded
    at build time is removed and compiled again; a cache folder that cannot be used
    makes the simulation run another engine (this warning says which).
    """


class NonFiniteWarning(RuntimeWarning):
    """Non-finite numbers were found where a file said there were none (a loaded run).

    The run is then treated as diverged from the first such sample, never as stable.
    """


class ConcurrentUseError(NimcError, RuntimeError):
    """A controller was stepped or reset from a second thread while another was inside.

    A controller holds the state of one closed loop; give each thread its own copy.
    """
