"""Runs that meet a hostile world keep their data (issue 16): the log is streamed in
chunks (memory stays flat, a killed run leaves complete chunks), run folders are
claimed atomically, and read-only or full disks give one line saying what was kept."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import vlink
from vlink.outputs import LOG_CHUNKS, RUN_MARKER, LogWriter, claim_free_folder, prepare_run_folder, read_log
from vlink.scenario import bundled_scenario
from vlink.scenario.build import build

SRC = str(Path(vlink.__file__).resolve().parents[1])


def cli(*args: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": SRC, "MPLBACKEND": "Agg"}
    return subprocess.run([sys.executable, "-m", "vlink.cli", *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)


def _rss_bytes() -> int:
    with open("/proc/self/statm") as handle:
        return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


# -- streaming ----------------------------------------------------------------------------------


def test_a_streamed_log_equals_the_in_memory_log(tmp_path):
    scenario = bundled_scenario("planar-tracking").with_overrides({}, duration=0.5, method="priority")
    plain = build(scenario).simulation.run()
    simulation = build(scenario).simulation
    writer = LogWriter(tmp_path, simulation.log_extras())
    simulation.log.sink, simulation.log.chunk_steps = writer.write, 12
    simulation.run()
    simulation.log.flush()
    assert len(list((tmp_path / LOG_CHUNKS).glob("0*.npz"))) == 5  # 50 steps: 4 x 12 + 2
    log = read_log(writer.finish())
    assert not (tmp_path / LOG_CHUNKS).exists()
    assert set(log) == set(plain)
    for key in plain:
        if key != "step_time":
            assert np.array_equal(log[key], plain[key]), key


@pytest.mark.skipif(not Path("/proc/self/statm").exists(), reason="RSS is read from /proc/self/statm (Linux)")
def test_memory_of_a_long_run_stays_flat_with_the_log_streamed(tmp_path):
    """RSS after 10x the steps stays within a bound: the log in memory never exceeds a chunk.
    Kept in memory, the 9000 steps between the two samples would add about 30 MB."""
    scenario = bundled_scenario("planar-tracking").with_overrides({}, duration=100.0, method="priority")
    simulation = build(scenario).simulation
    writer = LogWriter(tmp_path, simulation.log_extras())
    simulation.log.sink, simulation.log.chunk_steps = writer.write, 250
    rss: dict[int, int] = {}

    def sample(k: int, record: dict) -> None:
        if k in (999, 9999):
            rss[k] = _rss_bytes()
        if k == 9999:
            raise KeyboardInterrupt  # stop the run here (the loop keeps the log so far)

    simulation.run(on_step=sample)
    assert simulation.interrupted and simulation.log.flushed + len(simulation.log) == 10_000
    assert len(simulation.log) <= 250
    growth = rss[9999] - rss[999]
    assert growth < 8 * 2**20, f"RSS grew {growth / 2**20:.1f} MB over 9000 streamed steps"


def test_a_run_killed_with_sigkill_leaves_the_complete_chunks(tmp_path):
    out = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": SRC, "MPLBACKEND": "Agg"}
    process = subprocess.Popen([sys.executable, "-m", "vlink.cli", "run", "planar-tracking", "--method", "priority",
                                "--duration", "100", "--no-plots", "--out", str(out)], cwd=tmp_path, env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        chunks = out / LOG_CHUNKS
        for _ in range(600):
            if len(list(chunks.glob("0*.npz"))) >= 2:
                break
            if process.poll() is not None:
                break
            threading.Event().wait(0.1)
        process.kill()
    finally:
        process.wait(timeout=30)
    assert process.returncode == -9
    log = read_log(out)  # no log.npz: the complete chunks
    steps = log["t"].shape[0]
    assert steps >= 2000 and steps % 1000 == 0
    assert np.allclose(np.diff(log["t"]), 0.01)
    assert log["q"].shape == (steps, 5) and float(log["dt"]) == 0.01
    # Nothing torn under a final name: every file that is not hidden reads whole.
    for path in out.rglob("*.npz"):
        if not path.name.startswith("."):
            read_log(path)
    assert not (out / "log.npz").exists()


# -- run folders ----------------------------------------------------------------------------------


def test_two_runs_claiming_the_same_folder_get_different_ones(tmp_path):
    base = tmp_path / "runs" / "same"
    claimed: list[Path] = []
    barrier = threading.Barrier(8)

    def claim() -> None:
        barrier.wait()
        claimed.append(claim_free_folder(base))

    threads = [threading.Thread(target=claim) for _ in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(set(claimed)) == 8
    assert all((folder / RUN_MARKER).is_file() for folder in claimed)


def test_an_explicit_folder_is_claimed_once(tmp_path):
    prepare_run_folder(tmp_path / "x")
    with pytest.raises(vlink.OutputExists):
        prepare_run_folder(tmp_path / "x")
    empty = tmp_path / "empty"
    empty.mkdir()
    prepare_run_folder(empty)
    with pytest.raises(vlink.OutputExists):  # claimed by the first: the marker is there
        prepare_run_folder(empty)


def test_two_concurrent_cli_runs_without_out_use_two_folders(tmp_path):
    env = {**os.environ, "PYTHONPATH": SRC, "MPLBACKEND": "Agg"}
    command = [sys.executable, "-m", "vlink.cli", "run", "planar-tracking", "--method", "priority",
               "--duration", "0.2", "--no-plots", "--no-animation"]
    processes = [subprocess.Popen(command, cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                  text=True) for _ in range(2)]
    for process in processes:
        assert process.wait(timeout=120) == 0, process.stderr.read() if process.stderr else ""
    folders = sorted(path.name for path in (tmp_path / "runs").iterdir())
    assert folders == ["planar-tracking", "planar-tracking-1"]
    for name in folders:
        assert read_log(tmp_path / "runs" / name)["t"].shape == (20,)


def test_output_folder_of_a_scenario_file_stays_in_the_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "out").symlink_to("/tmp")
    scenario = bundled_scenario("planar-tracking")
    for folder in ("/tmp/x", "/proc/self/x", "/dev/full", "../x", "out/x", "a" * 300):
        with pytest.raises(vlink.ScenarioError, match="output.folder"):
            scenario.with_overrides({"output.folder": folder})


# -- full and read-only disks ------------------------------------------------------------------


@pytest.fixture
def tmpfs(tmp_path):
    """Mount a small tmpfs at ``tmp_path / "disk"`` (options given later); skip where mount is not allowed."""
    mounted: list[Path] = []

    def mount(options: str) -> Path:
        point = tmp_path / f"disk{len(mounted)}"
        point.mkdir()
        if os.geteuid() != 0:
            pytest.skip("mounting a tmpfs needs root")
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(point)], capture_output=True,
                              text=True)
        if done.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here ({done.stderr.strip() or done.returncode}): "
                        "the container lacks CAP_SYS_ADMIN")
        mounted.append(point)
        return point

    yield mount
    for point in mounted:
        subprocess.run(["umount", "-l", str(point)], capture_output=True)


def test_a_read_only_folder_is_refused_before_the_run(tmpfs, tmp_path):
    disk = tmpfs("size=1m,ro")
    done = cli("run", "planar-tracking", "--duration", "0.2", "--out", str(disk / "run"), cwd=tmp_path)
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "Read-only file system" in lines[0] and str(disk / "run") in lines[0]


def test_a_full_disk_keeps_the_log_written_and_says_so(tmpfs, tmp_path):
    disk = tmpfs("size=1500k")
    done = cli("run", "planar-tracking", "--method", "priority", "--duration", "100", "--no-plots",
               "--out", str(disk / "run"), cwd=tmp_path)
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "No space left on device" in lines[0] and "kept: the log of the first" in lines[0]
    steps = int(lines[0].split("kept: the log of the first ")[1].split()[0])
    log = read_log(disk / "run")
    assert steps > 0 and log["t"].shape == (steps,)


def test_a_full_disk_before_the_run_writes_nothing(tmpfs, tmp_path):
    disk = tmpfs("size=4k")
    try:
        with open(disk / "filler", "wb") as handle:
            handle.write(b"x" * 8192)
    except OSError:
        pass
    done = cli("run", "planar-tracking", "--duration", "0.2", "--out", str(disk / "run"), cwd=tmp_path)
    assert done.returncode == 2
    assert "Traceback" not in done.stderr and "No space left on device" in done.stderr
    assert not (disk / "run" / RUN_MARKER).exists()
