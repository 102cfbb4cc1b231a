"""Off-line identification of the fuzzy inverse (§3.6, §4.1.1), in the plant's own scales.

The recipe (:class:`IdentificationRecipe`; every default is a multiple of a scale of the
plant or the filter, see docs/identification.md for the measurement behind each):

1. **Region.** The plant's ``operating_range`` widened ``amplitude_scale`` (2) times
   about its middle, but only as far as the input limits in force (the plant's
   ``input_range`` within ``u_limit``) hold the plant at rest with headroom
   (:func:`~nimc_toolbox.design._scales.feasible_region`), checked before any run; the
   reason is reported when it cannot be widened, an error raised when even the
   operating range cannot be held.
2. **Reference.** Random steps that alternate in sign around the region's middle, with
   magnitudes uniform in [0.25, 1] times its half span, each held for a duration drawn
   from ``hold`` (multiples of the filter's 2 % settling time ts).
3. **Excitation run.** A closed-loop run of NIMC with the *exact* inverse of the
   identification plant under the input limits in force, once without noise to measure
   the input's spread, then again with Gaussian noise of ``noise_ratio`` times that spread
   added to the input (clipped to the limits). Where the exact inverse cannot hold the
   plant under the limits, the excitation filter is slowed down (F(ks), k = 2, 4: the
   same inverse asks less of the input) before giving up with the reason.
4. **Features** that produced every applied input are rebuilt (general learning,
   Fig. 3.9): for the dissertation formulation (eq 3.26) the backward differences of
   the measured outputs; for the robust one the mid-interval state and mean highest
   derivative of the model's states. The applied inputs are the targets.
5. **Fit.** One FBF expansion per plant input (``n_mf`` Gaussians per feature, eq 2.16
   width ``sigma``) by batch least squares (``solver``); fit error, cond(P^T P) reported.
6. **Samples from coverage.** The run lasts at least ``min_steps`` reference steps and
   :func:`default_samples` (six samples per rule up to 1000 rules, two beyond); while a
   fewer than ``min_covered`` (80 %) of the rules have a support (effective samples,
   :mod:`~nimc_toolbox.design._coverage`) of ``min_support``, the run is doubled, up to
   ``max_samples``; the rules and terms (< 1 % of the samples) that still lack data are
   reported.
7. **Validation.** The fuzzy NIMC runs on a held-out reference over the operating range
   against the exact-inverse NIMC (:mod:`~nimc_toolbox.design._check`): it passes
   within 10x the exact inverse's normalised MSE or below 1e-4. On failure the
   identification is refined within ``refine`` attempts (twice the samples, the same data
   with a ridge of :data:`REFINE_RIDGE` if the fit had none, then one and two more terms
   per feature) and the best-validated model is returned with every attempt recorded; a
   model whose validation diverged raises :class:`~nimc_toolbox.exceptions.IdentificationError`.

:meth:`IdentificationRecipe.dissertation` is the first release's fixed recipe, which
``nimc reproduce`` uses: dt 0.01 s, holds of 0.5-2 s, :func:`default_samples` samples, the
region twice the operating range, no growth and no refinement (validation measured).

Samples (the measurements behind :func:`default_samples`): the seed used 300 for its
pendulum models (125 rules); with 300 samples and the seed's 1.5 s filter the inverted
pendulum's data covered theta in [0, 0.30] only, and the loop then ran on an
extrapolation. A third-order plant's 625 rules with 1250 samples left the terms of its
third derivative with fewer than 1 % of the samples (cond(P^T P) 4.7e23, divergence at
10 s); with 4000 the fuzzy NIMC tracked like the exact inverse (MSE 2.1e-7 against
2.2e-7). The input noise is half the clean input's spread (with a tenth of it
cond(P^T P) was 30 times larger on the inverted pendulum).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from .._threads import one_blas_thread
from .._validation import check_choice, check_int, check_positive
from ..controllers import (
    NIMC,
    ExactInverse,
    Formulation,
    FuzzyInverse,
    input_limits,
    interval_features,
    realized_features,
    realized_weights,
)
from ..exceptions import (
    IdentificationError,
    IllConditionedWarning,
    InvalidParameterError,
    ValidationWarning,
)
from ..filters import FilterSpec
from ..fuzzy import LSQ_SOLVERS, PRIORS, FBFRegressor, fit_shared
from ..plants import Plant, make_stepper
from ..references import initial_state
from ..simulation import SimResult, simulate
from ._check import Validation, validate_inverse
from ._coverage import Coverage, model_coverage, sparse_terms_note
from ._noisy_input import NoisyInput
from ._scales import (
    Region,
    alternating_steps,
    excitation_limits,
    feasible_region,
    filter_settling_time,
    stretch_filter,
)

__all__ = [
    "DT_PER_SETTLING",
    "ILL_CONDITIONED",
    "IdentificationRecipe",
    "IdentificationResult",
    "NoisyInput",
    "default_samples",
    "identification_region",
    "identify",
    "random_steps",
]


def default_samples(n_rules: int) -> int:
    """The identification's default number of samples for a model of ``n_rules`` rules.

    ``max(1000, 6 n_rules)`` up to 1000 rules, ``2 n_rules`` beyond (module docstring).
    """
    per_rule = 6 if n_rules <= 1000 else 2
    return max(1000, per_rule * n_rules)


DT_PER_SETTLING = 150
"""Default identification samples per filter settling time (ts / dt) when the recipe
gives no ``dt``: the dissertation's ratio (ts = 1.5 s at dt = 0.01 s)."""

