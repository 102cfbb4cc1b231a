"""Variants of the adaptive fuzzy NIMC that ``nimc reproduce`` runs beside the main table.

Two sets, both on the fuzzy inverse identified for the main runs:

* **Ablations** (every Table 4.2 and 4.3 row, both settings): which mechanism of §3.8
  does the work. ``full`` is ``Adaptation()`` (the main table's adaptive column),
  ``a_only`` reduces ``a`` by eq 3.33/3.34 but never learns, ``rls_only`` learns when
  the large-error criterion says so but never reduces ``a``, ``seed_literal`` is the
  seed's text taken literally (no covariance reset, maxima reset after every RLS
  update, eq 3.35 without a floor and with small maxd(0) << maxe(0), so that pcf(0) is
  small as the seed asks), and ``none`` is the non-adaptive loop.
* **The criterion study** (every Table 4.3 row, both settings): does eq 3.33 fire before
  the loop leaves its band, and what does reducing ``a`` then do? ``monitor`` runs
  the monitor with nothing acting (the non-adaptive trajectory, with pcf recorded);
  ``a_zero`` fixes a = 0 from the start, the most any a-reduction can do; ``a_only``,
  ``a_only_recheck`` (eq 3.33 re-evaluated during the hold) and ``a_only_K5``
  (K = :data:`STUDY_K`) reduce ``a`` only; ``criterion_rls`` and ``criterion_rls_K5``
  switch the large-error criterion off, so learning starts only in eq 3.33's holds.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...controllers import NIMC, Adaptation
from ...design import IdentificationResult
from ...simulation import SimResult
from ._builders import seed_units
from ._scenarios import SETTINGS, Scenario, setting_name

__all__ = [
    "ABLATION_TABLES",
    "ABLATION_VARIANTS",
    "DEFAULT_K",
    "STUDY_CONDITIONS",
    "STUDY_K",
    "STUDY_TABLES",
    "VARIANTS",
    "Variant",
    "event_summary",
    "variant_controller",
]

DEFAULT_K = Adaptation().K
"""K of eq 3.33 in ``Adaptation()``."""
STUDY_K = 5.0
"""The larger K of the criterion study: eq 3.33 then fails at pcf >= 1/5 = 0.2."""


@dataclass(frozen=True)
class Variant:
    """One adaptive (or not) configuration of the fuzzy NIMC.

    Attributes
    ----------
    name : str
        Key in :data:`VARIANTS` and in ``results.json``.
    label : str
        Column heading of the report.
    description : str
        What it is, one line.
    adaptation : Adaptation or None
        The settings of §3.8's strategy (None: no adaptation law).
    a : float, default 1.0
        The fixed feedback gain when ``adaptation`` is None.
    """

    name: str
    label: str
    description: str
    adaptation: Adaptation | None
    a: float = 1.0


_ALL = [
    Variant("full", "full", "`Adaptation()`: eq 3.33/3.34 and large-error RLS", Adaptation()),
    Variant("a_only", "a only", "`Adaptation(learn=False)`", Adaptation(learn=False)),
    Variant("rls_only", "RLS only", "`Adaptation(reduce_a=False)`", Adaptation(reduce_a=False)),
    Variant(
        "seed_literal",
        "seed literal",
        '`Adaptation(covariance=None, reset="update", maxe_floor=None, maxd0=1e-9)`',
        Adaptation(covariance=None, reset="update", maxe_floor=None, maxd0=1e-9),
    ),
    Variant("none", "none", "no adaptation (the non-adaptive fuzzy NIMC)", None),
    Variant(
        "monitor",
        "monitor only",
        "`Adaptation(learn=False, reduce_a=False)`: nothing acts, pcf is recorded",
        Adaptation(learn=False, reduce_a=False),
    ),
    Variant("a_zero", "a = 0", "no adaptation, a fixed at 0", None, a=0.0),
    Variant(
        "a_only_recheck",
        "a only, recheck",
        "`Adaptation(learn=False, recheck=True)`",
        Adaptation(learn=False, recheck=True),
    ),
    Variant(
        "a_only_K5",
        f"a only, K = {STUDY_K:g}",
        f"`Adaptation(learn=False, K={STUDY_K:g})`",
        Adaptation(learn=False, K=STUDY_K),
    ),
    Variant(
        "criterion_rls",
        "eq 3.33 starts RLS",
        "`Adaptation(error_threshold=None)`",
        Adaptation(error_threshold=None),
    ),
    Variant(
        "criterion_rls_K5",
        f"eq 3.33 starts RLS, K = {STUDY_K:g}",
        f"`Adaptation(error_threshold=None, K={STUDY_K:g})`",
        Adaptation(error_threshold=None, K=STUDY_K),
    ),
]
VARIANTS: dict[str, Variant] = {v.name: v for v in _ALL}
"""Every variant by name."""
ABLATION_VARIANTS = ("full", "a_only", "rls_only", "seed_literal", "none")
"""The ablation table's columns, in order."""
STUDY_CONDITIONS = (
    "monitor",
    "a_zero",
    "a_only",
    "a_only_recheck",
    "a_only_K5",
    "criterion_rls",
    "criterion_rls_K5",
)
"""The criterion study's columns, in order."""
ABLATION_TABLES = ("4.2", "4.3")
STUDY_TABLES = ("4.3",)
REUSED = {"full": "adaptive", "none": "fuzzy"}
"""Variants that are a main-table controller (the run is shared, not repeated)."""


