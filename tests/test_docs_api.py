"""Every public name is in the API reference, so a new name without a docs entry goes red.

The API reference (``docs/api/*.rst``) lists the names by hand, grouped by topic; Sphinx
generates a page per entry. This test reads those source files (no Sphinx build, well
under a second). Public names are the ``__all__`` of :mod:`nimc_toolbox`, of each of its
subpackages, of the modules those lists export (:mod:`nimc_toolbox.references`,
:mod:`nimc_toolbox.exceptions`) and of :mod:`nimc_toolbox.fuzzy.io`. A name ``N`` of
module ``M`` is documented when a page has

* ``N`` in an ``.. autosummary::`` list after ``.. currentmodule:: M``;
* ``M.N`` (or ``N`` under ``.. currentmodule:: M``) as the target of an ``.. auto*::`` or
  ``.. py:*::`` directive;
* a cross-reference ``:role:`N <TARGET>``` under ``.. currentmodule:: M`` whose target
  is the very same object (a re-export, documented where it lives); or,
* for a module in an ``__all__``, an ``.. automodule::`` of it.

Every entry must name an object that exists, and a cross-reference must point at the
object its title names.
"""

import importlib
import pkgutil
import re
import types
from pathlib import Path

import pytest

ROOT = "nimc_toolbox"
API = Path(__file__).parents[1] / "docs" / "api"
EXTRA_PUBLIC_MODULES = ("nimc_toolbox.fuzzy.io",)
"""Public modules that no ``__all__`` lists (the contract names ``nimc_toolbox.fuzzy.io``)."""

_MODULE = re.compile(r"^\.\. (?:currentmodule|py:currentmodule|module|py:module)::\s*(\S+)")
_AUTOMODULE = re.compile(r"^\.\. automodule::\s*(\S+)")
_FACE = re.compile(r"^\.\. nimc-face::\s*(\S+)")
_DIRECTIVE = re.compile(r"^\s*\.\. (?:auto\w+|py:\w+)::\s*([\w.]+)")
_AUTOSUMMARY = re.compile(r"^\s*\.\. autosummary::")
_XREF = re.compile(r":(?:py:)?\w+:`~?([\w.]+)\s*<~?([\w.]+)>`")


def resolve(dotted: str) -> object:
    """The object a dotted path names, attribute by attribute from the top package.

    Attributes win over submodules, as for Sphinx: ``nimc_toolbox.experiments.compare``
    is the function the package exports, not the module ``compare.py``.
    """
    first, *rest = dotted.split(".")
    obj: object = importlib.import_module(first)
    path = first
    for part in rest:
        path += "." + part
        obj = getattr(obj, part) if hasattr(obj, part) else importlib.import_module(path)
    return obj


def parse(text: str) -> tuple[set[str], list[tuple[str, str]], set[str]]:
    """What one reference page documents.

    Returns
    -------
    names : set of str
        Fully qualified names of autosummary entries and directive targets.
    aliases : list of (str, str)
        (``M.N``, target) of each cross-reference ``:role:`N <target>``` under module M.
    modules : set of str
        Modules given an ``.. automodule::``.
    """
    names: set[str] = set()
    aliases: list[tuple[str, str]] = []
    modules: set[str] = set()
    current = ROOT
    in_summary = False
    for line in text.splitlines():
        if in_summary:
            stripped = line.strip()
            if not stripped:
                continue
            if line.startswith((" ", "\t")):
                if not stripped.startswith(":"):  # not an option such as :toctree:
                    names.add(f"{current}.{stripped.lstrip('~')}")
                continue
            in_summary = False
        if m := _FACE.match(line):  # the directive writes the whole __all__ (docs/_ext)
            face = m.group(1)
            modules.add(face)
            names |= {f"{face}.{n}" for n in importlib.import_module(face).__all__}
        elif m := _AUTOMODULE.match(line):
            modules.add(m.group(1))
            current = m.group(1)
        elif m := _MODULE.match(line):
            current = m.group(1)
        elif _AUTOSUMMARY.match(line):
            in_summary = True
        elif m := _DIRECTIVE.match(line):
            target = m.group(1)
            names.add(target if target.startswith(ROOT + ".") else f"{current}.{target}")
        for m in _XREF.finditer(line):
            aliases.append((f"{current}.{m.group(1)}", m.group(2)))
    return names, aliases, modules


