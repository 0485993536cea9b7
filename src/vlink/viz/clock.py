r"""The simulated time in a recorded animation: one text label per interval, shown during it.

MeshCat 0.3 has no text primitive and its animations move transforms and switch
properties, not textures; so the clock is a row of thin boxes carrying a label each
("t = 3 s", drawn by Pillow into a PNG texture), all in one place in front of the
opening view, and a boolean ``visible`` track shows each one during its interval
(three.js switches a boolean track at its keys, with no blending).
"""

from __future__ import annotations

import io
import math
from typing import Any

import numpy as np

from vlink.viz.style import meshcat_deprecations_silenced  # noqa: I001 - before MeshCat's import

with meshcat_deprecations_silenced():
    import meshcat.geometry as mg
    from meshcat.animation import Animation

CLOCK_PATH = "clock"
# At most this many labels (a label's PNG is ~2-3 kB): a longer run shows coarser steps.
MAX_LABELS = 120
LABEL_PIXELS = (256, 64)  # texture width, height [px]
LABEL_ASPECT = LABEL_PIXELS[0] / LABEL_PIXELS[1]
LABEL_COLOR = (30, 30, 30, 255)
FRONT_SIDE = 0  # three.js THREE.FrontSide (MeshCat's materials default to DoubleSide, 2)


def label_interval(duration: float) -> float:
    """Seconds between labels: 1 s, or the whole number of seconds that keeps them within :data:`MAX_LABELS`."""
    return float(max(1, math.ceil(max(duration, 0.0) / (MAX_LABELS - 1))))


def label_png(text: str) -> bytes:
    """``text`` drawn dark on a transparent PNG of :data:`LABEL_PIXELS`."""
    from PIL import Image, ImageDraw, ImageFont  # Pillow: a dependency; only the recording needs it

    width, height = LABEL_PIXELS
    image = Image.new("RGBA", (width, height), (255, 255, 255, 0))
    font = ImageFont.load_default(size=int(0.75 * height))
    draw = ImageDraw.Draw(image)
    left, top, right, bottom = draw.textbbox((0, 0), text, font=font)
    draw.text(((width - (right - left)) / 2 - left, (height - (bottom - top)) / 2 - top), text, font=font, fill=LABEL_COLOR)
    buffer = io.BytesIO()
    image.save(buffer, format="PNG", optimize=True)
    return buffer.getvalue()


def label_text(time: float) -> str:
    """A label's text: whole seconds (labels are at least 1 s apart)."""
    return f"t = {time:.0f} s"


def add_clock(viewer: Any, animation: Animation, fps: float, duration: float, pose: np.ndarray, width: float) -> list[str]:
    """Add the labels under ``/meshcat/clock`` and their ``visible`` tracks to ``animation``.

    Args:
        viewer: The scene's MeshCat visualizer.
        animation: The recording's animation (frames at ``fps`` per simulated second from the log's start).
        fps: Frames per second of simulated time.
        duration: Simulated time the animation spans [s].
        pose: 4 x 4 placement of the labels (their face is the local x-y plane, read along +x, up +y).
        width: Label width [m].

    Returns:
        The labels' paths, in time order.
    """
    interval = label_interval(duration)
    count = int(math.floor(duration / interval + 1e-9)) + 1
    height = width / LABEL_ASPECT
    paths = []
    for k in range(count):
        path = f"{CLOCK_PATH}/{k}"
        texture = mg.ImageTexture(mg.PngImage(label_png(label_text(k * interval))))
        # Front faces only: the box's back face, seen through the transparent front, would show the label mirrored.
        material = mg.MeshBasicMaterial(map=texture, transparent=True, side=FRONT_SIDE)
        viewer[path].set_object(mg.Box([width, height, 1e-4]), material)
        viewer[path].set_transform(pose)
        viewer[path].set_property("visible", k == 0)
        # Shown from its time to the next label's (a step track: each key holds until the next).
        keys = [(0.0, True)] if k == 0 else [(0.0, False), (k * interval * fps, True)]
        if k + 1 < count:
            keys.append(((k + 1) * interval * fps, False))
        for frame, shown in keys:
            with animation.at_frame(viewer, float(frame)) as frame_viewer:
                frame_viewer[path].set_property("visible", "boolean", shown)
        paths.append(path)
    return paths
