r"""MeshCat views of vlink runs: a live viewer and a self-contained HTML animation.

This is the only subpackage of vlink that imports MeshCat, so the core never needs it.

A :class:`Scene` shows, in a MeshCat tree:

- the robot's visual model, through :class:`pinocchio.visualize.MeshcatVisualizer`
  (``/meshcat/robot/visuals/<geometry name>``);
- every obstacle of the world with its shape, pose and a color
  (``/meshcat/obstacles/<name>``);
- each virtual link's target, a small sphere (``/meshcat/targets/<link name>``);
- each virtual link as a thin cylinder from the camera to the target, green while
  the camera sees the target and red when it does not (``/meshcat/lines_of_sight/<link name>``);
- each camera's frustum, its field of view cut at the far end of the depth range
  (``/meshcat/frustums/<link name>``), and on demand the nearest-point segments of
  close pairs (``/meshcat/segments``).

Two ways to look at a run:

- :func:`write_animation` records a run's log (the LOG CONTRACT: ``t``, ``q``,
  ``visible`` and, if present, ``target``) as a looping :class:`meshcat.animation.Animation`
  and writes ``animation.html``: one file with three.js and MeshCat's viewer inline,
  playable from ``file://`` with no server. Recording needs no server either: the
  scene is kept by an in-process window (:class:`RecordingWindow`) that stores what
  MeshCat's server would store and writes the same page.
- :class:`LiveViewer` starts a MeshCat server that listens on 127.0.0.1 only (or
  connects to one given its ZeroMQ URL), prints the URL to open, and moves the scene
  at each :meth:`LiveViewer.update`. The server process it starts is stopped when the
  viewer is closed, when Python exits, on SIGINT and SIGTERM, and, should vlink be
  killed outright, by the server itself when its parent process is gone.

MeshCat's own ``meshcat.servers.zmqserver`` binds its web server to every interface.
:class:`LiveViewer` runs the same server (``python -m vlink.viz.serve serve``) with its HTTP
and websocket port bound to the requested host, 127.0.0.1 by default; its ZeroMQ
port is bound to that host too.
"""

from __future__ import annotations

from .animation import write_animation
from .live import LiveViewer
from .recording import RecordingWindow
from .scene import Scene
from .style import BLOCKED_COLOR, LOOPBACK, VISIBLE_COLOR, ViewerError, los_color

__all__ = [
    "BLOCKED_COLOR",
    "LiveViewer",
    "LOOPBACK",
    "los_color",
    "RecordingWindow",
    "Scene",
    "ViewerError",
    "VISIBLE_COLOR",
    "write_animation",
]
