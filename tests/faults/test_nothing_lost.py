"""Nothing lost, nobody let in (issue 10, items 6 and 7).

Atomic writes (temporary file in the same folder, then a rename) and the refusal to
overwrite a run folder without --force are tested in tests/test_outputs.py and
tests/test_cli.py; here: a `vlink run` stopped by SIGINT leaves a valid log of the
steps done and says where it is, and nothing it wrote is overwritten afterwards. The
scenario loader executes nothing and reads no pickle; scenario paths stay inside the
scenario's folder or the package data unless absolute. Viewers listen on loopback
only: tests/test_viz.py::test_live_server_listens_on_loopback_only_and_is_gone_after_close.
"""

from __future__ import annotations

import ast
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import vlink
from vlink.outputs import RUN_MARKER, read_log
from vlink.scenario import PACKAGE_DIR, bundled_scenarios

SRC = Path(vlink.__file__).resolve().parent
START_TIMEOUT = 120.0  # [s] for the subprocess to import vlink, build and start running


def _vlink() -> str:
    return shutil.which("vlink") or str(Path(sys.executable).parent / "vlink")


def _interrupted_run(cwd: Path, out: str) -> tuple[subprocess.CompletedProcess, Path]:
    folder = cwd / out
    process = subprocess.Popen(
        [_vlink(), "run", "samm-tracking", "--method", "priority", "--duration", "600", "--out", out,
         "--no-plots", "--no-animation"],
        cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        deadline = time.monotonic() + START_TIMEOUT
        while not folder.exists():  # the run folder is made just before the loop starts
            assert process.poll() is None, process.communicate()
            assert time.monotonic() < deadline, "vlink run did not start"
            time.sleep(0.05)
        time.sleep(1.5)  # some steps
        process.send_signal(signal.SIGINT)
        stdout, stderr = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    return subprocess.CompletedProcess(process.args, process.returncode, stdout, stderr), folder


def test_sigint_leaves_a_valid_log_of_the_steps_done_and_says_where(tmp_path):
    result, folder = _interrupted_run(tmp_path, "run")
    assert result.returncode == 130, result.stderr
    match = re.search(r"interrupted after (\d+) steps; outputs in (\S+)", result.stderr)
    assert match, result.stderr
    steps = int(match.group(1))
    assert Path(tmp_path / match.group(2)).resolve() == folder.resolve()
    assert 0 < steps < 60000
    log = read_log(folder / "log.npz")
    assert log["t"].shape == (steps,) and log["command"].shape[0] == steps
    assert np.all(np.isfinite(log["command"]))
    metrics = json.loads((folder / "metrics.json").read_text())
    assert metrics["interrupted"] is True and metrics["steps"] == steps
    # Only finished files (and the run folder's marker): no temporary file is left behind.
    assert sorted(p.name for p in folder.iterdir()) == sorted([RUN_MARKER, "log.npz", "metrics.json", "scenario.toml"])
    assert not list(folder.glob("*.tmp"))
    # The interrupted run's outputs are not overwritten without --force...
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    again = subprocess.run([_vlink(), "run", "planar-tracking", "--duration", "0.2", "--out", "run",
                            "--no-plots", "--no-animation"], cwd=tmp_path, capture_output=True, text=True,
                           timeout=300)
    assert again.returncode == 2 and "--force" in again.stderr
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before


# -- nobody let in ----------------------------------------------------------------------

# Builtins that run code (called by name), and attribute calls that start processes.
FORBIDDEN_NAMES = {"eval", "exec", "compile", "__import__"}
FORBIDDEN_ATTRIBUTES = {"system", "popen", "spawn", "execv", "execvp"}
FORBIDDEN_MODULES = {"pickle", "marshal", "shelve", "dill", "cloudpickle", "subprocess"}
LOADER_MODULES = tuple(sorted(str(path.relative_to(SRC)) for path in (SRC / "scenario").glob("*.py"))) + (
    "outputs.py", "app/runner.py", "sim/faults.py", "app/metrics.py")


@pytest.mark.parametrize("module", LOADER_MODULES)
def test_the_loader_executes_nothing(module):
    tree = ast.parse((SRC / module).read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            if isinstance(node.func, ast.Name):
                assert node.func.id not in FORBIDDEN_NAMES, f"{module}:{node.lineno} calls {node.func.id}"
            else:
                name = getattr(node.func, "attr", "")
                assert name not in FORBIDDEN_ATTRIBUTES, f"{module}:{node.lineno} calls {name}"
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            names = [alias.name for alias in node.names] + ([node.module] if getattr(node, "module", None) else [])
            assert not {n.split(".")[0] for n in names} & FORBIDDEN_MODULES, f"{module}:{node.lineno}"


def test_every_np_load_refuses_pickles():
    calls = 0
    for path in SRC.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "load" and \
                    getattr(node.func.value, "id", "") in ("np", "numpy"):
                calls += 1
                keywords = {k.arg: k.value for k in node.keywords}
                value = keywords.get("allow_pickle")
                assert isinstance(value, ast.Constant) and value.value is False, f"{path}:{node.lineno}"
    assert calls >= 1


def test_a_pickled_log_is_refused(tmp_path):
    path = tmp_path / "log.npz"
    np.savez(path, t=np.arange(3.0), evil=np.array([{"a": 1}], dtype=object))
    with pytest.raises(vlink.InvalidInput, match="log"):
        read_log(path)


def test_code_in_a_scenario_is_text_never_run(tmp_path):
    marker = tmp_path / "pwned"
    code = f"__import__('os').system('touch {marker}')"
    text = bundled_scenarios()["planar-tracking"].read_text()
    scenario = vlink.loads_scenario(text.replace('description = "', f'description = "{code} '))
    assert code in scenario.description
    with pytest.raises(vlink.ScenarioError, match="name"):
        vlink.loads_scenario(text.replace('name = "planar-tracking"', f'name = "{code}"'))
    with pytest.raises(vlink.ScenarioError, match="robot.model"):
        vlink.loads_scenario(text.replace('model = "planar3"', f'model = "{code}"'))
    assert not marker.exists()


def _with_model(text: str, model: str) -> str:
    return text.replace('model = "planar3"', f"model = {json.dumps(model)}")


def test_scenario_paths_stay_inside_the_folder_or_the_package(tmp_path):
    text = bundled_scenarios()["planar-tracking"].read_text()
    urdf = PACKAGE_DIR / "urdf" / "planar3.urdf"
    inside = tmp_path / "scenarios"
    inside.mkdir()
    shutil.copy(urdf, inside / "arm.urdf")
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    shutil.copy(urdf, outside / "arm.urdf")

    def load(model: str):
        path = inside / "s.toml"
        path.write_text(_with_model(text, model))
        return vlink.load_scenario(path)

    assert load("arm.urdf").robot.model == str((inside / "arm.urdf").resolve())
    assert load("urdf/planar3.urdf").robot.model == str(urdf)  # the package's data
    assert load(str(outside / "arm.urdf")).robot.model == str((outside / "arm.urdf").resolve())  # absolute
    with pytest.raises(vlink.ScenarioError, match="inside the scenario's folder"):
        load("../elsewhere/arm.urdf")
    os.symlink(outside / "arm.urdf", inside / "link.urdf")  # a link that leads out is refused too
    with pytest.raises(vlink.ScenarioError, match="inside the scenario's folder"):
        load("link.urdf")


def test_the_loopback_viewer_test_exists():
    """The viewer's loopback-only contract is tested once, in tests/test_viz.py."""
    text = (Path(__file__).resolve().parents[1] / "test_viz.py").read_text()
    assert "def test_live_server_listens_on_loopback_only_and_is_gone_after_close" in text
    assert '== {"127.0.0.1"}' in text
