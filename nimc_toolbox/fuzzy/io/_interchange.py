"""What the fuzzylite ``.fll`` and MATLAB ``.fis`` formats share.

:mod:`nimc_toolbox.fuzzy.io._fll` and :mod:`nimc_toolbox.fuzzy.io._fis` both import from here
and neither imports the other:

* number text: :func:`format_number` (``repr``, at most 17 significant digits, reads
  back as the same double);
* Gaussian widths: both formats store ``sd = sigma / sqrt(2)`` where eq 2.16 uses
  ``sigma``; :func:`sd_of_sigma` picks an ``sd`` that maps back to ``sigma`` exactly
  when one exists (:func:`preimage`), :func:`sigma_of_sd` maps back;
* checks: :func:`line_error` (an error naming a line of the file), :func:`check_name`,
  :func:`check_mamdani_exportable`;
* :func:`write_text_atomic` (temporary file, then rename);
* an FBF as a zero-order Takagi-Sugeno grid: :class:`GridInput`, :class:`GridRule`,
  :func:`fbf_to_grid` and :func:`fbf_from_grid`.

:class:`~nimc_toolbox.fuzzy.FBFRegressor` is reached only through its public
attributes (:func:`fbf_scaling` reads ``scale_`` and ``offset_``) and
:meth:`FBFRegressor.from_parameters <nimc_toolbox.fuzzy.FBFRegressor.from_parameters>`
(:func:`fbf_from_parameters`). Neither format module imports
:mod:`nimc_toolbox.fuzzy.io`, which re-exports them.
"""

from __future__ import annotations

import math
import os
import re
import secrets
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..._limits import LIMITS, over_limit
from ...exceptions import InvalidParameterError, NotFittedError
from .._fbf import FBFRegressor
from .._labels import term_labels
from .._mamdani import Defuzzifier, MamdaniSystem
from .._operators import Implication, TConorm

__all__ = [
    "FBF_DOMAIN",
    "GRID_RTOL",
    "SQRT2",
    "GridInput",
    "GridRule",
    "check_limits",
    "check_mamdani_exportable",
    "check_name",
    "fbf_from_grid",
    "fbf_from_parameters",
    "fbf_scaling",
    "fbf_to_grid",
    "format_number",
    "line_error",
    "preimage",
    "read_system",
    "sd_of_sigma",
    "sigma_of_sd",
    "write_text_atomic",
]

SQRT2 = math.sqrt(2.0)
#: The normalised domain an FBF read from a file is rebuilt on (the default of FBFRegressor).
FBF_DOMAIN = (-6.0, 6.0)
#: How closely a Sugeno file must describe an FBF grid (relative).
GRID_RTOL = 1e-12
_LINE = re.compile(r"line (\d+): ")
_KEYWORDS = frozenset("if is then and or with not any very somewhat seldom extremely".split())


# ---------------------------------------------------------------- numbers
def format_number(value: float) -> str:
    """Shortest text that reads back as the same double.

    Parameters
    ----------
    value : float

    Returns
    -------
    str
        ``repr(float(value))``: at most 17 significant digits, e.g. ``'0.1'``,
        ``'1e-300'``, ``'nan'``.
    """
    return repr(float(value))


def preimage(target: float, forward: Callable[[float], float], guess: float) -> float:
    """A double near ``guess`` that ``forward`` maps to ``target`` exactly.

    Parameters
    ----------
    target : float
        The value ``forward(x)`` should take.
    forward : callable
        ``float -> float``.
    guess : float
        The starting point; ``guess`` and the 4 doubles on each side of it are tried,
        nearest first.

    Returns
    -------
    float
        The first candidate ``x`` with ``forward(x) == target``, else ``guess``.
    """
    cands = [guess]
    for _ in range(4):
        cands += [math.nextafter(cands[-2 if len(cands) > 1 else 0], math.inf)]
        cands += [math.nextafter(cands[-2], -math.inf)]
    return next((c for c in cands if forward(c) == target), guess)


