"""Signals (issue 16): Ctrl-C at start-up ends quietly; SIGINT and SIGTERM mid-run, with
and without the live viewer, leave a valid log of the steps done and exit 130; nothing
under a final name is ever half-written."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import vlink
from vlink.outputs import LOG_CHUNKS, read_log

SRC = str(Path(vlink.__file__).resolve().parents[1])
ENV = {**os.environ, "PYTHONPATH": SRC, "MPLBACKEND": "Agg"}


def _start(out: Path, *extra: str) -> subprocess.Popen:
    command = [sys.executable, "-m", "vlink.cli", "run", "planar-tracking", "--method", "priority",
               "--duration", "100", "--no-plots", "--no-animation", "--out", str(out), *extra]
    return subprocess.Popen(command, cwd=out.parent, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def _wait_for(path: Path, process: subprocess.Popen, limit: float = 90.0) -> None:
    start = time.monotonic()
    while not path.exists():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() - start < limit, f"{path} never appeared"
        time.sleep(0.05)


def _wait_for_library(process: subprocess.Popen, name: str, limit: float = 60.0) -> bool:
    """Wait until the child has mapped a shared library whose path holds ``name``."""
    maps = Path(f"/proc/{process.pid}/maps")
    start = time.monotonic()
    while time.monotonic() - start < limit and process.poll() is None:
        try:
            if name in maps.read_text():
                return True
        except OSError:
            return False
        time.sleep(0.005)
    return False


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="start-up is followed in /proc/PID/maps (Linux)")
@pytest.mark.parametrize("library", ["_multiarray_umath", "pinocchio", "proxsuite"])
def test_sigint_during_start_up_imports_ends_quietly(tmp_path, library):
    """Ctrl-C while vlink imports NumPy, Pinocchio, ProxSuite (the interpreter's own
    start-up, before any vlink code runs, is Python's: not tested here)."""
    out = tmp_path / "run"
    process = _start(out)
    reached = _wait_for_library(process, library)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert reached, f"the run never loaded {library}: {stderr}"
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    assert process.returncode == 130, (process.returncode, stderr)
    assert stderr.strip().splitlines()[-1].startswith("vlink:")
    if (out / "log.npz").exists():
        read_log(out)  # a valid log of the steps done, or nothing


@pytest.mark.parametrize("viz", [False, True], ids=["plain", "viz"])
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_mid_run_leaves_a_valid_log(tmp_path, signum, viz):
    out = tmp_path / "run"
    process = _start(out, *(["--viz"] if viz else []))
    _wait_for(out / LOG_CHUNKS / "extras.npz", process)
    time.sleep(0.5)  # some steps
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr
    log = read_log(out / "log.npz")
    steps = log["t"].shape[0]
    assert steps > 0 and log["q"].shape == (steps, 5)
    assert np.allclose(log["t"], 0.01 * np.arange(steps))
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["interrupted"] is True and metrics["steps"] == steps
    assert f"interrupted after {steps} steps" in stderr
    assert not (out / LOG_CHUNKS).exists()
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]