ILL_CONDITIONED = 1e14
"""cond(P^T P) from which :func:`identify` warns (the dissertation's plants fit at 1e10-3e13)."""

REFINE_RIDGE = 1.0
"""The ridge of the refinement after twice the samples failed too (same data): a furnace
(T' = -(T - 300)/2 + 150 sqrt(u), hours) failed at nMSE 7.7e-3 after four attempts by
eq 2.41-2.42 and passed at 2.4e-4 (exact 2.3e-4) with it, at the third."""


@dataclass(frozen=True)
class IdentificationRecipe:
    """Settings of :func:`identify` (see the module docstring).

    Parameters
    ----------
    n_samples : int, optional
        Training pairs, >= 10, exactly (no growth). Default from coverage: at least
        :func:`default_samples` and ``min_steps`` reference steps, doubled while a rule
        lacks support, up to ``max_samples``.
    dt : float, optional
        Sampling period of the identification runs (s), > 0; give the loop's own.
        Default the filter's settling time / :data:`DT_PER_SETTLING`.
    hold : (float, float), default (1/3, 4/3)
        Range of the random hold time of each reference step, 0 < low <= high, in
        ``time_unit``.
    time_unit : {"settling", "seconds"}, default "settling"
        Unit of ``hold``: the filter's 2 % settling time (the largest over its
        channels), or seconds (the first release's reading).
    amplitude_scale : float, default 2.0
        How many times the operating range is widened about its middle to give the
        region the steps span (when ``region`` is not given, and as far as the input
        limits allow), > 0.
    noise_ratio : float, default 0.5
        Standard deviation of the input noise relative to the clean run's input spread,
        >= 0.
    noise_hold : int, default 1
        Samples each noise value is held, >= 1.
    formulation : Formulation or str, default "robust"
        The NIMC formulation of the runs and of the features ("robust" or
        "dissertation").
    integrator : str, default "rk_checked"
        Plant integrator of the runs (see :func:`~nimc_toolbox.plants.make_stepper`;
        ``"rk_checked"``, :func:`~nimc_toolbox.simulate`'s default, compiles; it was
        "cvodes").
    n_mf : int, default 5
        Gaussian terms per feature of each FBF model.
    sigma : float, optional
        Width of the Gaussians (eq 2.16, normalised units); default the centre spacing.
    margin : float, default 0.1
        Widening of each feature's data range, as a fraction of its span.
    random_state : int, default 0
        Seed of the random steps (plus one: of the noise; plus two: of the validation
        reference), >= 0.
    region : sequence of (float, float), optional
        Output region the training data span, one (low, high) per output (or one pair
        for all); default the plant's operating range times ``amplitude_scale``.
    min_steps : int, default 16
        The excitation run holds at least this many reference steps (about 13 settling
        times with the default holds), >= 0.
    min_support : float, default 1.0
        Effective samples a rule's support should hold (coverage), >= 0.
    min_covered : float, default 0.8
        The run grows until this fraction of the rules holds ``min_support`` (measured:
        the edge rules of a Gaussian partition fill slowly, the pendulum's 125 rules
        reached 69 % at 1000 samples, 90 % at 4000, 94 % at 8000), in (0, 1].
    max_samples : int, optional
        Sample budget of the coverage growth, >= 10; default 8 times the first run's.
    grow : bool, default True
        Grow the run for coverage (False: the first run's samples).
    validate : bool, default True
        Validate the model in closed loop before returning it.
    refine : int, default 4
        Further attempts when the validation fails, >= 0 (module docstring, step 7).
    refine_ridge : float > 0 or None, default :data:`REFINE_RIDGE`
        The second refinement's ridge when ``ridge`` is None; None skips that attempt.
    validation_ratio, validation_floor : float, default 10.0, 1e-4
        The validation passes with nMSE <= max(ratio x exact inverse's nMSE, floor).
    ridge, ridge_prior : float > 0, "gcv" or None; {"affine", "zero"}, default None, "affine"
        ``FBFRegressor.fit``'s Tikhonov term on the consequents toward an affine fit of
        the data at each rule's centre (or zero), in samples. None: eq 2.41-2.42's least
        squares. docs/identification.md: a heater whose fuzzy NIMC runs away on a
        weaker plant without it, and holds with 1.0.
    solver : {"auto", "qr", "svd", "cholesky"}, default "auto"
        The fits' least squares (:meth:`FBFRegressor.fit`; "qr": eq 2.42 as written).

    Raises
    ------
    InvalidParameterError
        For a setting outside the ranges above.
    """

    n_samples: int | None = None
    dt: float | None = None
    hold: tuple[float, float] = (1.0 / 3.0, 4.0 / 3.0)
    time_unit: Literal["settling", "seconds"] = "settling"
    amplitude_scale: float = 2.0
    noise_ratio: float = 0.5
    noise_hold: int = 1
    formulation: Formulation | str = "robust"
    integrator: str = "rk_checked"
    n_mf: int = 5
    sigma: float | None = None
    margin: float = 0.1
    random_state: int = 0
    region: tuple[tuple[float, float], ...] | None = None
    min_steps: int = 16
    min_support: float = 1.0
    min_covered: float = 0.8
    max_samples: int | None = None
    grow: bool = True
    validate: bool = True
    refine: int = 4
    refine_ridge: float | None = REFINE_RIDGE
    validation_ratio: float = 10.0
    validation_floor: float = 1e-4
    ridge: float | str | None = None
    ridge_prior: str = "affine"
    solver: str = "auto"

    @classmethod
    def dissertation(cls, **overrides: Any) -> IdentificationRecipe:
        """The first release's fixed recipe (what ``nimc reproduce`` identifies with).

        dt = 0.01 s, holds of 0.5-2 s, :func:`default_samples` samples, no coverage
        growth, no refinement (the validation is still measured and a diverged one
        raises).

        Parameters
        ----------
        **overrides
            Any other field (e.g. ``formulation``, ``integrator``).

        Returns
        -------
        IdentificationRecipe
        """
        base: dict[str, Any] = {
            "dt": 0.01,
            "hold": (0.5, 2.0),
            "time_unit": "seconds",
            "min_steps": 0,
            "grow": False,
            "refine": 0,
        }
        return cls(**(base | overrides))

    def __post_init__(self) -> None:
        check_int(self.random_state, "random_state", minimum=0)
        if self.region is not None:
            pairs = np.asarray(self.region, dtype=float)
            pairs = pairs.reshape(1, 2) if pairs.shape == (2,) else pairs
            if pairs.ndim != 2 or pairs.shape[1] != 2:
                raise InvalidParameterError(
                    f"region must be (low, high) pairs, one per output, got {self.region!r}"
                )
            if not (np.all(np.isfinite(pairs)) and np.all(pairs[:, 0] < pairs[:, 1])):
                raise InvalidParameterError(
                    f"region pairs must be finite with low < high, got {self.region!r}"
                )
            object.__setattr__(self, "region", tuple(map(tuple, pairs.tolist())))
        if self.n_samples is not None:
            check_int(self.n_samples, "n_samples", minimum=10)
        if self.max_samples is not None:
            check_int(self.max_samples, "max_samples", minimum=10)
        if self.dt is not None:
            check_positive(self.dt, "dt")
        lo, hi = self.hold
        if not 0 < lo <= hi:
            raise InvalidParameterError(
                f"hold must be (low, high) with 0 < low <= high, got {self.hold}"
            )
        if self.time_unit not in ("settling", "seconds"):
            raise InvalidParameterError(
                f"time_unit must be 'settling' or 'seconds', got {self.time_unit!r}"
            )
        check_positive(self.amplitude_scale, "amplitude_scale")
        check_int(self.noise_hold, "noise_hold", minimum=1)
        check_int(self.min_steps, "min_steps", minimum=0)
        check_int(self.refine, "refine", minimum=0)
        if self.refine_ridge is not None:
            check_positive(self.refine_ridge, "refine_ridge")
        check_int(self.n_mf, "n_mf", minimum=2)
        for name in ("validation_ratio", "validation_floor"):
            check_positive(getattr(self, name), name)
        if not 0 < self.min_covered <= 1:
            raise InvalidParameterError(f"min_covered must lie in (0, 1], got {self.min_covered!r}")
        if not self.min_support >= 0:
            raise InvalidParameterError(f"min_support must be >= 0, got {self.min_support!r}")
        if self.ridge is not None and self.ridge != "gcv":
            check_positive(self.ridge, "ridge")
        for name, choices in (("ridge_prior", PRIORS), ("solver", LSQ_SOLVERS)):
            if getattr(self, name) not in choices:
                raise InvalidParameterError(
                    f"{name} must be one of {list(choices)}, got {getattr(self, name)!r}"
                )
        for name in ("grow", "validate"):
            if not isinstance(getattr(self, name), bool):
                raise InvalidParameterError(
                    f"{name} must be True or False, got {getattr(self, name)!r}"
                )
        if self.noise_ratio < 0:
            raise InvalidParameterError(f"noise_ratio must be >= 0, got {self.noise_ratio}")
        form = check_choice(Formulation, self.formulation, "formulation")
        object.__setattr__(self, "formulation", form)