def sd_of_sigma(sigma: float) -> float:
    """Standard deviation of a Gaussian of eq 2.16's width ``sigma``.

    Parameters
    ----------
    sigma : float
        Width in ``exp(-((x - c) / sigma) ** 2)``.

    Returns
    -------
    float
        ``sd`` within 4 ulps of ``sigma / sqrt(2)`` with ``sd * sqrt(2) == sigma`` if
        such a double exists, else ``sigma / sqrt(2)``.
    """
    return preimage(sigma, sigma_of_sd, sigma / SQRT2)


def sigma_of_sd(sd: float) -> float:
    """Eq 2.16's width of a Gaussian of standard deviation ``sd``: ``sd * sqrt(2)``.

    Parameters
    ----------
    sd : float

    Returns
    -------
    float
    """
    return sd * SQRT2


# ---------------------------------------------------------------- checks
def line_error(line: int, message: str) -> InvalidParameterError:
    """The error for a problem at ``line`` of a file (1-based): ``"line N: message"``.

    Parameters
    ----------
    line : int
    message : str

    Returns
    -------
    InvalidParameterError
        To be raised by the caller. If ``message`` already names a line (an error
        raised deeper and wrapped), that line is kept and the prefix is not doubled:
        ``line_error(25, "variable 'x': line 11: ...")`` says
        ``"line 11: variable 'x': ..."``.
    """
    inner = _LINE.search(message)
    if inner is not None:
        line = int(inner[1])
        message = message[: inner.start()] + message[inner.end() :]
    return InvalidParameterError(f"line {line}: {message}")


def _is_identifier(name: str) -> bool:
    """Whether ``name`` is a fuzzylite identifier (letters, digits of any script, '_')."""
    return bool(name) and all(c.isalnum() or c == "_" for c in name) and not name[0].isdigit()


def check_name(name: str, what: str, *, identifier: bool = True) -> str:
    """Check that ``name`` can be written to a file.

    Parameters
    ----------
    name : str
    what : str
        What the name names, for the message (``"variable name"``, ...).
    identifier : bool, default True
        True (fuzzylite): letters and digits of any script (non-ASCII included, as
        fuzzylite reads them) and ``_``, not starting with a digit, not a rule keyword.
        False (MATLAB, names in quotes): non-empty, no quote, no newline.

    Returns
    -------
    str
        ``name``.

    Raises
    ------
    InvalidParameterError
        If ``name`` cannot be written.
    """
    if identifier and (not _is_identifier(name) or name.lower() in _KEYWORDS):
        raise InvalidParameterError(
            f"{what} {name!r} is not an identifier (letters, digits, '_', any script, not "
            "starting with a digit) or is a rule keyword"
        )
    if not identifier and (not name or "'" in name or "\n" in name):
        raise InvalidParameterError(f"{what} {name!r} cannot be written (empty, quote, newline)")
    return name


def check_mamdani_exportable(system: MamdaniSystem, fmt: str) -> None:
    """Refuse what neither fuzzylite nor MATLAB can say about a Mamdani system.

    Parameters
    ----------
    system : MamdaniSystem
    fmt : str
        The target format, for the message (``"fuzzylite"``, ``"a MATLAB .fis file"``).

    Raises
    ------
    InvalidParameterError
        For the implications of eq 2.6-2.8, aggregation by a t-norm, or centre-average
        defuzzification (eq 2.20).
    """
    imp, agg = system.implication, system.aggregation
    if imp not in (Implication.MINI, Implication.PRODUCT):
        raise InvalidParameterError(
            f"implication {imp.value!r} (eq 2.6-2.8) cannot be written to {fmt}, which has "
            "only the t-norm implications mini and product"
        )
    if not isinstance(agg, TConorm):
        raise InvalidParameterError(
            f"aggregation by the t-norm {agg.value!r} cannot be written to {fmt}, which "
            "aggregates rules by t-conorms only"
        )
    if system.defuzzifier is Defuzzifier.CENTRE_AVERAGE:
        raise InvalidParameterError(
            f"the centre_average defuzzifier (eq 2.20) of a Mamdani system cannot be written to "
            f"{fmt}: its weighted average takes constant (Sugeno) consequents"
        )


