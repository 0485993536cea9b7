"""Meta-tests: the README's commands are the ones CI runs, and they work."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def quick_start_commands() -> list[str]:
    section = README.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    return [block.strip() for block in re.findall(r"```bash\n(.*?)```", section, re.S)]


def test_quick_start_is_two_commands():
    commands = quick_start_commands()
    assert len(commands) == 2, commands
    install_and_demo, install_and_test = commands
    assert install_and_demo == "pip install . && vlink demo"
    assert install_and_test.startswith("pip install -e \".[test]\" && ")


def test_ci_runs_the_readme_test_command_verbatim():
    lines = (ROOT / ".ci" / "run").read_text().splitlines()
    assert quick_start_commands()[1] in lines


def test_the_test_command_runs_pytest_on_this_suite():
    command = quick_start_commands()[1].split("&&", 1)[1].split()
    assert command[:3] == ["python", "-m", "pytest"]
    result = subprocess.run(
        [sys.executable, "-m", "pytest", "--collect-only", "-q", "tests/test_meta.py"],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "test_quick_start_is_two_commands" in result.stdout


def test_vlink_entry_point_is_installed():
    assert shutil.which("vlink") or (Path(sys.executable).parent / "vlink").exists()


def test_the_main_job_runs_as_documented(tmp_path):
    """The README's first command after its install: `vlink demo`, in full, in a fresh folder."""
    command = quick_start_commands()[0].split("&&", 1)[1].split()
    assert command == ["vlink", "demo"]
    executable = shutil.which("vlink") or str(Path(sys.executable).parent / "vlink")
    result = subprocess.run([executable, *command[1:]], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "vlink-demo" / "fig2.png").exists()
    assert (tmp_path / "vlink-demo" / "samm-visibility" / "animation.html").exists()
    # ... and Fig. 2 through MuJoCo: both cameras' images at the same instants, each camera's view
    assert (tmp_path / "vlink-demo" / "fig2_camera.png").stat().st_size > 0
    for name in ("samm-tracking-mujoco", "samm-visibility-mujoco"):
        assert (tmp_path / "vlink-demo" / name / "camera.gif").stat().st_size > 0
    assert "image_visible_fraction" in result.stdout
