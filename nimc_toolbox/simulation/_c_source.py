"""The C text of a controller's step: CasADi's code for the math, a small API around it.

Used by :func:`~nimc_toolbox.codegen.export_c` (files on disk) and by the C loop of
``simulate`` (:mod:`~nimc_toolbox.simulation._c_loop`), so it sits in the simulation
layer, below both.

:func:`c_files` turns a :class:`~nimc_toolbox.controllers._step_function.StepFunction`
into a header and a source:

* the math is CasADi's ``CodeGenerator`` output for the step, unexpanded, so every
  block function the step calls (``filter_step``, ``features``, ``exact_inverse``,
  ``fuzzy_inverse``, ``mamdani``, ...) stays one C function, renamed
  ``<name>_<block>`` from CasADi's ``casadi_f<k>``;
* CasADi's own entry points are made ``static`` (``CASADI_SYMBOL_EXPORT``) and its
  helpers carry the ``<name>_`` prefix, so the only exported names are the API below
  and two controllers can be linked into one program;
* the API: a state struct ``<name>_state`` (the controller state, the last step's
  signals and CasADi's work arrays: no heap, no globals), ``<name>_init`` (the state
  ``reset`` left), ``<name>_step`` (one sample, returns the fault code),
  ``<name>_fault_message``, ``<name>_signals`` and ``<name>_state_size``; a step
  with a non-finite r or y, or whose u is not finite, is a fault too (-2, -3): a
  deployed controller must not turn a NaN measurement into a saturated input;
* CasADi's ``fmin``/``fmax`` helpers take its pre-C99 form (a comparison): the same
  values for numbers, about 3x faster on the PID-FLC than libm's calls.

Nothing beyond ``<math.h>`` (libm) and ``<stddef.h>`` is included.
"""

from __future__ import annotations

import re
import string
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .._version import __version__
from ..controllers import StepFunction
from ..exceptions import InvalidParameterError, NotCompilableError
from ._rls_kernel import rls_call, rls_kernel

__all__ = ["API_SUFFIXES", "CFiles", "c_files", "c_string", "check_c_name"]

API_SUFFIXES = (
    "init",
    "step",
    "fault_message",
    "signals",
    "state_size",
    "state",
    "casadi",
    "casadi_pre",
    "casadi_post",
    "rls_update",
    "RESTRICT",
    "reset",
    "reset_base",
    "reset_row",
    "reset_col",
    "reset_gain",
)
"""``<name>_<suffix>`` names the API (and CasADi's entry) uses; blocks avoid them."""

_C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto "
    "if inline int long register restrict return short signed sizeof static struct switch "
    "typedef union unsigned void volatile while".split()
)
_DEPENDENCY = re.compile(r"/\* (\w+):\([^\n]*\*/\nstatic int casadi_f(\d+)\(")


@dataclass(frozen=True)
class CFiles:
    """The generated text of one controller.

    Attributes
    ----------
    header, source : str
        ``<name>.h`` and ``<name>.c``.
    blocks : tuple of str
        C names of the block functions in ``source``, in CasADi's order (the step's
        own function first).
    """

    header: str
    source: str
    blocks: tuple[str, ...]


def check_c_name(name: str) -> str:
    """``name`` if it is a C identifier (ASCII letters, digits, ``_``; not a keyword).

    Parameters
    ----------
    name : str
        The prefix of the exported names.

    Returns
    -------
    str

    Raises
    ------
    InvalidParameterError
        Naming ``name``.
    """
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise InvalidParameterError(
            f"name must be a C identifier (letters, digits and _, not starting with a "
            f"digit), got {name!r}"
        )
    if name in _C_KEYWORDS:
        raise InvalidParameterError(f"name must not be a C keyword, got {name!r}")
    if not name[0].isalpha() or "__" in name or name.endswith("_"):
        # the exported names are name + "_step" etc.; CasADi (and the C standard's
        # reserved names) refuse a leading underscore and a double one
        raise InvalidParameterError(
            f"name must start with a letter and have no '__' nor a trailing '_' (the "
            f"exported functions are {name}_step ...), got {name!r}"
        )
    return name


def c_string(text: str) -> str:
    """``text`` as a C string literal (ASCII, with escapes).

    Parameters
    ----------
    text : str
        Any text.

    Returns
    -------
    str
        The literal, quotes included.
    """
    out = []
    for ch in text:
        code = ord(ch)
        if ch in '\\"?':  # ? too: no trigraphs
            out.append("\\" + ch)
        elif ch == "\n":
            out.append("\\n")
        elif 32 <= code < 127:
            out.append(ch)
        else:
            out.append("?")
    return '"' + "".join(out) + '"'