def check_limits(
    *,
    rules: int | None = None,
    terms: int | None = None,
    resolution: float | None = None,
    line: int = 0,
) -> int:
    """The one place the readers check the sizes a file asks for, before allocating.

    Parameters
    ----------
    rules : int, optional
        Rules of one rule block.
    terms : int, optional
        Terms of one variable.
    resolution : float, optional
        Samples of an integral defuzzifier, as read.
    line : int
        The line the size was read from, for the message.

    Returns
    -------
    int
        ``resolution`` as an int (0 when not given).

    Raises
    ------
    InvalidParameterError
        If ``resolution`` is not an integer >= 2, or any size is over the reader limits
        (:data:`nimc_toolbox._limits.LIMITS`).
    """
    where = f"line {line}" if line else "the file"
    for value, what, limit in ((rules, "rules", "rules"), (terms, "terms", "terms")):
        if value is not None and value > getattr(LIMITS, limit):
            raise line_error(line, over_limit(where, what, int(value), limit))
    if resolution is None:
        return 0
    if not math.isfinite(resolution) or resolution != int(resolution) or resolution < 2:
        raise line_error(line, f"resolution must be an integer >= 2, got {resolution!r}")
    if resolution > LIMITS.resolution:
        raise line_error(line, over_limit(where, "resolution", int(resolution), "resolution"))
    return int(resolution)


# ---------------------------------------------------------------- files
def write_text_atomic(text: str, path: str | os.PathLike[str], overwrite: bool) -> Path:
    r"""Write ``text`` to a temporary file beside ``path``, then ``os.replace`` it into place.

    Parameters
    ----------
    text : str
        Written as UTF-8 with ``"\n"`` line ends, flushed and fsynced before the rename.
    path : str or path-like
    overwrite : bool
        Replace an existing file; otherwise an existing ``path`` raises.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    InvalidParameterError
        If ``path`` exists and ``overwrite`` is False.
    """
    path = Path(path)
    if not overwrite and path.exists():
        raise InvalidParameterError(f"path {str(path)!r} exists; pass overwrite=True to replace it")
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(6)}.tmp")
    try:
        with open(tmp, "x", encoding="utf-8", newline="\n") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


# ---------------------------------------------------------------- FBF models
def fbf_scaling(model: FBFRegressor) -> tuple[np.ndarray, np.ndarray]:
    """The input scaling ``z = x * scale + offset`` of a fitted FBF.

    Parameters
    ----------
    model : FBFRegressor
        Fitted.

    Returns
    -------
    scale, offset : numpy.ndarray
        Each of shape (n_inputs,).
    """
    return np.asarray(model.scale_, dtype=float), np.asarray(model.offset_, dtype=float)


def fbf_from_parameters(
    input_range: Sequence[Sequence[float]],
    n_mf: int,
    domain: tuple[float, float],
    sigma: float | None,
    theta: np.ndarray,
    *,
    max_rules: int,
    feature_names: list[str] | None = None,
    target_name: str = "y",
) -> FBFRegressor:
    """A fitted FBF with the given grid and consequents (:meth:`FBFRegressor.from_parameters`).

    Parameters
    ----------
    input_range : sequence of (low, high), shape (n_inputs, 2)
        Physical range of each input, mapped onto ``domain``.
    n_mf : int
        Gaussians per input.
    domain : (float, float)
        The normalised domain.
    sigma : float or None
        Width on ``domain``; None: the grid spacing.
    theta : numpy.ndarray, shape (n_mf ** n_inputs,)
        Rule consequents, in the order of ``numpy.ravel_multi_index`` over the inputs'
        term indices (input 0 slowest).
    max_rules : int
    feature_names : list of str, optional
    target_name : str, default "y"

    Returns
    -------
    FBFRegressor
        Fitted: ``theta_ = theta``, ``Q_ = I / delta`` (no covariance: RLS restarts),
        ``rank_ = 0``, ``cond_ = inf``, ``fit_residual_rms_ = nan``.
    """
    return FBFRegressor.from_parameters(
        theta=theta,
        n_mf=n_mf,
        domain=domain,
        sigma=sigma,
        input_range=[list(r) for r in input_range],
        max_rules=max_rules,
        feature_names=feature_names,
        target_name=target_name,
    )