def variant_controller(
    variant: Variant | str, sc: Scenario, setting: str, identification: IdentificationResult
) -> NIMC:
    """A fresh fuzzy NIMC of ``variant`` for scenario ``sc`` in ``setting``.

    Parameters
    ----------
    variant : Variant or str
        A :class:`Variant` or its name in :data:`VARIANTS`.
    sc : Scenario
    setting : {"dissertation", "realistic"}
    identification : IdentificationResult
        The fuzzy inverse (copied, never modified).

    Returns
    -------
    NIMC
    """
    v = VARIANTS[variant] if isinstance(variant, str) else variant
    form = SETTINGS[setting_name(setting)][0]
    inverse = copy.deepcopy(identification.inverse)
    return NIMC(
        sc.spec.filter, inverse, formulation=form, a=v.a, adaptation=seed_units(v.adaptation)
    )


def _first(times: np.ndarray, mask: np.ndarray) -> float | None:
    hits = np.flatnonzero(mask)
    return float(times[hits[0]]) if hits.size else None


def event_summary(res: SimResult, ks: tuple[float, ...] = (DEFAULT_K, STUDY_K)) -> dict[str, Any]:
    """The adaptation's record of a run, as plain numbers.

    Parameters
    ----------
    res : SimResult
    ks : tuple of float
        Values of K for which to report when a (fixed) a = 1 run's pcf first reached 1/K
        (the time eq 3.33 would fail first, were the criterion run with that K).

    Returns
    -------
    dict
        ``events`` (counts per kind), ``first_event`` (``{"kind", "t"}`` or None),
        ``first_stability_t``, ``first_large_error_t`` (s or None),
        ``a_first_stability`` (the a eq 3.34 set at the first failure), ``a_min``,
        ``a_min_t`` (when ``a`` was lowest, None if it never left 1), ``pcf_max``,
        ``pcf_max_t`` (None without a pcf signal) and ``pcf_crossing`` (K -> first t with
        pcf >= 1/K, or None).
    """
    times = res.signals.get("event_time", np.array([], dtype=float))
    kinds = res.signals.get("event_kind", np.array([], dtype=int))
    names = {1: "stability", 2: "large_error", 3: "episode_end"}
    counts = {n: int((kinds == c).sum()) for c, n in names.items()}
    first = None
    if len(kinds):
        first = {"kind": names[int(kinds[0])], "t": float(times[0])}
    a_min = float(res.a.min())
    t_stab = _first(times, kinds == 1)
    a_first = None
    if t_stab is not None:
        a_first = float(res.a[min(int(np.searchsorted(res.t, t_stab - 1e-9)), len(res.a) - 1)])
    out: dict[str, Any] = {
        "events": counts,
        "first_event": first,
        "first_stability_t": t_stab,
        "a_first_stability": a_first,
        "first_large_error_t": _first(times, kinds == 2),
        "a_min": a_min,
        "a_min_t": float(res.t[int(np.argmin(res.a))]) if a_min < 1.0 else None,
        "pcf_max": None,
        "pcf_max_t": None,
        "pcf_crossing": {f"{k:g}": None for k in ks},
    }
    pcf = res.signals.get("pcf")
    if pcf is not None and len(pcf):
        pcf = np.asarray(pcf, dtype=float)
        t = res.t[1 : 1 + len(pcf)]
        i = int(np.argmax(pcf))
        out["pcf_max"], out["pcf_max_t"] = float(pcf[i]), float(t[i])
        out["pcf_crossing"] = {f"{k:g}": _first(t, pcf * k >= 1.0) for k in ks}
    return out


def feature_names(outputs: list[str], order: int) -> list[str]:
    """``["theta", "theta'", "theta''", ...]`` per output and derivative level.

    Parameters
    ----------
    outputs : list of str
    order : int
        Plant order n (levels 0 ... n).

    Returns
    -------
    list of str
    """
    return [f"{o}{chr(39) * i}" for o in outputs for i in range(order + 1)]


def feature_excursion(res: SimResult, identification: IdentificationResult) -> dict[str, Any]:
    """How far the features the inverse was asked at left the range of its training data.

    For each (output, level) the training features span [lo, hi]; the excursion of a
    sample is max |f - (lo + hi)/2| / ((hi - lo)/2) over them (1: at the edge of the
    training range). The FBF maps the training range widened by 10 % on each side onto
    [-6, 6], so an excursion x sits at z = 5 x on its normalised domain.

    Parameters
    ----------
    res : SimResult
        A run of the fuzzy inverse (its ``features`` signal).
    identification : IdentificationResult
        Where the training features come from.

    Returns
    -------
    dict
        ``max_ratio`` (largest excursion of the run), ``feature`` (where), ``first_outside_t``
        (first time above 1, or None).
    """
    feats = res.signals.get("features")
    if feats is None or not len(feats):
        return {"max_ratio": None, "feature": None, "first_outside_t": None}
    train = identification.features
    lo, hi = train.min(axis=0), train.max(axis=0)
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    half = np.where(half > 0, half, math.inf)
    ratio = (np.abs(np.asarray(feats, dtype=float) - mid) / half).reshape(len(feats), -1)
    per_sample = ratio.max(axis=1)
    k, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    names = feature_names(res.outputs, train.shape[2] - 1)
    t = res.t[1 : 1 + len(feats)]
    return {
        "max_ratio": float(ratio[k, j]),
        "feature": names[j],
        "first_outside_t": _first(t, per_sample > 1.0),
    }
