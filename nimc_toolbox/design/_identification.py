"""Off-line identification of the fuzzy inverse (§3.6, §4.1.1): one seeded recipe for all plants.

The recipe (fixed before any result was looked at, and the same for every plant):

1. A reference of random steps that alternate in sign around the middle of the
   region to learn, with magnitudes uniform in [0.25, 1] times the region's half
   span, each held for a duration drawn from ``hold``: every run goes both ways, so
   the data cover negative and positive velocities alike. The region is
   ``IdentificationRecipe.region`` (one (low, high) per output) when given, else the
   plant's ``operating_range`` widened ``amplitude_scale`` times about its middle
   (for the dissertation's plants: the standard references' levels, twice).
2. A closed-loop run of NIMC with the *exact* inverse of the identification plant
   (the open-loop inverted pendulum falls over), in the chosen formulation and
   integrator, once without noise to measure the input's spread, then again with
   Gaussian noise of ``noise_ratio`` times that spread added to the input, a new value
   every ``noise_hold`` samples (default every sample).
3. The features that produced every applied (noisy) input are rebuilt (general
   learning, Fig. 3.9): for the dissertation formulation (eq 3.26) the backward differences of the
   measured outputs (:func:`~nimc_toolbox.controllers._features.realized_features`,
   exact under the dissertation's discretisation); for the robust one the mid-interval state
   and mean highest derivative of the model's states
   (:func:`~nimc_toolbox.controllers._features.interval_features`), which is what the
   robust loop feeds the inverse. The applied inputs are the targets.
4. One FBF expansion per plant input (``n_mf`` Gaussians per feature on [-6, 6],
   eq 2.16 width ``sigma``) is fitted by batch least squares; the fit error and
   cond(P^T P) are reported.

Samples: the seed used 300 for its pendulum models (125 rules). The default
(:func:`default_samples`) is at least 1000 (10 s at dt = 0.01 s), which lets the
outputs swing both ways several times (with 300 samples and the seed's 1.5 s filter the
inverted pendulum's data covered theta in [0, 0.30] only, and the loop then ran on an
extrapolation); six samples per rule up to 1000 rules (a third-order plant's 625
rules: 3750; with 1250 the terms of its third derivative had fewer than 1 % of the
samples, cond(P^T P) was 4.7e23 and the loop diverged at 10 s; with 4000 the fuzzy NIMC
tracked like the exact inverse, MSE 2.1e-7 against 2.2e-7); two per rule beyond (6250
for the robot's 3125-rule model of eq 4.12, whose fit is an SVD of about 15 s). Steps
go up to twice the standard amplitude and are held 0.5-2 s; the input noise is half the
clean input's spread (with a tenth of it cond(P^T P) was 30 times larger on the
inverted pendulum).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .._validation import check_choice, check_int, check_positive
from ..controllers import (
    NIMC,
    Controller,
    ExactInverse,
    Formulation,
    FuzzyInverse,
    Instrumented,
    ReferenceShaping,
    interval_features,
    realized_features,
    realized_weights,
)
from ..exceptions import IllConditionedWarning, InvalidParameterError
from ..filters import FilterSpec
from ..fuzzy import FBFRegressor
from ..plants import Plant, make_stepper
from ..references import initial_state
from ..simulation import SimResult, simulate

__all__ = [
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


ILL_CONDITIONED = 1e14
"""cond(P^T P) from which :func:`identify` warns (the dissertation's plants fit at 1e10-3e13)."""


@dataclass(frozen=True)
class IdentificationRecipe:
    """Settings of :func:`identify` (see the module docstring).

    Parameters
    ----------
    n_samples : int, optional
        Training pairs, >= 10; default max(1000, 2 x the largest rule count).
    dt : float, default 0.01
        Sampling period of the identification runs (s), > 0.
    hold : (float, float), default (0.5, 2.0)
        Range (s) of the random hold time of each reference step, 0 < low <= high.
    amplitude_scale : float, default 2.0
        How many times the operating range is widened about its middle to give the
        region the steps span (when ``region`` is not given), > 0.
    noise_ratio : float, default 0.5
        Standard deviation of the input noise relative to the clean run's input spread,
        >= 0.
    noise_hold : int, default 1
        Samples each noise value is held, >= 1.
    formulation : Formulation or str, default "robust"
        The NIMC formulation of the runs and of the features ("robust" or
        "dissertation").
    integrator : str, default "cvodes"
        Plant integrator of the runs (see :func:`~nimc_toolbox.plants.make_stepper`).
    n_mf : int, default 5
        Gaussian terms per feature of each FBF model.
    sigma : float, optional
        Width of the Gaussians (eq 2.16, normalised units); default the centre spacing.
    margin : float, default 0.1
        Widening of each feature's data range, as a fraction of its span.
    random_state : int, default 0
        Seed of the random steps (and, plus one, of the noise), >= 0.
    region : sequence of (float, float), optional
        Output region the training data span, one (low, high) per output (or one pair
        for all); default the plant's operating range times ``amplitude_scale``.

    Raises
    ------
    InvalidParameterError
        For a setting outside the ranges above.
    """

    n_samples: int | None = None
    dt: float = 0.01
    hold: tuple[float, float] = (0.5, 2.0)
    amplitude_scale: float = 2.0
    noise_ratio: float = 0.5
    noise_hold: int = 1
    formulation: Formulation | str = "robust"
    integrator: str = "cvodes"
    n_mf: int = 5
    sigma: float | None = None
    margin: float = 0.1
    random_state: int = 0
    region: tuple[tuple[float, float], ...] | None = None
    """Output region the training data span, one (low, high) per output (or one pair
    for all); default the plant's operating range times ``amplitude_scale``."""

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
        check_positive(self.dt, "dt")
        lo, hi = self.hold
        if not 0 < lo <= hi:
            raise InvalidParameterError(
                f"hold must be (low, high) with 0 < low <= high, got {self.hold}"
            )
        check_positive(self.amplitude_scale, "amplitude_scale")
        check_int(self.noise_hold, "noise_hold", minimum=1)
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


class NoisyInput:
    """Wrap a controller and add a fixed noise sequence to its inputs (a Controller too).

    Parameters
    ----------
    controller : Controller
        The wrapped controller; its desired output and signals are passed through.
    noise : numpy.ndarray of shape (N, q)
        Added to the wrapped controller's input at steps 1 ... N.
    """

    def __init__(self, controller: Controller, noise: np.ndarray) -> None:
        self.controller = controller
        self.noise = np.asarray(noise, dtype=float)

    def reset(self, dt: float, y0: np.ndarray) -> None:
        """Reset the wrapped controller; the noise starts again at its first row.

        Parameters
        ----------
        dt : float
            Sampling period (s).
        y0 : array_like of shape (q,)
            Initial outputs.
        """
        self.controller.reset(dt, y0)
        self._k = 0

    def step(self, r: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The wrapped controller's input plus this step's noise.

        Parameters
        ----------
        r : array_like of shape (q,)
            Reference r_k.
        y : array_like of shape (q,)
            Last measured outputs y_{k-1}.

        Returns
        -------
        numpy.ndarray of shape (q,)
            The wrapped controller's u_k plus row k - 1 of :attr:`noise`.

        Raises
        ------
        IndexError
            After more steps than :attr:`noise` has rows.
        """
        u = self.controller.step(r, y) + self.noise[self._k]
        self._k += 1
        return u

    def desired_output(self, r: np.ndarray, y0: np.ndarray) -> np.ndarray:
        """The wrapped controller's y_d (r if it does not shape its reference).

        Parameters
        ----------
        r : array_like of shape (N + 1, q)
            The reference on the run's time grid.
        y0 : array_like of shape (q,)
            The outputs at rest at the start.

        Returns
        -------
        numpy.ndarray of shape (N + 1, q)
        """
        if isinstance(self.controller, ReferenceShaping):
            return self.controller.desired_output(r, y0)
        return np.array(r, dtype=float)

    def signals(self) -> Mapping[str, Any]:
        """The wrapped controller's signals of the last step (empty if it has none)."""
        return self.controller.signals() if isinstance(self.controller, Instrumented) else {}


def identification_region(
    plant: Plant, recipe: IdentificationRecipe
) -> tuple[np.ndarray, np.ndarray]:
    """(middle, half span) per output of the region the recipe's data span."""
    if recipe.region is not None:
        pairs = np.broadcast_to(np.asarray(recipe.region, dtype=float), (plant.n_outputs, 2))
        lo, hi = pairs[:, 0], pairs[:, 1]
        return 0.5 * (lo + hi), 0.5 * (hi - lo)
    lo, hi = np.array(plant.operating_range, dtype=float).T
    return 0.5 * (lo + hi), recipe.amplitude_scale * 0.5 * (hi - lo)


def random_steps(plant: Plant, n_samples: int, recipe: IdentificationRecipe) -> np.ndarray:
    """The recipe's reference: random levels held for random durations.

    Steps alternate in sign about the middle of :func:`identification_region`, with
    magnitudes uniform in [0.25, 1] times its half span.

    Parameters
    ----------
    plant : Plant
        The identification plant.
    n_samples : int
        Number of samples N after the first.
    recipe : IdentificationRecipe
        Its ``region``, ``amplitude_scale``, ``hold``, ``dt`` and ``random_state`` are used.

    Returns
    -------
    numpy.ndarray of shape (N + 1, q)
        Row 0 is the middle of the region.
    """
    rng = np.random.default_rng(recipe.random_state)
    offset, amp = identification_region(plant, recipe)
    r = np.empty((n_samples + 1, plant.n_outputs))
    r[0] = offset
    k, sign = 1, 1.0
    while k <= n_samples:
        hold = max(1, round(rng.uniform(*recipe.hold) / recipe.dt))
        size = rng.uniform(0.25, 1.0, plant.n_outputs)
        r[k : k + hold] = offset + sign * amp * size
        k += hold
        sign = -sign
    return r


def identify(
    plant: Plant,
    filter: FilterSpec,
    recipe: IdentificationRecipe | None = None,
    structure: list[list[tuple[int, int]]] | None = None,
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

    Returns
    -------
    IdentificationResult
    """
    recipe = recipe or IdentificationRecipe()
    dt, q, n = recipe.dt, plant.n_outputs, plant.order
    full = [(j, i) for j in range(q) for i in range(n + 1)]
    widths = [len(s) for s in structure] if structure is not None else [len(full)] * q
    N = recipe.n_samples or default_samples(max(recipe.n_mf**w for w in widths))
    form = recipe.formulation.value
    lead = realized_weights(n, form)[1]
    steps = N + lead  # one extra sample closes the last interval's window
    r = random_steps(plant, steps, recipe)
    x0 = initial_state(plant, r[0])

    def run(noise: np.ndarray) -> SimResult:
        inner = NIMC(filter, ExactInverse(plant), formulation=form)
        return simulate(
            plant, NoisyInput(inner, noise), r, dt, steps * dt, recipe.integrator, x0=x0
        )

    clean = run(np.zeros((steps, q)))
    if clean.diverged:
        mid, half = identification_region(plant, recipe)
        span = [(float(m - h), float(m + h)) for m, h in zip(mid, half, strict=True)]
        raise InvalidParameterError(
            f"the identification run with the exact inverse diverged at "
            f"t = {clean.t_diverged:.3g} s ({clean.cause}); its reference spans {span}: "
            "give the plant an operating_range, or IdentificationRecipe(region=...), where "
            "the plant can be driven, or try another integrator"
        )
    spread = clean.u[1:].std(axis=0)
    rng = np.random.default_rng(recipe.random_state + 1)
    levels = rng.standard_normal((-(-steps // recipe.noise_hold), q))
    noise = np.repeat(levels, recipe.noise_hold, axis=0)[:steps]
    noisy = run(noise * recipe.noise_ratio * spread)
    if noisy.diverged:
        raise InvalidParameterError(f"the noisy identification run diverged ({noisy.cause})")
    U = noisy.u[1 : N + 1]
    if recipe.formulation is Formulation.DISSERTATION:  # backward differences: exact there
        D = realized_features(noisy.y, dt, n, form)[:N]
    else:  # the states behind the run (replayed open loop: the same inputs, the same path)
        _, X = make_stepper(plant, dt, recipe.integrator).run(U, x0)
        D = interval_features(X, dt, q, n)
    inverse = FuzzyInverse(
        [
            FBFRegressor(n_mf=recipe.n_mf, sigma=recipe.sigma, margin=recipe.margin)
            for _ in range(q)
        ],
        q,
        n,
        structure,
    )
    fit_rms, rel, cond, rank = [], [], [], []
    for k, model in enumerate(inverse.models):
        X = inverse.features(D, k)
        with warnings.catch_warnings():  # said below, with the features to blame
            warnings.simplefilter("ignore", IllConditionedWarning)
            model.fit(X, U[:, k])
        fit_rms.append(model.fit_residual_rms_)
        rel.append(model.fit_residual_rms_ / float(np.sqrt(np.mean(U[:, k] ** 2))))
        cond.append(model.cond_)
        rank.append(model.rank_)
        if not model.cond_ < ILL_CONDITIONED:
            why = _sparse_terms(model, X, inverse.structure[k], plant)
            warnings.warn(
                IllConditionedWarning(
                    f"identify: model {k} (input {plant.inputs[k]!r}) is ill-conditioned: "
                    f"cond(P^T P) = {model.cond_:.3g}, rank {model.rank_} of "
                    f"{model.n_rules_} rules; {why}"
                ),
                stacklevel=2,
            )
    return IdentificationResult(inverse, D, U, fit_rms, rel, cond, rank, noisy, recipe)


def _sparse_terms(model: FBFRegressor, X: np.ndarray, features: list, plant: Plant) -> str:
    """Which features leave some of their terms without data (the usual cause)."""
    z = X * model.scale_ + model.offset_
    centres = model.centres_[0]
    nearest = np.abs(z[:, :, None] - centres[None, None, :]).argmin(axis=2)  # (N, n_in)
    notes = []
    for i, (j, level) in enumerate(features):
        share = np.bincount(nearest[:, i], minlength=centres.size) / len(z)
        empty = int((share < 0.01).sum())
        if empty:
            name = plant.outputs[j] + "'" * level
            lo, hi = float(X[:, i].min()), float(X[:, i].max())
            notes.append(
                f"feature {i} ({name}) has {empty} of {centres.size} terms with < 1 % of the "
                f"samples (its data span [{lo:.3g}, {hi:.3g}] unevenly)"
            )
    if not notes:
        return "every term of every feature has data: the rules are excited only in combination"
    return "; ".join(notes) + ": widen IdentificationRecipe(region=...) or the excitation"
