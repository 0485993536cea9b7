"""Docs that cannot rot: docs/api.md against the code, the README's Python, the notebooks.

- every public name (``vlink.__all__``, ``vlink.tasks.__all__``) has a heading in
  docs/api.md, and every heading names an object that exists;
- every heading that gives a signature gives exactly the code's (parameter names,
  kinds and defaults, by ``inspect.signature``), and the main constructors and
  functions must give one;
- every ```python block of the README runs (in a temporary folder);
- the notebooks are stored without outputs and execute from top to bottom (nbclient,
  a python3 kernel), writing their files into a temporary folder.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import math
import re
from pathlib import Path

import pytest

import vlink
import vlink.tasks

ROOT = Path(__file__).resolve().parents[1]
API = ROOT / "docs" / "api.md"
README = ROOT / "README.md"
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))

# A heading of docs/api.md: "### `vlink.name`" or "### `vlink.name(signature)`".
HEADING = re.compile(r"^#{2,4} `(vlink(?:\.\w+)+)(\((.*)\))?`\s*$", re.M)

# Longest a notebook may take to execute [s] (they take seconds; this only stops a hang).
NOTEBOOK_TIMEOUT = 600


def headings() -> dict[str, str | None]:
    """Dotted name -> the signature text in its heading (None when it gives none)."""
    found: dict[str, str | None] = {}
    for name, parentheses, signature in HEADING.findall(API.read_text(encoding="utf-8")):
        assert name not in found, f"docs/api.md documents {name} twice"
        found[name] = signature if parentheses else None
    return found


def resolve(dotted: str):
    """The object a dotted name of the docs names: attributes first, then submodules."""
    parts = dotted.split(".")
    obj = importlib.import_module(parts[0])
    for index, part in enumerate(parts[1:], start=1):
        if hasattr(obj, part):
            obj = getattr(obj, part)
        else:
            obj = importlib.import_module(".".join(parts[: index + 1]))
    return obj


def public_names() -> list[str]:
    names = [f"vlink.{name}" for name in vlink.__all__]
    names += [f"vlink.tasks.{name}" for name in vlink.tasks.__all__ if name not in vlink.__all__]
    return names


def is_constructed_by_users(obj) -> bool:
    """Functions and classes a user calls: not exceptions, not result records."""
    if inspect.isfunction(obj):
        return True
    if not inspect.isclass(obj) or issubclass(obj, BaseException):
        return False
    if dataclasses.is_dataclass(obj) and not _is_obstacle_or_level(obj):
        return False  # results (Command, Solution, Measurement, ...): documented by their fields
    return not getattr(obj, "_is_protocol", False)


def _is_obstacle_or_level(cls) -> bool:
    return issubclass(cls, (vlink.Sphere.__mro__[1], vlink.Level))


def documented_parameters(signature: str) -> list[tuple[str, str, object]]:
    """(name, kind, default) of each parameter a heading gives."""
    function = ast.parse(f"def _({signature}): pass").body[0]
    arguments = function.args
    rows: list[tuple[str, str, object]] = []
    positional = arguments.posonlyargs + arguments.args
    defaults = [inspect.Parameter.empty] * (len(positional) - len(arguments.defaults)) + [
        _value(node) for node in arguments.defaults
    ]
    for argument, default in zip(positional, defaults):
        rows.append((argument.arg, "POSITIONAL_OR_KEYWORD", default))
    if arguments.vararg:
        rows.append((arguments.vararg.arg, "VAR_POSITIONAL", inspect.Parameter.empty))
    for argument, default in zip(arguments.kwonlyargs, arguments.kw_defaults):
        rows.append((argument.arg, "KEYWORD_ONLY", inspect.Parameter.empty if default is None else _value(default)))
    if arguments.kwarg:
        rows.append((arguments.kwarg.arg, "VAR_KEYWORD", inspect.Parameter.empty))
    return rows


def _value(node: ast.expr) -> object:
    return eval(compile(ast.Expression(node), "<docs/api.md>", "eval"), {"inf": math.inf})  # noqa: S307 - our own docs


def code_parameters(obj) -> list[tuple[str, str, object]]:
    rows = []
    for parameter in inspect.signature(obj).parameters.values():
        if parameter.name.startswith("_"):
            continue  # private dataclass fields
        default = parameter.default
        if dataclasses.is_dataclass(obj) and isinstance(default, dataclasses._HAS_DEFAULT_FACTORY_CLASS):
            default = inspect.Parameter.empty
        rows.append((parameter.name, parameter.kind.name, default))
    return rows


# -- docs/api.md --------------------------------------------------------------------------


def test_every_public_name_is_documented():
    documented = headings()
    missing = [name for name in public_names() if name not in documented]
    assert not missing, f"not documented in docs/api.md: {missing}"


def test_every_documented_name_exists():
    for name in headings():
        try:
            resolve(name)
        except (ImportError, AttributeError) as error:
            pytest.fail(f"docs/api.md documents {name}, which does not exist ({error})")


# Classes users get from a function rather than build: documented by their attributes.
BUILT_FOR_YOU = {"vlink.Chain": "vlink.attach_virtual_link"}


def test_main_constructors_and_functions_give_their_signature():
    documented = headings()
    missing = []
    for name in public_names():
        obj = resolve(name)
        if name in BUILT_FOR_YOU:
            assert BUILT_FOR_YOU[name] in documented
            continue
        if is_constructed_by_users(obj) and documented.get(name) is None:
            missing.append(name)
    assert not missing, f"docs/api.md gives no signature for {missing}"


@pytest.mark.parametrize("name", [name for name, signature in headings().items() if signature is not None])
def test_documented_signature_matches_the_code(name):
    signature = headings()[name]
    obj = resolve(name)
    documented = documented_parameters(signature)
    actual = code_parameters(obj)
    assert [row[:2] for row in documented] == [row[:2] for row in actual], (
        f"{name}: docs/api.md gives ({signature}), the code has {inspect.signature(obj)}"
    )
    for (parameter, _, doc_default), (_, _, code_default) in zip(documented, actual):
        assert doc_default == code_default or (doc_default is code_default), (
            f"{name}: docs/api.md says {parameter}={doc_default!r}, the code's default is {code_default!r}"
        )


def test_signature_parser_sees_wrong_defaults():
    """The check above would catch a drifted default (a self-test of the parser)."""
    documented = documented_parameters("chain, range_goal, gain=2.0, link=0, select=None, name='tracking'")
    actual = code_parameters(vlink.Tracking)
    assert [row[:2] for row in documented] == [row[:2] for row in actual]
    assert documented[2][2] != actual[2][2]


# -- README -------------------------------------------------------------------------------


def readme_python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), re.S)


def test_readme_has_python_examples():
    assert len(readme_python_blocks()) >= 2


@pytest.mark.parametrize("index", range(len(readme_python_blocks())))
def test_readme_python_block_runs(index, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code = readme_python_blocks()[index]
    exec(compile(code, f"README.md python block {index}", "exec"), {"__name__": "__readme__"})  # noqa: S102
    assert capsys.readouterr().out, "a README example prints what it shows"


def test_readme_links_the_docs_and_notebooks():
    text = README.read_text(encoding="utf-8")
    docs = ["docs/api.md", "docs/scenarios.md", "docs/mujoco.md", "docs/interop.md"]
    for target in [*docs, *(f"notebooks/{path.name}" for path in NOTEBOOKS)]:
        assert f"({target})" in text, f"the README does not link {target}"
        assert (ROOT / target).exists()


# -- notebooks ----------------------------------------------------------------------------


def test_there_are_the_four_notebooks():
    assert [path.name for path in NOTEBOOKS] == [
        "01_virtual_link.ipynb", "02_samm_visibility.ipynb", "03_pinv_vs_qp.ipynb", "04_interop.ipynb",
    ]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.stem)
def test_notebook_is_stored_without_outputs(path):
    nbformat = pytest.importorskip("nbformat")
    notebook = nbformat.read(path, as_version=4)
    nbformat.validate(notebook)
    for cell in notebook.cells:
        if cell.cell_type == "code":
            assert not cell.outputs and cell.execution_count is None, f"{path.name}: saved outputs (clear them)"
    assert path.stat().st_size < 50_000


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.stem)
def test_notebook_executes(path, tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    out = tmp_path / "out"
    before = written_into_the_repository()
    monkeypatch.setenv("VLINK_NOTEBOOK_OUT", str(out))  # the kernel inherits it
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    notebook = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(
        notebook, timeout=NOTEBOOK_TIMEOUT, kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},
    )
    client.execute()
    errors = [output for cell in notebook.cells for output in cell.get("outputs", []) if output.output_type == "error"]
    assert not errors
    texts = "".join(
        output.get("text", "") for cell in notebook.cells for output in cell.get("outputs", [])
        if output.output_type == "stream"
    )
    assert str(out) in texts and out.is_dir(), "the notebook says where it writes: VLINK_NOTEBOOK_OUT"
    images = [output for cell in notebook.cells for output in cell.get("outputs", [])
              if "image/png" in output.get("data", {})]
    assert images, f"{path.name} shows no plot"
    assert written_into_the_repository() == before, "the notebook wrote into the repository"


def written_into_the_repository() -> tuple[list[str], list[str]]:
    """What a notebook could leave in the repository: files next to the notebooks, run
    folders and outputs at the top (other files there may come and go with other work)."""
    outputs = ("runs", "vlink-demo*", "*.png", "*.html", "*.npz", "*.json")
    top = sorted(p.name for pattern in outputs for p in ROOT.glob(pattern))
    return top, sorted(p.name for p in (ROOT / "notebooks").iterdir())