# ---------------------------------------------------------------- FBF <-> Sugeno grid
@dataclass
class GridInput:
    """One input of a zero-order Sugeno system.

    Attributes
    ----------
    name : str
    universe : (float, float)
        The input's range.
    terms : list of (label, centre, sd)
        Gaussian terms in physical (x) units; ``sd = sigma / sqrt(2)``.
    line : int
        Line of the file it was read from (0 when written).
    """

    name: str
    universe: tuple[float, float]
    terms: list[tuple[str, float, float]]
    line: int


@dataclass
class GridRule:
    """One rule of a zero-order Sugeno system.

    Attributes
    ----------
    terms : list of str or None, length n_inputs
        A term label per input; None: the input is left out.
    value : float
        The constant consequent.
    weight : float
    line : int
        Line of the file it was read from.
    """

    terms: list[str | None]
    value: float
    weight: float
    line: int


def fbf_to_grid(model: FBFRegressor) -> tuple[list[GridInput], np.ndarray, str]:
    """A fitted FBF as a zero-order Sugeno grid in physical units.

    Input ``i``'s Gaussians have centres ``(c - offset_i) / scale_i`` and an ``sd``
    chosen so that :func:`fbf_from_grid`, which rebuilds on :data:`FBF_DOMAIN`, gets
    the width back exactly when some double allows it.

    Parameters
    ----------
    model : FBFRegressor
        Fitted.

    Returns
    -------
    inputs : list of GridInput, length n_inputs
        Each with ``n_mf`` terms labelled by :func:`~nimc_toolbox.fuzzy.term_labels`.
    theta : numpy.ndarray, shape (n_mf ** n_inputs,)
        The consequents ``theta_``.
    target : str
        The output's name.

    Raises
    ------
    NotFittedError
        If ``model`` is not fitted.
    """
    if not hasattr(model, "theta_"):
        raise NotFittedError("this FBFRegressor is not fitted yet; fit it before exporting it")
    scale, offset = fbf_scaling(model)
    n_in, m = model.centres_.shape
    names = [f"x{i}" for i in range(n_in)] if model.feature_names is None else model.feature_names
    labels = term_labels(m)
    width = FBF_DOMAIN[1] - FBF_DOMAIN[0]
    dlo, dhi = (float(v) for v in model.domain)
    target = float(model.sigma_) * (width / (dhi - dlo))  # sigma_ on the reader's domain
    inputs = []
    for i in range(n_in):
        lo, hi = (float(v) for v in model.input_range_[i])
        k = width / (hi - lo)  # the reader's scale
        guess = float(model.sigma_) / float(scale[i]) / SQRT2
        sd = preimage(target, lambda s, k=k: sigma_of_sd(s) * k, guess)
        centres = (model.centres_[i] - offset[i]) / scale[i]
        terms = [(labels[j], float(centres[j]), sd) for j in range(m)]
        inputs.append(GridInput(str(names[i]), (lo, hi), terms, 0))
    return inputs, np.asarray(model.theta_, dtype=float), str(model.target_name)


def _grid_index(var: GridInput, m: int) -> tuple[dict[str, int], float]:
    """Term label -> index by centre, and sigma on the reader's domain, of one FBF input."""
    if len(var.terms) != m:
        raise line_error(
            var.line, f"input {var.name!r} has {len(var.terms)} terms, not {m}: not an FBF"
        )
    lo, hi = var.universe
    order = sorted(range(m), key=lambda k: var.terms[k][1])
    centres = np.array([var.terms[k][1] for k in order])
    grid = np.linspace(lo, hi, m) if m > 1 else np.array([0.5 * (lo + hi)])
    if np.max(np.abs(centres - grid)) > GRID_RTOL * max(hi - lo, abs(lo), abs(hi)):
        raise line_error(var.line, f"input {var.name!r}: centres not evenly spaced over the range")
    sds = [t[2] for t in var.terms]
    if max(sds) - min(sds) > GRID_RTOL * max(sds):
        raise line_error(var.line, f"input {var.name!r}: the Gaussians differ in width: not an FBF")
    sigma = sigma_of_sd(sds[0]) * ((FBF_DOMAIN[1] - FBF_DOMAIN[0]) / (hi - lo))
    return {var.terms[k][0]: j for j, k in enumerate(order)}, sigma