def _fault_text(message: str) -> str:
    """A fault message's ``{signal}`` fields as ``<signal>`` (C has no formatting here)."""
    parts = []
    for literal, field, _, _ in string.Formatter().parse(message):
        parts.append(literal)
        if field is not None:
            parts.append(f"<{field}>")
    return "".join(parts)


_SECONDS_PER = {"ms": 1e-3, "us": 1e-6, "µs": 1e-6, "min": 60.0, "h": 3600.0, "d": 86400.0}
"""Seconds per time unit, for the header's comment where the unit is one of these."""


def _in_seconds(dt: float, time_unit: str) -> str:
    """``", = 36 s"`` for dt = 0.01 h; empty for a unit not in :data:`_SECONDS_PER`."""
    per = _SECONDS_PER.get(time_unit)
    return "" if per is None else f" = {dt * per:.6g} s"


def _literal(value: float) -> str:
    text = repr(float(value))
    return text if any(c in text for c in ".en") else text + ".0"


def _casadi_code(
    entries: list[tuple[str, ca.Function]], name: str
) -> tuple[str, tuple[str, ...], list[ca.Function]]:
    """CasADi's code for the entries ``(c_name, function)``, blocks renamed ``<name>_<block>``."""
    wrapped = []
    for c_name, f in entries:
        inputs = f.mx_in()
        wrapped.append(ca.Function(c_name, inputs, f.call(inputs), f.name_in(), f.name_out()))
    cg = ca.CodeGenerator(
        f"{name}.c",
        {"with_header": False, "prefix": name, "casadi_int": "long long int"},
    )
    for entry in wrapped:
        cg.add(entry)
    code = cg.dump()
    unsupported = re.search(r"/\* (\w+):[^\n]*\*/\n[^\n]*\n  #error ([^\n]*)", code)
    if unsupported:  # e.g. a CVODES integrator inside the step
        raise NotCompilableError(
            f"the step calls {unsupported[1]}, for which CasADi writes no C "
            f"({unsupported[2].strip()}); use a fixed-step integrator (e.g. 'rk') there"
        )
    taken = {f"{name}_{s}" for s in API_SUFFIXES}
    taken |= {f"{name}_{m}" for m in re.findall(r"CASADI_PREFIX\((\w+)\)", code)}
    entry_names = {entry.name() for entry in wrapped}
    renames: dict[str, str] = {}
    found = _DEPENDENCY.findall(code)
    for block, k in found:
        if block in entry_names:
            continue  # an entry's body keeps CasADi's name
        c_name = f"{name}_{block}"
        while c_name in taken:
            c_name += "_block"
        taken.add(c_name)
        renames[k] = c_name
    if len(renames) + len(wrapped) != len(found):
        raise RuntimeError("CasADi's generated code did not have the expected layout")
    helpers = "|".join(re.findall(r"^#define casadi_(\w+) CASADI_PREFIX", code, flags=re.M))
    if helpers:  # CasADi's runtime helpers: local to this file, as its entry points are
        code = re.sub(
            rf"^((?:const )?(?:casadi_real|casadi_int|void|int)\*? casadi_(?:{helpers})\()",
            r"CASADI_SYMBOL_EXPORT \1",
            code,
            flags=re.M,
        )
    # CasADi's pre-C99 fmin/fmax (a comparison): the same values for numbers and about
    # 3x faster than the libm calls of its C99 branch (the PID-FLC's rule base has ~700)
    code = re.sub(
        r"/\* Pre-c99 compatibility \*/\n#if __STDC_VERSION__ < 199901L\n"
        r"  return (x[<>]y \? x : y);\n#else\n  return f(?:min|max)\(x, y\);\n#endif",
        r"  return \1; /* a comparison, not libm's fmin/fmax */",
        code,
    )
    for k, c_name in renames.items():
        code = re.sub(rf"^#define casadi_f{k} CASADI_PREFIX\(f{k}\)\n", "", code, flags=re.M)
        code = re.sub(rf"\bcasadi_f{k}\b", c_name, code)
    return _void_unused(code), tuple(renames.values()), wrapped


_SIGNATURE = re.compile(
    r"^((?:CASADI_SYMBOL_EXPORT )?(?:static )?(?:const )?\w+\*? \w+\(([^)]*)\) \{)$", re.M
)


