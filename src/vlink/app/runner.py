r"""Run a scenario and write what it produced: ``metrics.json``, ``log.npz``, plots,
``animation.html``, in a run folder that never overwrites an earlier run's.

Writes are atomic (a temporary file in the same folder, then a rename), so an
interrupted run never leaves half a file; on Ctrl-C the steps done so far are
written as a valid log and the run says where it is. The log is streamed to the
run folder in chunks as the run goes (:class:`vlink.outputs.LogWriter`): memory stays
flat on long runs, a killed run leaves the complete chunks, and a full disk stops
the run with an :class:`~vlink.OutputError` that says what was kept.
"""

from __future__ import annotations

import json
import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vlink.scenario.build import Built, build
from vlink.app.camera_views import FrameRecorder, write_gif
from vlink.app.metrics import compute_metrics
from vlink.exceptions import OutputError
from vlink.outputs import (
    LogWriter,
    claim_free_folder,
    confined_folder,
    prepare_run_folder,
    read_log,
    write_json,
    write_text,
)
from vlink.scenario.config import Scenario


@dataclass
class RunResult:
    """What :func:`run_scenario` produced.

    Attributes:
        folder: The run folder.
        metrics: The metrics (docs/design.md section 6), as written to ``metrics.json``.
        log: The log arrays, as written to ``log.npz``.
        files: Every file written, by name.
        built: The objects the run used (robot, chain, world, stack, controller).
        interrupted: True when the run was stopped early (Ctrl-C).
        frames: With a rendered camera (``[simulator] engine = "mujoco"``), the camera
            images kept during the run (:class:`vlink.app.camera_views.FrameRecorder`);
            ``None`` otherwise.
    """

    folder: Path
    metrics: dict[str, Any]
    log: dict[str, np.ndarray]
    files: dict[str, Path]
    built: Built
    interrupted: bool = False
    frames: FrameRecorder | None = None


def free_folder(path: str | Path) -> Path:
    """``path`` if it does not exist or is empty, else the first free ``path-1``, ``path-2``, ...

    Only a guess: another run may take it before this one does. To get a folder no
    other run shares, claim it with :func:`vlink.outputs.claim_free_folder`.
    """
    folder = Path(path)
    if not folder.exists() or (folder.is_dir() and not any(folder.iterdir())):
        return folder
    index = 1
    while True:
        candidate = folder.with_name(f"{folder.name}-{index}")
        if not candidate.exists():
            return candidate
        index += 1


def range_goal_of(scenario: Scenario) -> float | None:
    """The tracking task's goal range [m], if the scenario has one."""
    for task in scenario.tasks:
        if task.type == "tracking":
            return float(task.params["range_goal"])
        if task.type == "relative_pose":
            return float(task.params["range"])
    return None


