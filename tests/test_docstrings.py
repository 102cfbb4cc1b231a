"""The public API's docstrings document exactly the parameters of their signatures.

In the spirit of python-control's ``docstrings_test.py``: every public name in the
``__all__`` of :mod:`nimc_toolbox` and of each subpackage (and of the modules those
``__all__`` lists export, such as :mod:`nimc_toolbox.references`) is checked. A function's
docstring is parsed with :mod:`numpydoc.docscrape`; each parameter of its signature (but
``self``/``cls``) must appear in the Parameters section, and each documented parameter
must be in the signature (no stale docs). A class's ``__init__`` parameters are looked up
in the class docstring's Parameters or Attributes section; its public methods are checked
like functions. All failures are reported in one assertion.
"""

import enum
import fnmatch
import importlib
import inspect
import types
import warnings
from collections.abc import Callable, Iterator

import pytest
from numpydoc.docscrape import NumpyDocString

ROOT = "nimc_toolbox"
SUBPACKAGES = (
    "fuzzy",
    "plants",
    "filters",
    "references",
    "controllers",
    "simulation",
    "design",
    "codegen",
    "experiments",
)

# Modules being rewritten in other branches right now: their docstrings are not checked
# here (and ruff's D rules skip them in pyproject.toml). Remove an entry once that
# branch is merged and its docstrings pass. Entries are fnmatch patterns of module names.
PENDING = {
    "nimc_toolbox.experiments.reproduction._report",
    "nimc_toolbox.experiments.reproduction._reproduction",
    "nimc_toolbox.experiments.reproduction._pipeline",
    "nimc_toolbox.experiments.reproduction._scenarios",
    "nimc_toolbox.experiments.reproduction._ablations*",
    "nimc_toolbox.controllers._adaptation",
    "nimc_toolbox.controllers._strategy",
    "nimc_toolbox*.sweep*",  # not in this tree yet
    "nimc_toolbox*.nmpc*",  # not in this tree yet
}


def pending(module: str | None) -> bool:
    """Whether ``module`` is one of the :data:`PENDING` modules."""
    return any(fnmatch.fnmatchcase(module or "", pattern) for pattern in PENDING)


def ours(module: str | None) -> bool:
    """Whether ``module`` is the package's (or this file, for the self-test)."""
    return module is not None and (module.startswith(ROOT) or module == __name__)


def documented(doc: str | None, sections: tuple[str, ...]) -> set[str]:
    """The names listed in the given sections of a numpydoc docstring.

    Raises
    ------
    ValueError
        If numpydoc cannot parse ``doc``.
    """
    if not doc:
        return set()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an unknown section heading is a failure too
        parsed = NumpyDocString(doc)
    names = set()
    for section in sections:
        for item in parsed[section]:
            for name in item.name.split(","):  # "x1, x2 : float"
                names.add(name.strip().replace("\\", "").lstrip("*"))
    names.discard("")
    return names


def check_signature(func: Callable, doc: str | None, where: str, init: bool = False) -> list[str]:
    """The problems of one callable: undocumented and stale parameters.

    Parameters
    ----------
    func : callable
        Function, method or class whose signature is checked.
    doc : str or None
        Its docstring (for a class, the class docstring).
    where : str
        Qualified name used in the messages.
    init : bool, default False
        Whether ``func`` is a class; then the Attributes section documents parameters
        too, and it is not checked for stale entries (attributes need not be parameters).

    Returns
    -------
    list of str
        One message per problem, empty if the docstring matches the signature.
    """
    try:
        sig = inspect.signature(func)
    except (TypeError, ValueError):
        return []
    params = [p for name, p in sig.parameters.items() if name not in ("self", "cls")]
    try:
        listed = documented(doc, ("Parameters", "Other Parameters"))
        extra = documented(doc, ("Attributes",)) if init else set()
    except Exception as exc:
        return [f"{where}: docstring does not parse ({exc})"]
    problems = []
    for p in params:
        if p.name not in listed | extra:
            problems.append(f"{where}: parameter {p.name!r} is not documented")
    names = {p.name for p in params}
    for name in sorted(listed - names):
        problems.append(f"{where}: documented parameter {name!r} is not in the signature")
    return problems


def public_objects() -> Iterator[tuple[str, object]]:
    """(qualified name, object) for each public name of the walked ``__all__`` lists."""
    seen_modules: set[str] = set()
    seen_objects: set[int] = set()
    queue = [ROOT, *(f"{ROOT}.{name}" for name in SUBPACKAGES)]
    while queue:
        modname = queue.pop(0)
        if modname in seen_modules:
            continue
        seen_modules.add(modname)
        module = importlib.import_module(modname)
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name)
            if isinstance(obj, types.ModuleType):
                if obj.__name__.startswith(ROOT):
                    queue.append(obj.__name__)
                continue
            if id(obj) in seen_objects or not callable(obj):
                continue
            seen_objects.add(id(obj))
            yield f"{modname}.{name}", obj