def _void_unused(code: str) -> str:
    """``(void)x;`` for every parameter a CasADi function body does not use.

    CasADi's functions all take ``(arg, res, iw, w, mem)`` (and its ``release`` a
    ``mem``); those that need no work space leave some unused, which
    ``-Wall -Wextra -Werror`` (C and C++) refuses.
    """
    out, last = [], 0
    matches = list(_SIGNATURE.finditer(code))
    for i, m in enumerate(matches):
        end = matches[i + 1].start() if i + 1 < len(matches) else len(code)
        body = code[m.end() : end]
        body = body[: body.find("\n}\n") + 1] if "\n}\n" in body else body
        names = [p.split()[-1].lstrip("*") for p in m[2].split(",") if p.strip() != "void"]
        unused = [n for n in names if not re.search(rf"\b{re.escape(n)}\b", body)]
        out.append(code[last : m.end()])
        if unused:
            out.append("\n  " + " ".join(f"(void){n};" for n in unused))
        last = m.end()
    out.append(code[last:])
    return "".join(out)


def c_files(
    step: StepFunction,
    name: str,
    dt: float,
    description: str,
    *,
    with_x0: bool = True,
    reset: tuple[np.ndarray, np.ndarray] | None = None,
    time_unit: str = "s",
) -> CFiles:
    """Header and source of the controller whose step is ``step``.

    A step with a :class:`~nimc_toolbox.controllers._step_function.StagedStep` (the
    adaptive NIMC) is written staged: its covariances are ``state.cov``, updated in
    place by ``<name>_rls_update`` (:mod:`~nimc_toolbox.simulation._rls_kernel`) between the
    CasADi functions of the stage before and after it.

    Parameters
    ----------
    step : StepFunction
        The controller's step after ``reset`` (its ``x0`` is what ``<name>_init`` sets).
    name : str
        Prefix of every exported name, a C identifier.
    dt : float
        The sampling period the step was built for, in ``time_unit``.
    description : str
        One line on the controller, for the files' comments.
    with_x0 : bool, default True
        Write ``x0`` into the source for ``<name>_init``; False: ``<name>_init`` zeroes
        the state (a caller that sets it, such as the C loop of ``simulate``, gets a
        source that does not change with the run's initial state).
    reset : (numpy.ndarray of shape (n_states,), numpy.ndarray of shape (n_states, q)), optional
        ``(base, J)`` with the state after ``reset(dt, y0)`` equal to ``base + J y0``
        (:func:`~nimc_toolbox.codegen._export.reset_map`): the source gets
        ``<name>_reset(state, y0)``. Ignored without ``with_x0``, or where y0 would move
        a covariance.
    time_unit : str, default "s"
        The plant's time unit, which ``dt`` is in: the header's comments say it (a
        period of 0.01 h is 36 s on the firmware's clock).

    Returns
    -------
    CFiles

    Raises
    ------
    NotCompilableError
        If the step calls a function CasADi cannot generate C for (an adaptive
        integrator such as CVODES, e.g. the classic structure's internal model).
    InvalidParameterError
        For a name that is not a C identifier, or a state that is not finite.
    """
    name = check_c_name(name)
    f = step.function
    q, nsig = int(f.size1_in(1)), step.n_signals
    x0 = np.asarray(step.x0, dtype=float)
    if not np.all(np.isfinite(x0)):
        raise InvalidParameterError(f"the controller's initial state is not finite: {x0}")
    staged = step.staged
    if staged is None:
        entries = [(f"{name}_casadi", f)]
        nx, ncov, x_start, cov0 = step.n_states, 0, x0, np.zeros(0)
    else:
        entries = [(f"{name}_casadi_pre", staged.pre), (f"{name}_casadi_post", staged.post)]
        x_start, cov0 = staged.split(x0)
        nx, ncov = staged.n_small, staged.n_cov
    code, blocks, wrapped = _casadi_code(entries, name)
    up = name.upper()
    desc = description.replace("*/", "* /").replace("\n", " ")
    sizes = {
        key: max(1, *(int(getattr(e, f"sz_{key}")()) for e in wrapped))
        for key in ("arg", "res", "iw", "w")
    }
    signal_lines = []
    offset = 0
    for slot in step.signals:
        macro = f"{up}_SIGNAL_{slot.name}"
        shape = "x".join(str(s) for s in slot.shape) or "scalar"
        order = ", row-major" if len(slot.shape) > 1 else ""
        note = f"/* {slot.name}: {shape} {slot.dtype}{order} */"
        if slot.name.startswith("_"):  # the step's own helper (e.g. the pcf of an event)
            signal_lines.append(f"/* at {offset}: internal */ {note}")
        elif slot.name.isidentifier() and slot.name.isascii():
            signal_lines.append(f"#define {macro} {offset} {note}")
        else:
            signal_lines.append(f"/* at {offset}: */ {note}")
        offset += slot.size
    if staged is None:
        on_fault = "the state is\n * left as it was and u must not be applied"
        fields = f"""  double x[{max(1, nx)}]; /* controller state */
  double x_next[{max(1, nx)}]; /* work */"""
    else:
        on_fault = (
            "u must not be applied,\n * and the state is the one after this sample's "
            "monitor and RLS step (as the Python\n * controller's when its step raises; "
            "-2, and -1 from the monitor before the RLS step: left as it was)"
        )
        n_req = int(staged.pre.size1_out(1))
        n_aux = int(staged.pre.size1_out(2))
        l_max = max(b.n_params for b in staged.blocks)
        fields = f"""  double x[{max(1, nx)}]; /* controller state but the covariances */
  double cov[{max(1, ncov)}]; /* RLS covariances, column by column, updated in place */
  double x_mid[{max(1, nx)}]; /* work */
  double x_next[{max(1, nx)}]; /* work */
  double request[{max(1, n_req)}]; /* work: per model (update?, target, p) */
  double aux[{max(1, n_aux)}]; /* work: the monitor's decisions */
  double qp[{l_max}]; /* work: Q p */"""
    reset_c = _reset_code(name, step, reset, q) if with_x0 and reset is not None else ""
    reset_macro = f"#define {up}_HAS_RESET 1\n" if reset_c else ""
    reset_decl = (
        f"\n\n/* The state reset(dt, y0) leaves, for outputs y0 ({q} entries), like\n"
        f" * {name}_init for another start (the state is affine in y0); -2 if y0 is not\n"
        f" * finite (nothing changed), else 0. */\n"
        f"int {name}_reset({name}_state* state, const double* y0);"
        if reset_c
        else ""
    )
    every = "seconds" if time_unit == "s" else f"{time_unit} (the plant's time unit)"
    seconds = "" if time_unit == "s" else _in_seconds(dt, time_unit)
    header = f"""/* {name}.h: {desc}
 * exported by nimc_toolbox {__version__} (math generated by CasADi {ca.__version__}).
 *
 * At sample k call {name}_step(&state, r_k, y_prev, u) with the reference r_k and the
 * outputs measured at the previous sample, y_{{k-1}}; it writes the input u_k, to be held
 * until the next sample, every {name.upper()}_DT {every}. Start with {name}_init(&state):
 * the state the controller had after reset(dt, y0) at export time (the filter at rest
 * at y0). A return value other than 0 is a fault ({name}_fault_message): {on_fault}.
 * Codes > 0 are the controller's own (e.g. the
 * inverse lost its authority); -1: the evaluation failed; -2: r or y is not finite;
 * -3: the computed u is not finite.
 */
#ifndef {up}_H
#define {up}_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {{
#endif

#define {up}_DT {_literal(dt)} /* sampling period ({time_unit}{seconds}) */
#define {up}_N_OUTPUTS {q} /* entries of r, y and u */
#define {up}_N_STATES {nx} /* entries of state.x */
#define {up}_N_COV {ncov} /* entries of state.cov (0: not adaptive) */
#define {up}_N_SIGNALS {nsig}
{reset_macro}#define {up}_N_FAULTS {len(step.faults)}

/* offsets of the signals of the last step in state.signals */
{chr(10).join(signal_lines) if signal_lines else "/* (none) */"}

typedef struct {{
  double w[{sizes["w"]}]; /* work (first: x is never at the struct's address) */
  long long iw[{sizes["iw"]}]; /* work */
{fields}
  double signals[{max(1, nsig)}]; /* signals of the last step */
}} {name}_state;

/* Set the state the controller had at export time. */
void {name}_init({name}_state* state);{reset_decl}

/* One sample: u = u_k from r = r_k and y = y_{{k-1}} (each {q} entries); 0 or a fault. */
int {name}_step({name}_state* state, const double* r, const double* y, double* u);

/* The message of a fault code (a static string): "no fault" for 0, one per code the
 * step returns, "unknown fault" for any other. */
const char* {name}_fault_message(int code);

/* state->signals, for callers that do not see the struct (a foreign-function interface). */
const double* {name}_signals(const {name}_state* state);

/* sizeof({name}_state), for callers that allocate it themselves. */
size_t {name}_state_size(void);

#ifdef __cplusplus
}}
#endif

#endif /* {up}_H */
"""
    faults = "\n".join(
        f"  if (code == {i}) return {c_string(_fault_text(m))};"
        for i, m in enumerate(step.faults, start=1)
    )
    init = _init_code(name, nx, x_start, ncov, cov0, nsig, with_x0) + reset_c
    body = _step_code(name, step, sizes) if staged is None else _staged_step_code(name, step, sizes)
    source = f"""/* {name}.c: {desc}
 * exported by nimc_toolbox {__version__}; the math below is generated by CasADi
 * {ca.__version__} (one C function per block: {", ".join(blocks)}{
        "; the RLS update in place: " + name + "_rls_update" if staged is not None else ""
    }). See {name}.h.
 */
#include "{name}.h"
{"#include <math.h>" + chr(10) if staged is not None else ""}
/* CasADi's entry points stay in this file */
#if defined(__GNUC__)
#define CASADI_SYMBOL_EXPORT static __attribute__((unused))
#else
#define CASADI_SYMBOL_EXPORT static
#endif

{code}{rls_kernel(name) if staged is not None else ""}
/* ---- the controller's API ---- */
{init}
static int {name}_finite(const double* v) {{
  int i;
  for (i = 0; i < {q}; ++i) {{
    if (!(v[i] - v[i] == 0.0)) return 0; /* NaN or infinite */
  }}
  return 1;
}}
{body}
const char* {name}_fault_message(int code) {{
  if (code == 0) return "no fault";
{faults}
  if (code == -1) return "the CasADi evaluation failed";
  if (code == -2) return "r or y is not finite (NaN or infinite)";
  if (code == -3) return "the computed input is not finite";
  return "unknown fault";
}}

const double* {name}_signals(const {name}_state* state) {{
  return state->signals;
}}

size_t {name}_state_size(void) {{
  return sizeof({name}_state);
}}
"""
    all_blocks = (*blocks, f"{name}_rls_update") if staged is not None else blocks
    return CFiles(header, source, all_blocks)


