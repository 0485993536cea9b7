"""``import vlink`` loads only what a control loop needs.

SciPy (through qpsolvers or numba), numba, matplotlib and MeshCat cost tenths of a second
each at start-up and most imports never use them: plots and viewers are for the application
layer, and numba (which imports SciPy) starts where a compiled kernel first runs, in a
solver's or a distance engine's construction or first step, never at ``import vlink``. Each check runs in a fresh interpreter
(the test session itself has imported everything). No test here asserts a time.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

LAZY = ("scipy", "qpsolvers", "matplotlib", "meshcat", "numba")


def _loaded_after(code: str) -> list[str]:
    probe = code + f"\nimport sys, json\nprint(json.dumps(sorted({{m.split('.')[0] for m in sys.modules}} & {set(LAZY)!r})))"
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads(result.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("module", ["scipy", "qpsolvers", "meshcat"])
def test_import_vlink_does_not_import(module: str) -> None:
    assert module not in _loaded_after("import vlink")


def test_import_vlink_does_not_import_matplotlib() -> None:
    assert "matplotlib" not in _loaded_after("import vlink")


def test_import_vlink_does_not_import_numba() -> None:
    # The compiled kernels' modules import numba (vlink.compiled); the code that first runs
    # one imports them, so a program that never steps never pays for it.
    assert "numba" not in _loaded_after("import vlink")


def test_an_hqp_step_on_proxsuite_needs_no_qpsolvers() -> None:
    # SciPy is not checked: the distance engine's closed forms are compiled kernels, and numba
    # imports SciPy when it starts (see the test below); qpsolvers stays out of an hqp step.
    code = (
        "import vlink\n"
        "from vlink.scenario import bundled_scenario\n"
        "from vlink.scenario.build import build\n"
        "build(bundled_scenario('planar-visibility').with_overrides(duration=0.03), 'hqp').simulation.run()\n"
    )
    loaded = _loaded_after(code)
    assert "qpsolvers" not in loaded and not {"matplotlib", "meshcat"} & set(loaded)


def test_a_paper_step_loads_numba_for_its_kernels_and_no_optional_library() -> None:
    # numba is loaded where a kernel runs (the law's first step), not before. SciPy is not
    # checked here: numba's CPU target imports scipy.linalg.cython_blas when it starts
    # (numba/np/arraymath.py, _check_blas), whether or not a kernel uses np.linalg.
    loaded = _loaded_after(
        "from vlink.scenario import bundled_scenario\n"
        "from vlink.scenario.build import build\n"
        "build(bundled_scenario('planar-visibility').with_overrides(duration=0.03), 'paper').simulation.run()\n"
    )
    assert "numba" in loaded and not {"qpsolvers", "matplotlib", "meshcat"} & set(loaded)


def test_the_registry_still_lists_the_installed_backends() -> None:
    qpsolvers = pytest.importorskip("qpsolvers")
    from vlink.solvers.backends import available_backends, make_backend

    names = available_backends()
    assert "proxsuite" in names and set(qpsolvers.available_solvers) <= set(names)
    for name in names:
        assert make_backend(name).name == name
    # Asking for the registry is what imports qpsolvers, in a fresh interpreter too.
    assert "qpsolvers" in _loaded_after("import vlink.solvers.backends as b\nb.available_backends()")


def test_cli_help_does_not_import_the_optional_libraries() -> None:
    code = "from vlink.cli import main\ntry:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
    loaded = _loaded_after(code)
    assert not {"scipy", "qpsolvers", "meshcat", "numba"} & set(loaded)
