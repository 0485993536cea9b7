r"""Colours, materials and timeouts of the viewers, and their error type."""

from __future__ import annotations

import contextlib
import warnings
from collections.abc import Iterator, Sequence

import numpy as np



@contextlib.contextmanager
def meshcat_deprecations_silenced() -> Iterator[None]:
    """Import MeshCat inside this: meshcat 0.3 imports zmq.eventloop.ioloop, deprecated since
    pyzmq 17, and the warning is MeshCat's business, not a vlink user's (every viz module's
    MeshCat imports go through it: whichever comes first is the one that warns)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=DeprecationWarning, module="meshcat")
        warnings.filterwarnings("ignore", message=".*zmq.eventloop.ioloop.*", category=DeprecationWarning)
        yield


with meshcat_deprecations_silenced():
    import meshcat.geometry as mg

from vlink.exceptions import VlinkError

LOOPBACK = "127.0.0.1"

VISIBLE_COLOR = (0.1, 0.75, 0.2)  # RGB in [0, 1]: line of sight while the target is seen
BLOCKED_COLOR = (0.9, 0.1, 0.1)  # RGB in [0, 1]: line of sight while it is not
TARGET_COLOR = (1.0, 0.8, 0.0)
FRUSTUM_COLOR = (0.35, 0.35, 0.45)
SEGMENT_COLOR = (1.0, 0.5, 0.0)
OBSTACLE_COLORS = (  # cycled over the obstacles that carry no ``color`` of their own
    (0.55, 0.4, 0.3),
    (0.35, 0.45, 0.6),
    (0.5, 0.55, 0.35),
    (0.6, 0.4, 0.55),
)
OBSTACLE_OPACITY = 0.85


DEFAULT_FPS = 25.0  # [1/s] frames per second of the recorded animation
SERVER_START_TIMEOUT = 20.0  # [s] to wait for a server's URLs
SERVER_STOP_TIMEOUT = 3.0  # [s] from SIGTERM to SIGKILL
REQUEST_TIMEOUT = 10.0  # [s] for one command to the server
PARENT_POLL_PERIOD = 0.5  # [s] how often a server checks that vlink still runs

# three.js draws cylinders along their local y axis; obstacles' axis is local z.
Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
# Time [frames] between the last key of one line-of-sight color and the first of the next.
COLOR_SWITCH_TIME = 1e-3


class ViewerError(VlinkError, RuntimeError):
    """The MeshCat server could not be started, reached or stopped.

    Attributes:
        detail: What went wrong, with the server's own output when there is some.
    """

    def __init__(self, detail: str) -> None:
        self.detail = detail
        super().__init__(detail)


# -- colors -----------------------------------------------------------------------
def hex_color(rgb: Sequence[float]) -> int:
    r, g, b = (int(round(255 * min(max(float(c), 0.0), 1.0))) for c in rgb[:3])
    return (r << 16) + (g << 8) + b


def phong_material(rgb: Sequence[float], opacity: float = 1.0) -> mg.MeshPhongMaterial:
    if opacity < 1.0:
        return mg.MeshPhongMaterial(color=hex_color(rgb), transparent=True, opacity=float(opacity))
    return mg.MeshPhongMaterial(color=hex_color(rgb))


def los_color(visible: bool) -> tuple[float, float, float]:
    """Color (RGB in [0, 1]) of a line of sight: :data:`VISIBLE_COLOR` or :data:`BLOCKED_COLOR`."""
    return VISIBLE_COLOR if bool(visible) else BLOCKED_COLOR