def _array(values: np.ndarray) -> str:
    """A C initializer's entries, ten to a line."""
    return _array_text([_literal(v) for v in values] or ["0.0"])


def _array_text(text: list[str]) -> str:
    lines = [", ".join(text[i : i + 10]) for i in range(0, len(text), 10)]
    return "\n  " + ",\n  ".join(lines) + "\n"


def _reset_code(name: str, step: StepFunction, reset: tuple[np.ndarray, np.ndarray], q: int) -> str:
    """``<name>_reset``: x = base + J y0 (J's nonzeros only), or "" where y0 moves a covariance."""
    base, J = (np.asarray(a, dtype=float) for a in reset)
    J = J.reshape(base.size, q)
    staged = step.staged
    if staged is not None:
        base_x, _ = staged.split(base)
        J_x = J[staged.kept]
        moved = np.ones(base.size, dtype=bool)
        moved[staged.kept] = False
        if np.any(J[moved] != 0.0):
            return ""
        cov_line = f"\n  for (i = 0; i < {staged.n_cov}; ++i) state->cov[i] = {name}_cov0[i];"
    else:
        base_x, J_x, cov_line = base, J, ""
    if not (np.all(np.isfinite(base_x)) and np.all(np.isfinite(J_x))):
        return ""
    rows, cols = np.nonzero(J_x)
    nnz = rows.size
    nx, nsig = base_x.size, step.n_signals
    ints = lambda v: _array_text([str(int(i)) for i in v])  # noqa: E731
    tables = [f"static const double {name}_reset_base[{max(1, nx)}] = {{{_array(base_x)}}};"]
    if nnz:
        tables += [
            f"static const int {name}_reset_row[{nnz}] = {{{ints(rows)}}};",
            f"static const int {name}_reset_col[{nnz}] = {{{ints(cols)}}};",
            f"static const double {name}_reset_gain[{nnz}] = {{{_array(J_x[rows, cols])}}};",
        ]
    gains = (
        f"\n  for (i = 0; i < {nnz}; ++i)\n"
        f"    state->x[{name}_reset_row[i]] += {name}_reset_gain[i] * y0[{name}_reset_col[i]];"
        if nnz
        else ""
    )
    return (
        "\n".join(tables)
        + f"""

int {name}_reset({name}_state* state, const double* y0) {{
  int i;
  for (i = 0; i < {q}; ++i) {{
    if (!(y0[i] - y0[i] == 0.0)) return -2; /* NaN or infinite */
  }}
  for (i = 0; i < {nx}; ++i) state->x[i] = {name}_reset_base[i];{gains}{cov_line}
  for (i = 0; i < {max(1, nsig)}; ++i) state->signals[i] = 0.0;
  return 0;
}}
"""
    )