def fbf_from_grid(inputs: list[GridInput], rules: list[GridRule], target: str) -> FBFRegressor:
    """Rebuild an FBF from a zero-order Sugeno system that is a complete Gaussian grid.

    Parameters
    ----------
    inputs : list of GridInput, length n_inputs
        Each with the same number ``n_mf`` of evenly spaced, equal-width Gaussians
        over its range (to :data:`GRID_RTOL`), the width in the same proportion to the
        range for every input.
    rules : list of GridRule, length n_mf ** n_inputs
        One unweighted rule per combination of terms, every input named.
    target : str
        The output's name.

    Returns
    -------
    FBFRegressor
        Fitted, on :data:`FBF_DOMAIN` (see :func:`fbf_from_parameters`).

    Raises
    ------
    InvalidParameterError
        If the system is not such a grid (the message gives the line).
    """
    m = len(inputs[0].terms)
    if m ** len(inputs) > LIMITS.rules:  # before the grid is built
        raise line_error(
            inputs[0].line,
            over_limit(
                "the FBF grid", f"{m} terms ** {len(inputs)} inputs =", m ** len(inputs), "rules"
            ),
        )
    index, sigmas = zip(*(_grid_index(v, m) for v in inputs), strict=True)
    sigma = sigmas[0]
    for var, s in zip(inputs, sigmas, strict=True):
        if abs(s - sigma) > GRID_RTOL * sigma:
            raise line_error(
                var.line, f"input {var.name!r}: width/range differs from the first input's"
            )
    shape = (m,) * len(inputs)
    theta = np.full(m ** len(inputs), np.nan)
    for rule in rules:
        if rule.weight != 1.0:
            raise line_error(rule.line, f"rule weight {rule.weight!r}: FBF rules have no weights")
        if None in rule.terms:
            raise line_error(rule.line, "the rule leaves an input out: an FBF is the complete grid")
        j = int(
            np.ravel_multi_index([ix[t] for ix, t in zip(index, rule.terms, strict=True)], shape)
        )
        if not np.isnan(theta[j]):
            raise line_error(rule.line, "a second rule for the same combination of terms")
        theta[j] = rule.value
    if np.isnan(theta).any():
        raise InvalidParameterError(
            f"{int(np.isnan(theta).sum())} of the {theta.size} term combinations have no rule: "
            "an FBF rule base is the complete grid"
        )
    spacing = (FBF_DOMAIN[1] - FBF_DOMAIN[0]) / max(m - 1, 1)
    names = [v.name for v in inputs]
    return fbf_from_parameters(
        [v.universe for v in inputs],
        m,
        FBF_DOMAIN,
        None if abs(sigma - spacing) <= 4 * np.finfo(float).eps * spacing else sigma,
        theta,
        max_rules=max(FBFRegressor().max_rules, theta.size),  # <= LIMITS.rules
        feature_names=None if names == [f"x{i}" for i in range(len(names))] else names,
        target_name=target,
    )


def read_system(text: str, system: str, toolbox: Callable, engine: Callable) -> object:
    """What a reader's ``system=`` asks for, from one file's text.

    Parameters
    ----------
    text : str
        The file's text.
    system : {"auto", "engine", "toolbox"}
        ``"toolbox"``: ``toolbox(text)`` (its error where it cannot hold the file);
        ``"engine"``: ``engine(text)``; ``"auto"``: the toolbox type where it holds the
        file, else the engine.
    toolbox, engine : callable
        ``text -> system`` readers of one format.

    Returns
    -------
    object
        What the chosen reader returns.

    Raises
    ------
    InvalidParameterError
        For another ``system``, or from the reader.
    """
    if system not in ("auto", "engine", "toolbox"):
        raise InvalidParameterError(f"system must be 'auto', 'engine' or 'toolbox', got {system!r}")
    if system == "engine":
        return engine(text)
    try:
        return toolbox(text)
    except InvalidParameterError:
        if system == "toolbox":
            raise
    return engine(text)
