"""The package's layering, checked on the source (an AST walk, no imports executed).

Each folder imports only from the layers before it (leaves first); no module imports
another module's private names or reads another object's private attributes; no
function-level import of the package dodges a cycle (there is no exception); a private
module (``_name.py``) is imported only from inside its own package (every other module
reaches it through the package's ``__init__``); no module-level import cycle anywhere,
inside a folder included (imports under ``TYPE_CHECKING`` do not run and do not count);
no module is much over 800 lines.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).parents[1] / "nimc_toolbox"

RANK = {
    "_version": 0,
    "exceptions": 0,
    "_validation": 1,
    "_files": 1,
    "_folders": 1,
    "_limits": 1,
    "_threads": 1,
    "_memory": 1,
    "_solver_log": 1,
    "fuzzy": 2,
    "plants": 3,
    "filters": 4,
    "references": 5,
    "estimation": 6,
    "controllers": 7,
    "simulation": 8,
    "design": 9,
    "codegen": 10,
    "experiments": 11,
    "cli": 12,
    "__init__": 13,
    "__main__": 14,
}
"""Layer of each top-level module or folder; an import may only go to an equal or lower one."""

ALLOWED_LATE_IMPORTS: set[tuple[str, str]] = set()
"""(file, imported module) pairs allowed inside a function: none."""

MAX_LINES = 820
"""A module longer than this is more than one idea: split it ("well under 800" is the aim)."""

MODULES = sorted(PACKAGE.rglob("*.py"))


def component(module: str) -> str:
    """'nimc_toolbox.fuzzy._fbf' -> 'fuzzy'; 'nimc_toolbox' -> '__init__'."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports(path: Path) -> list[tuple[str, list[str], bool]]:
    """(imported module, names, inside a function) for every import of the package."""
    tree = ast.parse(path.read_text())
    here = module_name(path)
    package = here if path.name == "__init__.py" else here.rsplit(".", 1)[0]
    out = []

    def visit(node: ast.AST, nested: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inner = nested or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef)
            if isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package.split(".")
                    base = base[: len(base) - child.level + 1]
                    mod = ".".join(base + ([child.module] if child.module else []))
                else:
                    mod = child.module or ""
                if mod.split(".")[0] == "nimc_toolbox":
                    if child.module is None:  # "from .. import design": the submodules
                        out.extend((f"{mod}.{a.name}", [], inner) for a in child.names)
                    else:
                        out.append((mod, [a.name for a in child.names], inner))
            elif isinstance(child, ast.Import):
                for a in child.names:
                    if a.name.split(".")[0] == "nimc_toolbox":
                        out.append((a.name, [], inner))
            visit(child, inner)

    visit(tree, False)
    return out


def is_type_checking_block(node: ast.AST) -> bool:
    return isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_point_down_the_layers(path):
    source = component(module_name(path)) if path.parent != PACKAGE else path.stem
    assert source in RANK, f"{path}: add its layer to RANK"
    for mod, _names, _nested in imports(path):
        # a subpackage's __init__ importing its own modules, or a module importing a
        # sibling, stays in its layer; everything else must go down
        target = component(mod) if mod != "nimc_toolbox" else "__init__"
        if (str(path.relative_to(PACKAGE)), mod) in ALLOWED_LATE_IMPORTS:
            continue  # a deprecated alias, imported on first use
        assert RANK[target] <= RANK[source], (
            f"{path.relative_to(PACKAGE)} ({source}) imports {mod} ({target}), a higher layer"
        )


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_function_level_imports_of_the_package(path):
    rel = str(path.relative_to(PACKAGE))
    for mod, _names, nested in imports(path):
        if nested:
            assert (rel, mod) in ALLOWED_LATE_IMPORTS, (
                f"{rel} imports {mod} inside a function; import it at module level"
            )


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_private_names_of_other_modules(path):
    rel = str(path.relative_to(PACKAGE))
    for mod, names, _nested in imports(path):
        private = [
            n
            for n in names
            if n.startswith("_") and not n.startswith("__") and f"{mod}.{n}" not in MODULE_NAMES
        ]  # a private submodule is the private-module rule's business, not this one's
        assert not private, f"{rel} imports private names {private} from {mod}"
    tree = ast.parse(path.read_text())
    own_copies = _copies_of_self(tree)
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_"):
            if node.attr.startswith("__") and node.attr.endswith("__"):
                continue
            owner = node.value
            if isinstance(owner, ast.Name) and owner.id in ("self", "cls"):
                continue
            if isinstance(owner, ast.Name) and (owner.id, node.lineno) in own_copies:
                continue
            if isinstance(owner, ast.Call) and ast.unparse(owner.func) in ("super", "type"):
                continue
            raise AssertionError(
                f"{rel}:{node.lineno} reads the private attribute {ast.unparse(node)}"
            )


