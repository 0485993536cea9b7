r"""Run a scenario and write what it produced: ``metrics.json``, ``log.npz``, plots,
``animation.html``, in a run folder that never overwrites an earlier run's.

Writes are atomic (a temporary file in the same folder, then a rename), so an
interrupted run never leaves half a file; on Ctrl-C the steps done so far are
written as a valid log and the run says where it is.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vlink.scenario.build import Built, build
from vlink.app.metrics import compute_metrics
from vlink.app.camera_views import FrameRecorder, write_gif
from vlink.outputs import prepare_run_folder, write_json, write_npz, write_text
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
    """``path`` if it does not exist or is empty, else the first free ``path-1``, ``path-2``, ..."""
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
    """
    if built is None:
        built = build(scenario, method)
    scenario = built.scenario
    if out is None:
        folder = prepare_run_folder(free_folder(scenario.output.folder), force=False)
    else:
        folder = prepare_run_folder(out, force=force)
    simulation = built.simulation
    frames = None
    if hasattr(simulation.sensor, "last_images"):  # a rendered camera: keep what it saw
        frames = FrameRecorder(simulation.sensor, scenario.dt)
        on_step = _both(frames, on_step)
    log = simulation.run(progress=progress, on_step=on_step)
    files: dict[str, Path] = {}
    files["log.npz"] = write_npz(folder / "log.npz", log)
    metrics = compute_metrics(log, scenario.name, scenario.solver.method, range_goal=range_goal_of(scenario))
    if simulation.interrupted:
        metrics["interrupted"] = True
    files["metrics.json"] = write_json(folder / "metrics.json", metrics)
    files["scenario.toml"] = write_text(folder / "scenario.toml", _dump(scenario))
    if frames is not None and frames.frames:
        files["camera.gif"] = write_gif(folder / "camera.gif", frames.frames)
    if simulation.interrupted:
        return RunResult(folder, metrics, log, files, built, interrupted=True, frames=frames)
    if plots if plots is not None else scenario.output.plots:
        from vlink.app.plots import plot_run

        for path in plot_run(log, scenario, folder):
            files[Path(path).name] = Path(path)
    if animation if animation is not None else scenario.output.animation:
        from vlink.viz.animation import write_animation

        files["animation.html"] = Path(
            write_animation(folder / "animation.html", built.chain, built.world, log, appear_times=scenario.appear_times())
        )
    return RunResult(folder, metrics, log, files, built, frames=frames)


def _both(first: Callable[[int, Any], None], second: Callable[[int, Any], None] | None) -> Callable[[int, Any], None]:
    """One ``on_step`` callback calling ``first`` then ``second`` (if any)."""
    if second is None:
        return first

    def call(k: int, record: Any) -> None:
        first(k, record)
        second(k, record)

    return call


def _dump(scenario: Scenario) -> str:
    """The scenario as run, every default filled in (so a run folder says what ran)."""
    from vlink.scenario.dump import dumps_scenario

    return dumps_scenario(scenario)


def metrics_json(metrics: dict[str, Any]) -> str:
    """The metrics as pretty JSON text (what ``--json`` prints)."""
    return json.dumps(metrics, indent=2, sort_keys=False)

