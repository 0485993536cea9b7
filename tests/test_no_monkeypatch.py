"""The benchmark and maintenance scripts use vlink only through its public API.

A script that replaces a vlink function (``module.f = wrapper``) or reads a private
name measures something vlink's users never run, and breaks silently when the name
is renamed. The hooks they need are public (``vlink.timing.PhaseTimer``,
``DistanceQuery(record_pairs=...)``, ``ProxSuiteBackend(compute_timings=...)``,
``Solution.backend_time``, ``Controller.last_command``). This walks the ``ast`` of
every file in ``benchmarks/`` and ``scripts/`` and refuses:

- an assignment to (or ``del`` of) an attribute of a vlink module or class, i.e. of
  a name the file imported from vlink (``narrow_phase._f = g``, ``Controller.step = g``);
- any ``setattr`` / ``delattr`` call (its target cannot be checked statically) and
  ``unittest.mock``;
- an import of a private vlink name or module (``from vlink.x import _y``,
  ``import vlink._x``), and reading a private attribute (``x._y``) of anything but
  the script's own ``self`` / ``cls`` (an object built by vlink is the usual ``x``).

Setting a documented attribute of an object (``controller.timer = PhaseTimer()``)
is allowed: that is the public way to configure it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FILES = sorted([*(ROOT / "benchmarks").glob("*.py"), *(ROOT / "scripts").glob("*.py")])
# Public methods of named tuples that start with an underscore.
NAMEDTUPLE_API = {"_replace", "_asdict", "_fields", "_make", "_field_defaults"}


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _root(node: ast.expr) -> str | None:
    """The name an attribute chain ``a.b.c`` starts from (``None`` if not a plain chain)."""
    while isinstance(node, ast.Attribute):
        node = node.value
    return node.id if isinstance(node, ast.Name) else None


def _vlink_names(tree: ast.AST) -> set[str]:
    """Names bound in the file to vlink modules or objects imported from vlink."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "vlink":
                    names.add(alias.asname or alias.name.split(".")[0])
        elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "vlink" and not node.level:
            names.update(alias.asname or alias.name for alias in node.names)
    return names


def violations(source: str) -> list[str]:
    """What in ``source`` reaches into vlink (one line per finding, with its line number)."""
    tree = ast.parse(source)
    vlink_names = _vlink_names(tree)
    functions = {node.name for node in ast.walk(tree) if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))}
    found = []
    for node in ast.walk(tree):
        line = getattr(node, "lineno", 0)
        if isinstance(node, (ast.Assign, ast.AugAssign, ast.AnnAssign, ast.Delete)):
            targets = node.targets if isinstance(node, (ast.Assign, ast.Delete)) else [node.target]
            for target in targets:
                for part in ast.walk(target):
                    if isinstance(part, ast.Attribute) and _root(part) in vlink_names:
                        found.append(f"{line}: assigns {ast.unparse(part)}, an attribute of vlink")
            # A function put in an object's attribute (``controller.step = timed``) replaces
            # what vlink would run there, on an object vlink built (the script's own
            # ``self`` aside): the same reach-in, through an instance.
            value = getattr(node, "value", None)
            replaces = isinstance(value, ast.Lambda) or (isinstance(value, ast.Name) and value.id in functions)
            for target in targets if replaces else []:
                if isinstance(target, ast.Attribute) and _root(target) not in ("self", "cls"):
                    found.append(f"{line}: puts a function in {ast.unparse(target)} (replaces a method)")
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("setattr", "delattr"):
            found.append(f"{line}: {node.func.id}(...) (replaces an attribute that cannot be checked)")
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "vlink" and any(_private(part) for part in parts):
                    found.append(f"{line}: imports {alias.name}, a private vlink module")
                if alias.name.startswith("unittest.mock"):
                    found.append(f"{line}: imports unittest.mock")
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if module.startswith("unittest.mock") or (module == "unittest" and any(a.name == "mock" for a in node.names)):
                found.append(f"{line}: imports unittest.mock")
            if module.split(".")[0] == "vlink" and not node.level:
                if any(_private(part) for part in module.split(".")):
                    found.append(f"{line}: imports from {module}, a private vlink module")
                found += [f"{line}: imports {alias.name} from {module}, a private vlink name"
                          for alias in node.names if _private(alias.name)]
        elif isinstance(node, ast.Attribute) and _private(node.attr) and node.attr not in NAMEDTUPLE_API:
            owner = node.value
            if not (isinstance(owner, ast.Name) and owner.id in ("self", "cls")):
                found.append(f"{line}: reads {ast.unparse(node)}, a private attribute")
    return sorted(set(found))


@pytest.mark.parametrize("path", FILES, ids=[str(path.relative_to(ROOT)) for path in FILES])
def test_scripts_use_only_public_vlink(path: Path) -> None:
    found = violations(path.read_text())
    assert not found, f"{path.relative_to(ROOT)} reaches into vlink:\n" + "\n".join(found)


@pytest.mark.parametrize(
    "source",
    [
        "import vlink.geometry.narrow_phase as n\nn._coal_distance = lambda *a: 0",
        "from vlink.solvers import backends as b\nb.ProxSuiteBackend._solve = None",
        "from vlink.solvers.backends import ProxSuiteBackend\nProxSuiteBackend.solve = None",
        "import vlink\nvlink.control.controller.paper_law_unchecked = None",
        "import vlink\ndel vlink.Controller.step",
        "setattr(owner, 'measure', timed)",
        "from vlink.solvers.backends import _proxsuite",
        "import vlink._private",
        "x = controller._qp",
        "from unittest import mock",
        "def timed(*a):\n    pass\nbuilt.controller.step = timed",
        "simulation.sensor.measure = lambda *a: None",
    ],
)
def test_the_check_sees_each_kind_of_reach_in(source: str) -> None:
    assert violations(source)


def test_the_check_allows_public_configuration() -> None:
    source = (
        "import vlink\nfrom vlink.timing import PhaseTimer\n"
        "controller = vlink.Controller\nbuilt.controller.timer = PhaseTimer()\n"
        "query.record_pairs = True\nself._rows = []\nrow = row._replace(a=1)\n"
    )
    assert violations(source) == []