def _copies_of_self(tree: ast.AST) -> set[tuple[str, int]]:
    """(name, line) pairs inside methods where ``name`` is a copy of ``self``.

    ``other = copy.copy(self)`` followed by ``other._values = ...`` is a class setting up
    its own instance, not a reach into another object.
    """
    allowed = set()
    for fn in ast.walk(tree):
        if not isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        names = set()
        for node in ast.walk(fn):
            if isinstance(node, ast.Assign) and isinstance(node.value, ast.Call):
                call = ast.unparse(node.value)
                if call in ("copy.copy(self)", "copy.deepcopy(self)"):
                    names |= {t.id for t in node.targets if isinstance(t, ast.Name)}
        for node in ast.walk(fn):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
                if node.value.id in names:
                    allowed.add((node.value.id, node.lineno))
    return allowed


def test_the_checks_see_a_violation():
    """The walkers find an upward, a late and a private import in a made-up module."""
    fake = PACKAGE / "fuzzy" / "_architecture_probe.py"
    fake.write_text(
        "from ..simulation import simulate\n"
        "def f(plant):\n"
        "    from ..controllers import NIMC\n"
        "    return plant._d\n"
    )
    try:
        found = imports(fake)
        assert ("nimc_toolbox.simulation", ["simulate"], False) in found
        assert ("nimc_toolbox.controllers", ["NIMC"], True) in found
        with pytest.raises(AssertionError, match="higher layer"):
            test_imports_point_down_the_layers(fake)
        with pytest.raises(AssertionError, match="inside a function"):
            test_no_function_level_imports_of_the_package(fake)
        with pytest.raises(AssertionError, match=r"private attribute plant\._d"):
            test_no_private_names_of_other_modules(fake)
    finally:
        fake.unlink()


MODULE_NAMES = {module_name(p): p for p in MODULES}


def resolve(mod: str, names: list[str]) -> list[str]:
    """The modules an import statement loads: ``pkg.name`` where that is a module."""
    out = []
    for n in names:
        if f"{mod}.{n}" in MODULE_NAMES:
            out.append(f"{mod}.{n}")
        elif mod in MODULE_NAMES:
            out.append(mod)
    if not names and mod in MODULE_NAMES:
        out.append(mod)
    return list(dict.fromkeys(out))


def runtime_imports(path: Path) -> list[str]:
    """Package modules ``path`` loads when it is imported (not in functions or TYPE_CHECKING)."""
    tree = ast.parse(path.read_text())
    here = module_name(path)
    package = here if path.name == "__init__.py" else here.rsplit(".", 1)[0]
    out: list[str] = []

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
                continue
            if is_type_checking_block(child):
                for other in child.orelse:
                    visit(ast.Module(body=[other], type_ignores=[]))
                continue
            if isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package.split(".")
                    base = base[: len(base) - child.level + 1]
                    mod = ".".join(base + ([child.module] if child.module else []))
                else:
                    mod = child.module or ""
                if mod.split(".")[0] == "nimc_toolbox":
                    out.extend(resolve(mod, [a.name for a in child.names]))
            elif isinstance(child, ast.Import):
                out.extend(resolve(a.name, []) for a in child.names if a.name in MODULE_NAMES)
            visit(child)

    visit(tree)
    return [m if isinstance(m, str) else m[0] for m in out if m]