@dataclass(frozen=True)
class IdentificationResult:
    """What :func:`identify` learned and how well.

    Attributes
    ----------
    inverse : FuzzyInverse
    features : numpy.ndarray of shape (n_pairs, q, n + 1)
        Training features (rebuilt from the measured outputs).
    targets : numpy.ndarray of shape (n_pairs, q)
        Applied inputs.
    fit_rms : list of float
        RMS fit error per model, on the training data.
    relative_fit_rms : list of float
        ``fit_rms`` divided by the RMS of the targets.
    cond : list of float
        cond(P^T P) per model (``inf``: some rules were never excited).
    rank : list of int
    run : SimResult
        The noisy closed-loop run the data came from.
    recipe : IdentificationRecipe
    validation : Validation or None
        The closed-loop check of the returned model (None: ``validate=False``):
        normalised MSE against the exact inverse's, pass or fail.
    coverage : list of Coverage
        Per model: each rule's support, the covered fraction, terms lacking data.
    attempts : tuple of dict
        Every identification tried (samples, n_mf, validation nMSE, passed), in order.
    region : tuple of (float, float)
        The output region the data span.
    dt : float
        Sampling period of the runs (s).
    hold : (float, float)
        Hold times of the reference steps (s).
    notes : tuple of str
        What the recipe could not do as asked (narrower region, slower excitation,
        terms that lack data, failed validation).
    """

    inverse: FuzzyInverse
    features: np.ndarray
    targets: np.ndarray
    fit_rms: list[float]
    relative_fit_rms: list[float]
    cond: list[float]
    rank: list[int]
    run: SimResult = field(repr=False)
    recipe: IdentificationRecipe = field(default_factory=IdentificationRecipe)
    validation: Validation | None = None
    coverage: list[Coverage] = field(default_factory=list, repr=False)
    attempts: tuple[dict[str, Any], ...] = ()
    region: tuple[tuple[float, float], ...] = ()
    dt: float = math.nan
    hold: tuple[float, float] = (math.nan, math.nan)
    notes: tuple[str, ...] = ()