def own_init(cls: type) -> Callable | None:
    """The ``__init__`` a class gets from the package, or None if it is inherited.

    ``object``, ``Enum``, ``Protocol``, exceptions and so on bring a generic ``__init__``
    that the class docstring need not describe.
    """
    if issubclass(cls, enum.Enum):
        return None
    for base in cls.__mro__:
        if "__init__" in vars(base):
            init = vars(base)["__init__"]  # a Protocol's is typing's, put in its __dict__
            return init if ours(getattr(init, "__module__", None)) else None
    return None


CALLED = {"__call__"}
"""Dunder methods that are public API (an inverse model or a membership is called)."""


def public_methods(cls: type) -> Iterator[tuple[str, Callable]]:
    """The public methods (and ``__call__``) the package defines on ``cls`` or its bases."""
    seen = set()
    for base in cls.__mro__:
        if not ours(base.__module__) or pending(base.__module__):
            continue
        for name, attr in vars(base).items():
            if (name.startswith("_") and name not in CALLED) or name in seen:
                continue
            seen.add(name)
            if isinstance(attr, staticmethod | classmethod):
                yield name, getattr(cls, name)
            elif inspect.isfunction(attr):
                yield name, getattr(cls, name)


def check_object(where: str, obj: object) -> list[str]:
    """The problems of one public function or class (its ``__init__`` and methods)."""
    if pending(getattr(obj, "__module__", None)):
        return []
    if not inspect.isclass(obj):
        return check_signature(obj, inspect.getdoc(obj), where)
    problems = []
    cls_doc = inspect.getdoc(obj)
    init = own_init(obj)
    if init is not None:
        problems += check_signature(obj, cls_doc, where, init=True)
    elif cls_doc:  # no __init__ of ours: a Parameters section would be stale
        problems += check_signature(lambda: None, cls_doc, where)
    for name, method in public_methods(obj):
        problems += check_signature(method, inspect.getdoc(method), f"{where}.{name}")
    return problems


def test_docstrings_document_the_signatures():
    """Every public function, class and method documents exactly its parameters."""
    problems = []
    count = 0
    for where, obj in public_objects():
        count += 1
        problems += check_object(where, obj)
    assert count > 100, f"only {count} public objects found: is the walk broken?"
    if problems:
        pytest.fail(f"{len(problems)} docstring problems:\n" + "\n".join(problems))


def test_pending_modules_are_skipped():
    """The PENDING list matches the modules it names (and only those)."""
    assert pending("nimc_toolbox.experiments.reproduction._report")
    assert pending("nimc_toolbox.experiments.reproduction._ablations_fuzzy")
    assert pending("nimc_toolbox.design.sweep")
    assert not pending("nimc_toolbox.experiments.reproduction._specs")
    assert not pending("nimc_toolbox.controllers._nimc")


# Self-test: the checker finds what it is meant to find in made-up functions.


def _made_up(x, y, *args, scale=1.0, **kwargs):
    """Add things.

    Parameters
    ----------
    x : float
        First.
    *args : float
        More.
    scale, gone : float
        Scale, and a parameter that no longer exists.
    **kwargs
        Options.
    """


class _MadeUp:
    """A made-up class.

    Parameters
    ----------
    a : int
        Documented as a parameter.

    Attributes
    ----------
    b : int
        Documented as an attribute.
    """

    def __init__(self, a, b, c):
        pass

    def method(self, z):
        """Do nothing.

        Parameters
        ----------
        z : int
            Ignored.
        """


@pytest.mark.parametrize(
    ("obj", "expected"),
    [
        (
            _made_up,
            [
                "f: parameter 'y' is not documented",
                "f: documented parameter 'gone' is not in the signature",
            ],
        ),
        (_MadeUp, ["f: parameter 'c' is not documented"]),
        (_MadeUp.method, []),
    ],
)
def test_checker_finds_missing_and_stale_parameters(obj, expected):
    """The checker reports a missing parameter and a stale one, and nothing else."""
    assert sorted(check_object("f", obj)) == sorted(expected)


def test_checker_reports_unparsable_docstrings():
    """A docstring numpydoc cannot parse is a failure, not a silent pass."""

    def bad(x):
        """Do nothing.

        Parameters
        ----------
        x : int
            Ignored.

        Parameters
        ----------
        x : int
            Twice.
        """

    (problem,) = check_signature(bad, inspect.getdoc(bad), "bad")
    assert "does not parse" in problem
