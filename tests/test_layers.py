"""The package's shape: layers imported one way only, no private reach-ins, small modules.

vlink's subpackages are layers (docs/design.md, "Architecture"): a module may import
its own layer and the layers below it, never one above, so the solver core runs
without a robot and the core without the application. The check walks the ``ast`` of
every module, so it also sees imports inside functions; imports under
``if TYPE_CHECKING:`` are for annotations only (never run) and are not counted.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import vlink

PACKAGE = Path(vlink.__file__).resolve().parent
# Lowest first. A module's layer is its subpackage, or its own name for top-level modules.
LAYERS = (
    ("exceptions", "validation", "vocabulary", "timing", "outputs", "version", "compiled"),
    ("solvers",),
    ("model",),
    ("geometry",),
    ("tasks",),
    ("control",),
    ("sim",),
    ("mujoco", "interop"),
    ("scenario",),
    ("viz",),
    ("app",),
    ("bench",),
    ("cli", "__init__"),
)
RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}
MAX_MODULE_LINES = 600


def modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def layer_of(path: Path) -> str:
    parts = path.relative_to(PACKAGE).with_suffix("").parts
    return parts[0]


def runtime_imports(tree: ast.AST) -> list[ast.Import | ast.ImportFrom]:
    """Every import statement except those under ``if TYPE_CHECKING:``."""
    skipped: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            skipped.update(id(child) for child in ast.walk(node))
    return [node for node in ast.walk(tree)
            if isinstance(node, (ast.Import, ast.ImportFrom)) and id(node) not in skipped]


def imported_vlink_modules(path: Path) -> list[tuple[int, str, list[str]]]:
    """(line, imported module under vlink, names imported from it) for each import of vlink."""
    tree = ast.parse(path.read_text())
    package = ".".join(("vlink",) + path.relative_to(PACKAGE).with_suffix("").parts[:-1])
    found = []
    for node in runtime_imports(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name, []) for alias in node.names if alias.name.split(".")[0] == "vlink"]
            continue
        module = node.module or ""
        if node.level:
            base = package.split(".")
            base = base[: len(base) - (node.level - 1)]
            module = ".".join(base + ([module] if module else []))
        if module.split(".")[0] == "vlink":
            found.append((node.lineno, module, [alias.name for alias in node.names]))
    return found


def test_every_module_has_a_layer():
    unknown = sorted({layer_of(path) for path in modules()} - set(RANK))
    assert not unknown, f"modules outside the layer table {unknown}: add them to LAYERS (and docs/design.md)"


@pytest.mark.parametrize("path", modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_go_down_the_layers_only(path):
    own = RANK[layer_of(path)]
    for line, module, names in imported_vlink_modules(path):
        parts = module.split(".")
        if len(parts) == 1:  # "from vlink import x": x is a layer (or a top-level name: the top layer)
            targets = [name if name in RANK else "__init__" for name in names]
        else:
            targets = [parts[1]]
        for target in targets:
            assert RANK[target] <= own, (
                f"{path.relative_to(PACKAGE)}:{line} imports {module} ({target}, a higher layer than {layer_of(path)})"
            )


@pytest.mark.parametrize("path", modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_imports_a_private_name_of_another(path):
    for line, module, names in imported_vlink_modules(path):
        private_module = [part for part in module.split(".")[1:] if part.startswith("_") and part != "__init__"]
        assert not private_module, f"{path.relative_to(PACKAGE)}:{line} imports private module {module}"
        private = [name for name in names if name.startswith("_") and not name.endswith("__")]  # __version__ is public
        assert not private, f"{path.relative_to(PACKAGE)}:{line} imports {private} from {module}"


@pytest.mark.parametrize("path", modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_private_attribute_of_another_module(path):
    """``module._name`` of an imported vlink module (attribute reach-ins) is refused too."""
    tree = ast.parse(path.read_text())
    aliases = set()
    for node in runtime_imports(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("vlink"):
            aliases.update(alias.asname or alias.name for alias in node.names)
        if isinstance(node, ast.Import):
            aliases.update((alias.asname or alias.name).split(".")[0] for alias in node.names
                           if alias.name.startswith("vlink"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases:
            assert not (node.attr.startswith("_") and not node.attr.startswith("__")), (
                f"{path.relative_to(PACKAGE)}:{node.lineno} reaches into {node.value.id}.{node.attr}"
            )


@pytest.mark.parametrize("path", modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_is_a_warehouse(path):
    lines = len(path.read_text().splitlines())
    assert lines <= MAX_MODULE_LINES, f"{path.relative_to(PACKAGE)} has {lines} lines (at most {MAX_MODULE_LINES})"


@pytest.mark.parametrize("path", sorted((PACKAGE / "solvers").glob("*.py")), ids=lambda p: p.name)
def test_the_solver_core_needs_no_robot(path):
    """The solver core imports neither Pinocchio nor Coal: levels in, a solution out."""
    roots = set()
    for node in runtime_imports(ast.parse(path.read_text())):
        names = [alias.name for alias in node.names] if isinstance(node, ast.Import) else [node.module or ""]
        roots.update(name.split(".")[0] for name in names)
    assert not roots & {"pinocchio", "coal", "meshcat", "matplotlib", "mujoco"}, (path.name, roots)