def public_modules() -> list[str]:
    """The root, its subpackages, the modules their ``__all__`` exports, and the extras."""
    root = importlib.import_module(ROOT)
    queue = [ROOT]
    queue += [m.name for m in pkgutil.walk_packages(root.__path__, ROOT + ".") if m.ispkg]
    queue += list(EXTRA_PUBLIC_MODULES)
    seen: list[str] = []
    while queue:
        name = queue.pop(0)
        if name in seen or name.split(".")[-1].startswith("_"):
            continue
        seen.append(name)
        module = importlib.import_module(name)
        for attr in getattr(module, "__all__", ()):
            obj = getattr(module, attr)
            if isinstance(obj, types.ModuleType) and obj.__name__.startswith(ROOT):
                queue.append(obj.__name__)
    return seen


def missing_names(pages: dict[str, str], modules: list[str]) -> list[str]:
    """One message per public name the pages do not document, or document wrongly."""
    names: set[str] = set()
    documented_modules: set[str] = set()
    problems = []
    for page, text in pages.items():
        found, aliases, automodules = parse(text)
        names |= found
        documented_modules |= automodules
        for alias, target in aliases:
            try:
                same = resolve(alias) is resolve(target)
            except (ImportError, AttributeError):
                continue  # a plain cross-reference to a name that is not an alias here
            if same:
                names.add(alias)
            elif alias.rsplit(".", 1)[0] in modules and alias.rsplit(".", 1)[1] in getattr(
                importlib.import_module(alias.rsplit(".", 1)[0]), "__all__", ()
            ):
                problems.append(f"{page}: {alias} is cross-referenced to another object {target}")
        for name in sorted(found):
            try:
                resolve(name)
            except (ImportError, AttributeError):
                problems.append(f"{page}: {name} does not exist")
    for modname in modules:
        module = importlib.import_module(modname)
        if modname not in documented_modules:
            problems.append(f"module {modname} has no '.. automodule::' page")
        for attr in module.__all__:
            obj = getattr(module, attr)
            if isinstance(obj, types.ModuleType):
                if obj.__name__ not in documented_modules:
                    problems.append(f"module {obj.__name__} (in {modname}.__all__) has no page")
            elif f"{modname}.{attr}" not in names and not reexported(obj, modname, names):
                problems.append(f"{modname}.{attr} is not in the API reference")
    return problems


def reexported(obj: object, modname: str, names: set[str]) -> bool:
    """Whether a subpackage's class or function is documented where its parent re-exports it.

    ``nimc_toolbox.experiments.reproduction.reproduce`` is documented as
    ``nimc_toolbox.experiments.reproduce``: the same object, one page. Only for packages
    nested in another public package, and only for classes and functions (equal constants
    need not be one object).
    """
    if modname.count(".") < 2 or not callable(obj):
        return False
    parent = modname.rsplit(".", 1)[0]
    return any(name.startswith(parent + ".") and _resolves_to(name, obj) for name in sorted(names))


def _resolves_to(name: str, obj: object) -> bool:
    try:
        return resolve(name) is obj
    except (ImportError, AttributeError):
        return False


def reference_pages() -> dict[str, str]:
    return {p.name: p.read_text(encoding="utf-8") for p in sorted(API.glob("*.rst"))}


def test_every_public_name_is_in_the_api_reference():
    modules = public_modules()
    assert {"nimc_toolbox.controllers", "nimc_toolbox.fuzzy.io", "nimc_toolbox.exceptions"} <= set(
        modules
    ), modules
    problems = missing_names(reference_pages(), modules)
    if problems:
        pytest.fail(
            f"{len(problems)} problem(s) in docs/api/ (add the name to the autosummary list of "
            "its module's page):\n" + "\n".join(problems)
        )


# Self-tests: the checker finds what it is meant to find.


def test_checker_reports_a_missing_and_a_stale_name():
    page = """
.. automodule:: nimc_toolbox.references

.. currentmodule:: nimc_toolbox.references

.. autosummary::
   :toctree: generated/

   square
   no_such_reference
"""
    problems = missing_names({"x.rst": page}, ["nimc_toolbox.references"])
    assert "x.rst: nimc_toolbox.references.no_such_reference does not exist" in problems
    assert "nimc_toolbox.references.sine is not in the API reference" in problems
    assert not any("references.square" in p for p in problems)


def test_checker_accepts_reexports_only_when_they_point_at_the_same_object():
    page = """
.. automodule:: nimc_toolbox

.. currentmodule:: nimc_toolbox

:func:`simulate <nimc_toolbox.simulation.simulate>` and
:func:`compare <nimc_toolbox.simulation.simulate>`.
"""
    problems = missing_names({"x.rst": page}, ["nimc_toolbox"])
    assert "nimc_toolbox.simulate is not in the API reference" not in problems
    assert "nimc_toolbox.compare is not in the API reference" in problems
    assert (
        "x.rst: nimc_toolbox.compare is cross-referenced to another object "
        "nimc_toolbox.simulation.simulate"
    ) in problems