def owner_of_private(mod: str) -> str | None:
    """The package whose internal ``mod`` is (``a.b._c.d`` -> ``a.b``), None if public."""
    parts = mod.split(".")
    for i, part in enumerate(parts):
        if part.startswith("_") and not part.startswith("__"):
            return ".".join(parts[:i])
    return None


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_private_modules_are_imported_only_from_inside_their_package(path):
    here = module_name(path)
    for mod, names, _nested in imports(path):
        for target in [mod, *(f"{mod}.{n}" for n in names if f"{mod}.{n}" in MODULE_NAMES)]:
            owner = owner_of_private(target)
            if owner is None:
                continue
            assert here == owner or here.startswith(owner + "."), (
                f"{path.relative_to(PACKAGE)} imports {target}, an internal of {owner}: "
                f"import the name from {owner}'s __init__ instead"
            )


def import_cycles() -> list[list[str]]:
    """Strongly connected components (size > 1, or a module importing itself)."""
    graph = {m: set(runtime_imports(p)) for m, p in MODULE_NAMES.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []
    counter = [0]

    def strong(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1 or v in graph[v]:
                found.append(sorted(comp))

    for v in graph:
        if v not in index:
            strong(v)
    return found


def test_no_module_level_import_cycles():
    assert import_cycles() == []


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_modules_stay_small(path):
    n = len(path.read_text().splitlines())
    assert n <= MAX_LINES, f"{path.relative_to(PACKAGE)} has {n} lines: split it"


def test_the_new_checks_see_a_violation(monkeypatch):
    """A private import from outside, a two-module cycle and a long module are all caught."""
    probe_a = PACKAGE / "fuzzy" / "_probe_a.py"
    probe_b = PACKAGE / "fuzzy" / "_probe_b.py"
    probe_a.write_text("from ._probe_b import x\n" + "y = 1\n" * (MAX_LINES + 1))
    probe_b.write_text(
        "from typing import TYPE_CHECKING\n"
        "from ._probe_a import y\n"
        "from ..plants._plant import Plant\n"
        "if TYPE_CHECKING:\n"
        "    from ..filters._design import design_filter\n"
        "x = 1\n"
    )
    try:
        for p in (probe_a, probe_b):
            MODULE_NAMES[module_name(p)] = p
        assert ["nimc_toolbox.fuzzy._probe_a", "nimc_toolbox.fuzzy._probe_b"] in import_cycles()
        assert "nimc_toolbox.filters._design" not in runtime_imports(probe_b)
        with pytest.raises(AssertionError, match=r"internal of nimc_toolbox\.plants"):
            test_private_modules_are_imported_only_from_inside_their_package(probe_b)
        with pytest.raises(AssertionError, match="split it"):
            test_modules_stay_small(probe_a)
    finally:
        for p in (probe_a, probe_b):
            MODULE_NAMES.pop(module_name(p), None)
            p.unlink()


PUBLIC_NAMES = Path(__file__).parent / "data" / "public_names.json"
"""Every package face's ``__all__`` before the package's internals were marked private."""


@pytest.mark.parametrize("face", sorted(__import__("json").loads(PUBLIC_NAMES.read_text())))
def test_every_public_name_of_the_first_layout_is_still_there(face):
    import importlib
    import json

    names = json.loads(PUBLIC_NAMES.read_text())[face]
    module = importlib.import_module(face)
    removed = set(REMOVED.get(face, ()))
    missing = [n for n in names if n not in removed and not hasattr(module, n)]
    assert missing == [], f"{face} lost {missing}: restore them or list them in REMOVED"
    assert removed <= set(names)


REMOVED = {
    "nimc_toolbox.controllers": ("seed_features",),
}
"""Names removed on purpose (the first release's deprecated aliases; docs/changelog.md)."""