def run_scenario(
    scenario: Scenario,
    method: str | None = None,
    out: str | Path | None = None,
    force: bool = False,
    plots: bool | None = None,
    animation: bool | None = None,
    progress: bool = False,
    on_step: Any = None,
    built: Built | None = None,
) -> RunResult:
    """Run a scenario and write its outputs.

    Args:
        scenario: A validated scenario (:func:`vlink.load_scenario`).
        method: ``"paper"``, ``"priority"`` or ``"hqp"`` (default the scenario's).
        out: The run folder. If given and not empty, it is an error unless ``force``;
            if not given, the scenario's ``output.folder``, or the first free
            ``<folder>-1``, ``<folder>-2``, ... so no earlier run is overwritten.
        force: Write into ``out`` even if it holds an earlier run (files of the same
            names are replaced; nothing else is deleted).
        plots: Write the PNG plots (default the scenario's ``output.plots``).
        animation: Write ``animation.html`` (default the scenario's ``output.animation``).
        progress: Show a progress bar.
        on_step: Called after each step with ``(k, record)`` (e.g. a live viewer).
        built: Objects already built for this scenario and method (else built here).

    Returns:
        A :class:`RunResult`.

    Raises:
        vlink.OutputExists: ``out`` holds an earlier run and ``force`` is not set.
        vlink.OutputError: the folder is read-only or the disk is full (before the run:
            nothing ran; during it: the message says which steps' log was kept).
        vlink.InvalidInput: ``output.folder`` leads out of the working directory.
    """
    if built is None:
        built = build(scenario, method)
    scenario = built.scenario
    if out is None:
        # Checked again here: a symlink made since the scenario was loaded must not lead out.
        confined_folder(scenario.output.folder)
        folder = claim_free_folder(scenario.output.folder)
    else:
        folder = prepare_run_folder(out, force=force)
    simulation = built.simulation
    frames = None
    if hasattr(simulation.sensor, "last_images"):  # a rendered camera: keep what it saw
        frames = FrameRecorder(simulation.sensor, scenario.dt)
        on_step = _both(frames, on_step)
    writer = LogWriter(folder, simulation.log_extras())
    simulation.log.sink = writer.write
    try:
        simulation.run(progress=progress, on_step=on_step)
        with _signals_deferred():  # Ctrl-C now would lose the run: it waits until the log is whole
            simulation.log.flush()
            files: dict[str, Path] = {"log.npz": writer.finish()}
            log = read_log(files["log.npz"])
            metrics = compute_metrics(log, scenario.name, scenario.solver.method, range_goal=range_goal_of(scenario))
            # What the lines of sight left out (the camera's own body and robot.line_of_sight_exclude),
            # so a run that sees through a link says which and why.
            metrics["line_of_sight_excluded"] = dict(built.line_of_sight_excluded)
            if simulation.interrupted:
                metrics["interrupted"] = True
            files["metrics.json"] = _written(write_json, folder / "metrics.json", metrics, writer)
            files["scenario.toml"] = _written(write_text, folder / "scenario.toml", _dump(scenario), writer)
    finally:
        simulation.log.sink = None
    if simulation.interrupted:
        return RunResult(folder, metrics, log, files, built, interrupted=True, frames=frames)
    try:
        if frames is not None and frames.frames:
            files["camera.gif"] = write_gif(folder / "camera.gif", frames.frames)
        if plots if plots is not None else scenario.output.plots:
            from vlink.app.plots import plot_run

            for path in plot_run(log, scenario, folder):
                files[Path(path).name] = Path(path)
        if animation if animation is not None else scenario.output.animation:
            from vlink.viz.animation import write_animation

            files["animation.html"] = Path(write_animation(folder / "animation.html", built.chain, built.world, log,
                                                           appear_times=scenario.appear_times()))
    except OSError as error:
        if isinstance(error, OutputError):
            raise
        raise OutputError(error.filename or str(folder), error.strerror or str(error),
                          f"log.npz, metrics.json and scenario.toml in {str(folder)!r}") from None
    return RunResult(folder, metrics, log, files, built, frames=frames)


def _both(first: Callable[[int, Any], None], second: Callable[[int, Any], None] | None) -> Callable[[int, Any], None]:
    """One ``on_step`` callback calling ``first`` then ``second`` (if any)."""
    if second is None:
        return first

    def call(k: int, record: Any) -> None:
        first(k, record)
        second(k, record)

    return call


def _written(write: Any, path: Path, data: Any, writer: LogWriter) -> Path:
    """``write(path, data)``; a full disk says what was kept."""
    try:
        return Path(write(path, data))
    except OSError as error:
        raise OutputError(str(path), error.strerror or str(error), f"the log in {str(writer.folder / 'log.npz')!r}") from None


@contextmanager
def _signals_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM while the block runs; they are delivered after it."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    held = {signal.SIGINT, signal.SIGTERM}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _dump(scenario: Scenario) -> str:
    """The scenario as run, every default filled in (so a run folder says what ran)."""
    from vlink.scenario.dump import dumps_scenario

    return dumps_scenario(scenario)


def metrics_json(metrics: dict[str, Any]) -> str:
    """The metrics as pretty JSON text (what ``--json`` prints)."""
    return json.dumps(metrics, indent=2, sort_keys=False)