def _init_code(
    name: str, nx: int, x0: np.ndarray, ncov: int, cov0: np.ndarray, nsig: int, with_x0: bool
) -> str:
    """``<name>_init`` (and the constant initial state it copies)."""
    lines = []
    if with_x0:
        lines.append(f"static const double {name}_x0[{max(1, nx)}] = {{{_array(x0)}}};")
        if ncov:
            lines.append(f"static const double {name}_cov0[{ncov}] = {{{_array(cov0)}}};")
    x_src = f"{name}_x0[i]" if with_x0 else "0.0"
    cov_src = f"{name}_cov0[i]" if with_x0 else "0.0"
    cov_line = f"\n  for (i = 0; i < {ncov}; ++i) state->cov[i] = {cov_src};" if ncov else ""
    lines.append(f"""
void {name}_init({name}_state* state) {{
  int i;
  for (i = 0; i < {nx}; ++i) state->x[i] = {x_src};{cov_line}
  for (i = 0; i < {max(1, nsig)}; ++i) state->signals[i] = 0.0;
}}
""")
    return "\n".join(lines)


def _step_code(name: str, step: StepFunction, sizes: dict[str, int]) -> str:
    """``<name>_step`` of a step that is one CasADi function."""
    nx, nsig = step.n_states, step.n_signals
    return f"""
int {name}_step({name}_state* state, const double* r, const double* y, double* u) {{
  const double* arg[{sizes["arg"]}];
  double* res[{sizes["res"]}];
  double fault = 0.0;
  int i;
  if (!{name}_finite(r) || !{name}_finite(y)) return -2;
  arg[0] = state->x;
  arg[1] = r;
  arg[2] = y;
  res[0] = state->x_next;
  res[1] = u;
  res[2] = {"state->signals" if nsig else "0"};
  res[3] = &fault;
  if ({name}_casadi(arg, res, state->iw, state->w, 0)) return -1;
  if (fault != 0.0) return (int)fault;
  if (!{name}_finite(u)) return -3;
  for (i = 0; i < {nx}; ++i) state->x[i] = state->x_next[i];
  return 0;
}}
"""


