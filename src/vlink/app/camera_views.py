r"""What a rendered camera saw during a run: frames kept as the run goes, a contact sheet
of two runs at the same instants, and an animated GIF of the camera view.

A :class:`FrameRecorder` is an ``on_step`` callback of :meth:`vlink.Simulation.run`: it
copies the first link's last RGB image from the simulation's sensor (a
:class:`vlink.mujoco.RenderedCamera` keeps them in ``last_images``) at the instants
asked for and at the GIF's frame rate, so nothing is rendered twice. Pillow (a
dependency of matplotlib) writes the GIF; matplotlib draws the contact sheet.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from vlink.exceptions import InvalidInput
from vlink.outputs import atomic_open

GIF_FPS = 10.0  # [1/s] frames per second of camera.gif (of simulated time)
SHEET_TIMES = (2.0, 5.0, 7.0, 9.0, 12.0)  # [s] the demo's instants: before, behind and past the pillar


class FrameRecorder:
    """Keeps the camera images of a run: at ``times`` [s] and every ``1 / fps`` [s].

    Args:
        sensor: The simulation's sensor; it must keep ``last_images`` (a list of
            ``(rgb, depth)`` per link), as :class:`vlink.mujoco.RenderedCamera` does.
        dt: Control period [s].
        times: Instants [s] to keep for a contact sheet.
        fps: Frames per second [1/s] of simulated time kept for the GIF (0: none).
    """

    def __init__(self, sensor: Any, dt: float, times: Sequence[float] = SHEET_TIMES, fps: float = GIF_FPS) -> None:
        if not hasattr(sensor, "last_images"):
            raise InvalidInput("sensor", type(sensor).__name__, "a sensor that keeps its images (last_images)")
        self.sensor = sensor
        self.dt = float(dt)
        self._at = {int(round(float(time) / self.dt)): float(time) for time in times}
        self._every = max(1, int(round(1.0 / (fps * self.dt)))) if fps > 0 else 0
        self.snapshots: dict[float, np.ndarray] = {}
        self.frames: list[np.ndarray] = []

    def __call__(self, k: int, record: Mapping[str, Any]) -> None:
        images = self.sensor.last_images
        if not images:
            return
        rgb = images[0][0]
        if k in self._at:
            self.snapshots[self._at[k]] = rgb.copy()
        if self._every and k % self._every == 0:
            self.frames.append(rgb.copy())


def write_gif(path: str | Path, frames: Sequence[np.ndarray], fps: float = GIF_FPS, scale: int = 2) -> Path:
    """An animated GIF of RGB frames (each ``scale`` times larger), written atomically."""
    from PIL import Image

    if not frames:
        raise InvalidInput("frames", 0, "at least one image")
    images = [Image.fromarray(np.asarray(frame, dtype=np.uint8)).resize(
        (frame.shape[1] * scale, frame.shape[0] * scale), Image.Resampling.NEAREST) for frame in frames]
    path = Path(path)
    with atomic_open(path, "wb") as handle:
        images[0].save(handle, format="GIF", save_all=True, append_images=images[1:],
                       duration=int(round(1000.0 / fps)), loop=0)
    return path


def write_contact_sheet(path: str | Path, rows: Sequence[tuple[str, Mapping[float, np.ndarray]]],
                        title: str = "") -> Path:
    """One row of camera images per run, one column per instant (the instants both rows have)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    times = sorted(set.intersection(*(set(snapshots) for _, snapshots in rows))) if rows else []
    if not times:
        raise InvalidInput("rows", [label for label, _ in rows], "runs with images at common instants")
    figure = Figure(figsize=(2.2 * len(times) + 0.6, 1.9 * len(rows) + 0.6), dpi=110)
    FigureCanvasAgg(figure)
    axes = figure.subplots(len(rows), len(times), squeeze=False)
    for r, (label, snapshots) in enumerate(rows):
        for c, time in enumerate(times):
            ax = axes[r][c]
            ax.imshow(snapshots[time], interpolation="nearest")
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(f"t = {time:g} s", fontsize=9)
            if c == 0:
                ax.set_ylabel(label, fontsize=9)
    if title:
        figure.suptitle(title, fontsize=10)
    figure.tight_layout()
    path = Path(path)
    with atomic_open(path, "wb") as handle:
        figure.savefig(handle, format="png")
    return path