def identification_region(
    plant: Plant, recipe: IdentificationRecipe
) -> tuple[np.ndarray, np.ndarray]:
    """(middle, half span) per output of the region the recipe asks for (before limits).

    :func:`identify` narrows it to what the input limits hold
    (:func:`~nimc_toolbox.design._scales.feasible_region`).
    """
    if recipe.region is not None:
        pairs = np.broadcast_to(np.asarray(recipe.region, dtype=float), (plant.n_outputs, 2))
        lo, hi = pairs[:, 0], pairs[:, 1]
        return 0.5 * (lo + hi), 0.5 * (hi - lo)
    lo, hi = np.array(plant.operating_range, dtype=float).T
    return 0.5 * (lo + hi), recipe.amplitude_scale * 0.5 * (hi - lo)


def random_steps(
    plant: Plant,
    n_samples: int,
    recipe: IdentificationRecipe,
    *,
    dt: float | None = None,
    hold: tuple[float, float] | None = None,
    region: Region | None = None,
) -> np.ndarray:
    """The recipe's reference: random levels held for random durations.

    Steps alternate in sign about the middle of the region, with magnitudes uniform in
    [0.25, 1] times its half span.

    Parameters
    ----------
    plant : Plant
        The identification plant.
    n_samples : int
        Number of samples N after the first.
    recipe : IdentificationRecipe
        Its ``region``, ``amplitude_scale``, ``random_state`` and (unless given here)
        ``hold`` and ``dt`` are used.
    dt : float, optional
        Sampling period (s); default ``recipe.dt`` (0.01 s when it is None).
    hold : (float, float), optional
        Hold times (s); default ``recipe.hold`` read as seconds.
    region : Region, optional
        The region to span; default :func:`identification_region`.

    Returns
    -------
    numpy.ndarray of shape (N + 1, q)
        Row 0 is the middle of the region.
    """
    if region is None:
        offset, amp = identification_region(plant, recipe)
    else:
        offset, amp = region.middle, region.half_span
    dt = dt if dt is not None else (recipe.dt or 0.01)
    hold = hold if hold is not None else recipe.hold
    return alternating_steps(offset, amp, n_samples, hold, dt, recipe.random_state)


