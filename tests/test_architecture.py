"""The package's layering, checked on the source (an AST walk, no imports executed).

Each folder imports only from the layers before it (leaves first); no module imports
another module's private names or reads another object's private attributes; no
function-level import of the package dodges a cycle (the one exception is the
deprecated alias of ``nimc_toolbox.controllers.identify``).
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
    "fuzzy": 2,
    "plants": 3,
    "filters": 4,
    "references": 5,
    "controllers": 6,
    "simulation": 7,
    "design": 8,
    "codegen": 9,
    "experiments": 10,
    "cli": 11,
    "__init__": 12,
    "__main__": 13,
}
"""Layer of each top-level module or folder; an import may only go to an equal or lower one."""

ALLOWED_LATE_IMPORTS = {("controllers/__init__.py", "nimc_toolbox.design")}
"""(file, imported module) pairs allowed inside a function: deprecated aliases only."""

MODULES = sorted(PACKAGE.rglob("*.py"))


def component(module: str) -> str:
    """'nimc_toolbox.fuzzy.fbf' -> 'fuzzy'; 'nimc_toolbox' -> '__init__'."""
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
        private = [n for n in names if n.startswith("_") and not n.startswith("__")]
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