def _staged_step_code(name: str, step: StepFunction, sizes: dict[str, int]) -> str:
    """``<name>_step`` of a staged step: pre, the RLS updates in place, post."""
    staged = step.staged
    assert staged is not None
    nx, nsig = staged.n_small, step.n_signals
    calls = "".join(rls_call(name, b, "state") for b in staged.blocks)
    return f"""
int {name}_step({name}_state* state, const double* r, const double* y, double* u) {{
  const double* arg[{sizes["arg"]}];
  double* res[{sizes["res"]}];
  double fault = 0.0, rls_fault = 0.0;
  int i, code = 0;
  if (!{name}_finite(r) || !{name}_finite(y)) return -2;
  /* the monitor and the learning pair of this sample */
  arg[0] = state->x;
  arg[1] = r;
  arg[2] = y;
  res[0] = state->x_mid;
  res[1] = state->request;
  res[2] = state->aux;
  if ({name}_casadi_pre(arg, res, state->iw, state->w, 0)) return -1;
  /* the RLS updates it asked for, in place */
{calls}  /* the filter, the adapted inverse, the limits */
  arg[0] = state->x_mid;
  arg[1] = state->aux;
  arg[2] = r;
  arg[3] = y;
  arg[4] = &rls_fault;
  res[0] = state->x_next;
  res[1] = u;
  res[2] = {"state->signals" if nsig else "0"};
  res[3] = &fault;
  if ({name}_casadi_post(arg, res, state->iw, state->w, 0)) code = -1;
  else if (fault != 0.0) code = (int)fault;
  else if (!{name}_finite(u)) code = -3;
  if (code != 0) {{ /* the state after this sample's monitor and RLS step */
    for (i = 0; i < {nx}; ++i) state->x[i] = state->x_mid[i];
    return code;
  }}
  for (i = 0; i < {nx}; ++i) state->x[i] = state->x_next[i];
  return 0;
}}
"""