@one_blas_thread()
def identify(
    plant: Plant,
    filter: FilterSpec,
    recipe: IdentificationRecipe | None = None,
    structure: list[list[tuple[int, int]]] | None = None,
    *,
    u_limit: Any = None,
) -> IdentificationResult:
    """Identify a :class:`FuzzyInverse` of ``plant`` from closed-loop data (module docstring).

    Parameters
    ----------
    plant : Plant
        The identification plant (Table 4.1's in the seed's scenarios).
    filter : control.TransferFunction or sequence of them
        The reference filter of the loop the data come from.
    recipe : IdentificationRecipe, optional
    structure : list of lists of (channel, level), optional
        The D entries each model takes (default all; eq 4.12 for the robot via
        :func:`~nimc_toolbox.controllers._fuzzy_inverse.seed_robot_structure`).
    u_limit : float, sequence or (low, high) pairs, optional
        The input limits of the loop the model is for (as :class:`NIMC` takes them):
        the region is checked against them and the excitation obeys them.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    InvalidParameterError
        If the region cannot be held within the input limits, or no excitation run
        stays bounded.
    IdentificationError
        If the validation of every attempt diverged.

    Warns
    -----
    ValidationWarning
        When the best model stays bounded but fails the validation's tolerance.
    IllConditionedWarning
        For a model with cond(P^T P) >= :data:`ILL_CONDITIONED`.
    """
    recipe = recipe or IdentificationRecipe()
    q, n = plant.n_outputs, plant.order
    ts = filter_settling_time(filter, q)
    dt = recipe.dt if recipe.dt is not None else ts / DT_PER_SETTLING
    unit = ts if recipe.time_unit == "settling" else 1.0
    hold = (recipe.hold[0] * unit, recipe.hold[1] * unit)
    limits = excitation_limits(plant, u_limit)
    region = feasible_region(plant, recipe.amplitude_scale, limits, recipe.region)
    notes = [f"region: {region.note}"] if region.note else []
    full = [(j, i) for j in range(q) for i in range(n + 1)]
    widths = [len(s) for s in structure] if structure is not None else [len(full)] * q
    mean_hold = 0.5 * (hold[0] + hold[1]) / dt
    first = recipe.n_samples or max(
        default_samples(max(recipe.n_mf**w for w in widths)),
        math.ceil(recipe.min_steps * mean_hold),
    )
    budget = recipe.max_samples or 8 * first
    grow = recipe.grow and recipe.n_samples is None
    # the excitation and the validation run under the limits the loop will apply (u_limit):
    # an unlimited loop drives a model that accepts them into inputs outside input_range,
    # and a model trained without such inputs fails there (README's tank, input_range
    # (0, inf): fuzzy NIMC MSE 1.2e-5 with the excitation clipped to the range against
    # 4.2e-8 without; exact inverse 3.9e-8). Only where the exact inverse cannot hold the
    # plant so (its input leaves what the plant can give) is the excitation run under the
    # plant's input_range, with the filter slowed 1, 2, 4 times.
    loop = input_limits(u_limit, len(plant.inputs))
    loop_limits = (np.asarray(loop.low, dtype=float), np.asarray(loop.high, dtype=float))
    loop_bounded = bool(np.isfinite(loop_limits[0]).any() or np.isfinite(loop_limits[1]).any())
    range_bounded = bool(np.isfinite(limits[0]).any() or np.isfinite(limits[1]).any())
    ctx = _Context(
        plant,
        filter,
        recipe,
        structure,
        dt,
        hold,
        region,
        loop_limits if loop_bounded else None,
        limits if range_bounded else None,
    )
    val_steps = max(12, recipe.min_steps // 2)
    val_n = math.ceil(val_steps * mean_hold)
    rg, n_mf0, twice = recipe.ridge, recipe.n_mf, min(2 * first, budget)
    plan = [(first, n_mf0, rg), (twice, n_mf0, rg)]
    if rg is None and recipe.refine_ridge is not None:  # the same data, shrunk (no new run)
        plan += [(twice, n_mf0, recipe.refine_ridge)]
    plan += [(twice, n_mf0 + k, rg) for k in (1, 2)]
    plan += [(min(4 * first, budget), n_mf0 + 1, rg)]
    attempts: list[dict[str, Any]] = []
    best: tuple[float, _Fitted, Validation | None] | None = None
    for N, n_mf, ridge in plan[: 1 + recipe.refine]:
        if max(n_mf**w for w in widths) > 20_000:
            break  # the fit's memory (FBFRegressor's limit) ends the refinement
        fitted = ctx.fit(N, n_mf, grow, budget, ridge)
        val = None
        if recipe.validate:
            val = validate_inverse(
                plant,
                filter,
                fitted.inverse,
                dt=dt,
                hold=hold,
                n_samples=val_n,
                formulation=recipe.formulation.value,
                integrator=recipe.integrator,
                u_limit=ctx.excitation_u_limit(),
                seed=recipe.random_state + 2,
                ratio=recipe.validation_ratio,
                floor=recipe.validation_floor,
            )
        score = val.nmse if val is not None else 0.0
        attempts.append(
            {
                "n_samples": int(fitted.targets.shape[0]),
                "n_mf": n_mf,
                "ridge": ridge,
                "rules": fitted.inverse.n_rules,
                "covered": [c.covered for c in fitted.coverage],
                "validation_nmse": None if val is None else val.nmse,
                "exact_nmse": None if val is None else val.exact_nmse,
                "passed": None if val is None else val.passed,
            }
        )
        if best is None or score < best[0]:
            best = (score, fitted, val)
        if val is None or val.passed:
            break
    assert best is not None
    _, fitted, val = best
    tried = "; ".join(
        f"{a['n_samples']} samples, n_mf {a['n_mf']}: nMSE {a['validation_nmse']:.3g}"
        f" (exact {a['exact_nmse'] if a['exact_nmse'] is None else format(a['exact_nmse'], '.3g')})"
        for a in attempts
        if a["validation_nmse"] is not None
    )
    if val is not None and not np.isfinite(val.nmse):
        raise IdentificationError(
            f"identify: every model's closed-loop validation diverged ({val.cause}); tried "
            f"{tried}. Give IdentificationRecipe(region=..., n_samples=..., n_mf=...) or "
            "check the plant's operating_range and input limits"
        )
    notes += fitted.notes
    if val is not None and not val.passed:
        notes.append(f"validation failed: nMSE {val.nmse:.3g} > {val.tolerance:.3g}; tried {tried}")
        warnings.warn(
            ValidationWarning(
                f"identify: the fuzzy NIMC's validation nMSE {val.nmse:.3g} exceeds "
                f"{val.tolerance:.3g} (10x the exact inverse's, or the floor); tried {tried}"
            ),
            stacklevel=3,  # identify's caller, past one_blas_thread's wrapper
        )
    for k, model in enumerate(fitted.inverse.models):
        if not model.cond_ < ILL_CONDITIONED:
            X = fitted.inverse.features(fitted.features, k)
            names = [plant.outputs[j] + "'" * lv for j, lv in fitted.inverse.structure[k]]
            why = sparse_terms_note(model, X, names)
            warnings.warn(
                IllConditionedWarning(
                    f"identify: model {k} (input {plant.inputs[k]!r}) is ill-conditioned: "
                    f"cond(P^T P) = {model.cond_:.3g}, rank {model.rank_} of "
                    f"{model.n_rules_} rules; {why}"
                ),
                stacklevel=3,
            )
    return IdentificationResult(
        fitted.inverse,
        fitted.features,
        fitted.targets,
        fitted.fit_rms,
        fitted.relative_fit_rms,
        fitted.cond,
        fitted.rank,
        fitted.run,
        recipe,
        validation=val,
        coverage=fitted.coverage,
        attempts=tuple(attempts),
        region=region.pairs(),
        dt=float(dt),
        hold=(float(hold[0]), float(hold[1])),
        notes=tuple(notes),
    )


def _pairs(limits: tuple[np.ndarray, np.ndarray]) -> list[tuple[float, float]]:
    return [(float(a), float(b)) for a, b in zip(*limits, strict=True)]


@dataclass
class _Fitted:
    inverse: FuzzyInverse
    features: np.ndarray
    targets: np.ndarray
    fit_rms: list[float]
    relative_fit_rms: list[float]
    cond: list[float]
    rank: list[int]
    run: SimResult
    coverage: list[Coverage]
    notes: list[str]


@dataclass
class _Context:
    """One identification's fixed settings; :meth:`fit` makes one model."""

    plant: Plant
    filter: FilterSpec
    recipe: IdentificationRecipe
    structure: list[list[tuple[int, int]]] | None
    dt: float
    hold: tuple[float, float]
    region: Region
    limits: tuple[np.ndarray, np.ndarray] | None
    fallback: tuple[np.ndarray, np.ndarray] | None = None
    """Limits to excite under when the loop's own do not hold the plant (``input_range``)."""
    _clean: tuple[tuple[np.ndarray, np.ndarray] | None, float, np.ndarray] | None = None
    """(limits, filter stretch, input spread) of the clean excitation run, once measured."""
    _runs: dict[int, tuple] = field(default_factory=dict)
    """:meth:`excite`'s runs by N (a refit with a ridge reuses its attempt's data)."""

    def excitation_u_limit(self) -> list[tuple[float, float]] | None:
        """The limits the excitation ran under (the validation uses the same)."""
        if self._clean is None or self._clean[0] is None:
            return None
        return _pairs(self._clean[0])

    def excite(self, N: int) -> tuple[SimResult, np.ndarray, np.ndarray, list[str]]:
        """The noisy excitation run of N pairs: (run, features D, targets U, notes)."""
        plant, recipe, dt, q = self.plant, self.recipe, self.dt, self.plant.n_outputs
        form = recipe.formulation.value
        lead = realized_weights(plant.order, form)[1]
        steps = N + lead  # one extra sample closes the last interval's window
        notes: list[str] = []
        rng = np.random.default_rng(recipe.random_state + 1)
        levels = rng.standard_normal((-(-steps // recipe.noise_hold), q))
        noise = np.repeat(levels, recipe.noise_hold, axis=0)[:steps]
        tries: list[tuple[tuple[np.ndarray, np.ndarray] | None, float]] = [(self.limits, 1.0)]
        if self.limits is not None:
            tries += [(self.limits, 2.0), (self.limits, 4.0)]
        if self.fallback is not None and self.limits is None:
            tries += [(self.fallback, k) for k in (1.0, 2.0, 4.0)]
        if self._clean is not None:  # the input's spread is measured once, on the first run
            tries = [(self._clean[0], self._clean[1])]
        clean = noisy = None
        for lim, k in tries:
            u_limit = None if lim is None else _pairs(lim)
            hold = (self.hold[0] * k, self.hold[1] * k)
            r = random_steps(plant, steps, recipe, dt=dt, hold=hold, region=self.region)
            x0 = initial_state(plant, r[0])
            filt = self.filter if k == 1.0 else stretch_filter(self.filter, q, k)

            def run(
                noise: np.ndarray,
                filt: Any = filt,
                r: np.ndarray = r,
                x0: np.ndarray = x0,
                lim: Any = lim,
                u_limit: Any = u_limit,
            ) -> SimResult:
                inner = NIMC(filt, ExactInverse(plant), formulation=form, u_limit=u_limit)
                return simulate(
                    plant,
                    NoisyInput(inner, noise, lim),
                    r,
                    dt,
                    steps * dt,
                    recipe.integrator,
                    x0=x0,
                )

            if self._clean is None:
                clean = run(np.zeros((steps, q)))
                if clean.diverged:
                    notes.append(
                        f"excitation: the exact inverse under the input limits diverged with "
                        f"the filter slowed {k:g}x at t = {clean.t_diverged:.3g} s ({clean.cause})"
                    )
                    continue
                spread = clean.u[1:].std(axis=0)
            else:
                spread = self._clean[2]
            noisy = run(noise * recipe.noise_ratio * spread)
            if not noisy.diverged:
                self._clean = (lim, k, spread)
                break
            notes.append(
                f"excitation: the noisy run diverged with the filter slowed {k:g}x at "
                f"t = {noisy.t_diverged:.3g} s ({noisy.cause})"
            )
        if self._clean is None or noisy is None or noisy.diverged:
            last = noisy if noisy is not None else clean
            when = None if last is None else last.t_diverged
            raise InvalidParameterError(
                f"every identification run with the exact inverse diverged (the last at "
                f"t = {'?' if when is None else format(when, '.3g')} s): "
                f"{'; '.join(notes)}; its reference spans {self.region.pairs()}: give the "
                "plant an operating_range, or IdentificationRecipe(region=...), where the "
                "plant can be driven within the input limits, or try another integrator"
            )
        lim, k = self._clean[0], self._clean[1]
        if lim is not None and self.limits is None:
            notes.append("excitation: under the plant's input_range (the unlimited loop left it)")
        if k != 1.0:
            notes.append(
                f"excitation: the filter was slowed {k:g}x to stay within the input limits"
            )
        U = noisy.u[1 : N + 1]
        if recipe.formulation is Formulation.DISSERTATION:  # backward differences: exact there
            D = realized_features(noisy.y, dt, plant.order, form)[:N]
        else:  # the states behind the run (replayed open loop: the same inputs, the same path)
            _, X = make_stepper(plant, dt, recipe.integrator).run(U, x0)
            D = interval_features(X, dt, q, plant.order)
        return noisy, D, U, notes

    def fit(self, N: int, n_mf: int, grow: bool, budget: int, ridge: Any) -> _Fitted:
        """Excite, fit and measure coverage; double N while coverage lacks (``grow``)."""
        while True:
            fitted = self._fit_once(N, n_mf, ridge)
            enough = all(c.covered >= self.recipe.min_covered for c in fitted.coverage)
            if not grow or enough or 2 * N > budget:
                break
            N *= 2
        lacking = [t for c in fitted.coverage for t in c.sparse_terms]
        thin = [c for c in fitted.coverage if c.covered < 1.0]
        if lacking or thin:
            share = ", ".join(f"{c.covered:.0%}" for c in fitted.coverage)
            fitted.notes.append(
                f"coverage after {N} samples: rules with >= {self.recipe.min_support:g} "
                f"effective samples {share}"
                + (f"; terms lacking data: {'; '.join(lacking)}" if lacking else "")
            )
        return fitted

    def _fit_once(self, N: int, n_mf: int, ridge: Any) -> _Fitted:
        plant, recipe = self.plant, self.recipe
        q, n = plant.n_outputs, plant.order
        if N not in self._runs:
            self._runs[N] = self.excite(N)
        noisy, D, U, notes = self._runs[N]
        notes = list(notes)
        models = [
            FBFRegressor(n_mf=n_mf, sigma=recipe.sigma, margin=recipe.margin) for _ in range(q)
        ]
        ranges = {"operating_range": plant.operating_range, "input_range": plant.input_range}
        inverse = FuzzyInverse(models, q, n, self.structure, **ranges)
        how = {"solver": recipe.solver, "prior": recipe.ridge_prior}
        shared: dict[tuple, list[int]] = {}  # models on the same features share a factor
        for k, s in enumerate(inverse.structure):
            shared.setdefault(tuple(s), []).append(k)
        for ks in shared.values():
            X = inverse.features(D, ks[0])
            if ridge is None:
                fit_shared([inverse.models[k] for k in ks], X, U[:, ks], solver=recipe.solver)
            else:  # a ridge solves model by model (GCV may choose each its strength)
                for k in ks:
                    inverse.models[k].fit(X, U[:, k], ridge=ridge, **how)
        fit_rms, rel, cond, rank, cover = [], [], [], [], []
        for k, model in enumerate(inverse.models):
            X = inverse.features(D, k)
            fit_rms.append(model.fit_residual_rms_)
            rel.append(model.fit_residual_rms_ / float(np.sqrt(np.mean(U[:, k] ** 2))))
            cond.append(model.cond_)
            rank.append(model.rank_)
            names = [plant.outputs[j] + "'" * lv for j, lv in inverse.structure[k]]
            cover.append(model_coverage(model, X, names, min_support=recipe.min_support))
        return _Fitted(inverse, D, U, fit_rms, rel, cond, rank, noisy, cover, notes)
