r"""A run's log recorded as a looping MeshCat animation in one self-contained ``animation.html``."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from vlink.model.virtual_link import Chain
from vlink.viz.scene import Scene
from vlink.viz.style import DEFAULT_FPS


def write_animation(
    path: str | os.PathLike[str],
    chain: Chain,
    world: Any,
    log: Mapping[str, Any],
    fps: float = DEFAULT_FPS,
    *,
    frustum: bool = True,
    appear_times: Sequence[float | None] | None = None,
) -> Path:
    """Write a run as ``animation.html``: one self-contained, looping MeshCat page.

    The page holds three.js and MeshCat's viewer inline and needs no server and no
    network: open it from ``file://``. The animation's controls (play, pause, time)
    are in the page's "Animations" folder.

    Args:
        path: The file to write, or a folder to write ``animation.html`` in.
        chain: The robot with its virtual links.
        world: The obstacles (a world with ``obstacles``, a sequence, or ``None``).
        log: The run's log (LOG CONTRACT: ``t``, ``q``, ``visible``, ``target``).
        fps: Frames per second of the animation in [1/s] (simulated time); lower it
            to shrink the file.
        frustum: Whether to draw the cameras' fields of view.
        appear_times: Per obstacle, the time [s] it appears at (``None``: from the start).

    Returns:
        The path of the written file (written atomically: a reader never sees half a page).
    """
    from vlink.outputs import write_text

    path = Path(path)
    if path.is_dir():
        path = path / "animation.html"
    scene = Scene(chain, world, frustum=frustum, appear_times=appear_times)
    scene.record(log, fps=fps)
    return write_text(path, scene.static_html())


