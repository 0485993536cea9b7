"""The `vlink` command from a subprocess, in a temporary folder (issue 6, item 5)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

RUN_FILES = {"metrics.json", "log.npz", "scenario.toml", "range_angles.png", "clearance.png", "joints.png", "topdown.png"}


def vlink(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    executable = shutil.which("vlink") or str(Path(sys.executable).parent / "vlink")
    return subprocess.run([executable, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize("command", [[], ["demo"], ["run"], ["scenarios"]])
def test_help(tmp_path, command):
    result = vlink(*command, "--help", cwd=tmp_path)
    assert result.returncode == 0 and "usage: vlink" in result.stdout


def test_scenarios_lists_the_bundled_ones(tmp_path):
    result = vlink("scenarios", cwd=tmp_path)
    assert result.returncode == 0
    names = [line.split()[0] for line in result.stdout.splitlines()]
    assert names == ["planar-tracking", "planar-visibility", "samm-tracking", "samm-visibility"]


def test_run_writes_its_files_and_never_overwrites(tmp_path):
    result = vlink("run", "planar-visibility", "--method", "priority", "--duration", "1", "--json", "--out", "r1",
                   cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    folder = tmp_path / "r1"
    assert RUN_FILES <= {p.name for p in folder.iterdir()}
    metrics = json.loads(result.stdout)
    assert metrics == json.loads((folder / "metrics.json").read_text())
    assert metrics["method"] == "priority" and metrics["steps"] == 100
    before = (folder / "metrics.json").read_bytes()
    again = vlink("run", "planar-visibility", "--duration", "1", "--out", "r1", cwd=tmp_path)
    assert again.returncode == 2 and "exists" in again.stderr and "--force" in again.stderr
    assert (folder / "metrics.json").read_bytes() == before  # nothing was touched
    forced = vlink("run", "planar-visibility", "--duration", "1", "--out", "r1", "--force", "--no-plots",
                   cwd=tmp_path)
    assert forced.returncode == 0
    assert json.loads((folder / "metrics.json").read_text())["method"] == "hqp"


def test_run_default_folder_takes_the_next_free_name(tmp_path):
    for _ in range(2):
        assert vlink("run", "planar-tracking", "--duration", "0.5", "--no-plots", "--no-animation",
                     cwd=tmp_path).returncode == 0
    assert (tmp_path / "runs" / "planar-tracking" / "log.npz").exists()
    assert (tmp_path / "runs" / "planar-tracking-1" / "log.npz").exists()


def test_run_bad_file_is_one_clear_line(tmp_path):
    (tmp_path / "bad.toml").write_text('name = "x"\ndt = -1\n[robot]\nmodel = "planar3"\n')
    result = vlink("run", "bad.toml", cwd=tmp_path)
    assert result.returncode == 2
    assert "bad.toml" in result.stderr and "'dt'" in result.stderr and "-1" in result.stderr
    assert "Traceback" not in result.stderr


def test_demo_writes_both_runs_fig2_and_animations(tmp_path):
    result = vlink("demo", "--duration", "1", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    root = tmp_path / "vlink-demo"
    assert (root / "fig2.png").stat().st_size > 10_000
    for name in ("samm-tracking", "samm-visibility"):
        files = {p.name for p in (root / name).iterdir()}
        assert RUN_FILES | {"animation.html"} <= files
    assert "samm-tracking (hqp)" in result.stdout and "visible_fraction" in result.stdout


def test_run_with_live_viewer_prints_a_loopback_url_and_leaves_no_server(tmp_path):
    executable = shutil.which("vlink") or str(Path(sys.executable).parent / "vlink")
    process = subprocess.Popen(
        [executable, "run", "planar-visibility", "--duration", "0.5", "--viz", "--no-plots", "--no-animation",
         "--out", "live"],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    out, err = process.communicate(timeout=300)
    assert process.returncode == 0, err
    assert "http://127.0.0.1:" in out + err
    assert (tmp_path / "live" / "log.npz").exists()
    # The viewer's server is started with `--parent <vlink's pid>`: none of ours may be left
    # (other sessions' viewers on the same machine are not ours to count).
    mark = f"--parent\0{process.pid}\0".encode()
    servers = []
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            if b"vlink.viz" in cmdline.read_bytes() and mark in cmdline.read_bytes() + b"\0":
                servers.append(cmdline.parent.name)
        except OSError:  # the process ended while we looked
            pass
    assert not servers
