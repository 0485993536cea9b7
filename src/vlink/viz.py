r"""MeshCat views of vlink runs: a live viewer and a self-contained HTML animation.

This is the only module of vlink that imports MeshCat, so the core never needs it.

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
:class:`LiveViewer` runs the same server (``python -m vlink.viz serve``) with its HTTP
and websocket port bound to the requested host, 127.0.0.1 by default; its ZeroMQ
port is bound to that host too.
"""

from __future__ import annotations

import argparse
import atexit
import base64
import contextlib
import io
import math
import os
import selectors
import signal
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import coal
import numpy as np
import pinocchio as pin
import umsgpack
import zmq

with warnings.catch_warnings():
    # meshcat 0.3 imports zmq.eventloop.ioloop, deprecated since pyzmq 17.
    warnings.filterwarnings("ignore", category=DeprecationWarning, module="meshcat")
    warnings.filterwarnings("ignore", message=".*zmq.eventloop.ioloop.*", category=DeprecationWarning)
    import meshcat
    import meshcat.geometry as mg
    from meshcat.animation import Animation
    from meshcat.servers import zmqserver
    from meshcat.servers.tree import SceneTree, find_node, walk
    from meshcat.visualizer import ViewerWindow
    from pinocchio.visualize import MeshcatVisualizer

from .exceptions import InvalidInput, VlinkError
from .virtual_link import Chain, VirtualLink

__all__ = [
    "BLOCKED_COLOR",
    "LOOPBACK",
    "LiveViewer",
    "RecordingWindow",
    "Scene",
    "VISIBLE_COLOR",
    "ViewerError",
    "los_color",
    "write_animation",
]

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

OBSTACLE_KINDS = ("sphere", "box", "capsule", "cylinder", "mesh")

DEFAULT_FPS = 25.0  # [1/s] frames per second of the recorded animation
SERVER_START_TIMEOUT = 20.0  # [s] to wait for a server's URLs
SERVER_STOP_TIMEOUT = 3.0  # [s] from SIGTERM to SIGKILL
REQUEST_TIMEOUT = 10.0  # [s] for one command to the server
PARENT_POLL_PERIOD = 0.5  # [s] how often a server checks that vlink still runs

# three.js draws cylinders along their local y axis; obstacles' axis is local z.
_Y_TO_Z = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
# Time [frames] between the last key of one line-of-sight color and the first of the next.
_COLOR_SWITCH = 1e-3


class ViewerError(VlinkError, RuntimeError):
    """The MeshCat server could not be started, reached or stopped.

    Attributes:
        detail: What went wrong, with the server's own output when there is some.
    """

    def __init__(self, detail: str) -> None:
        self.detail = detail
        super().__init__(detail)


# -- colors -----------------------------------------------------------------------
def _hex(rgb: Sequence[float]) -> int:
    r, g, b = (int(round(255 * min(max(float(c), 0.0), 1.0))) for c in rgb[:3])
    return (r << 16) + (g << 8) + b


def _material(rgb: Sequence[float], opacity: float = 1.0) -> mg.MeshPhongMaterial:
    if opacity < 1.0:
        return mg.MeshPhongMaterial(color=_hex(rgb), transparent=True, opacity=float(opacity))
    return mg.MeshPhongMaterial(color=_hex(rgb))


def los_color(visible: bool) -> tuple[float, float, float]:
    """Color (RGB in [0, 1]) of a line of sight: :data:`VISIBLE_COLOR` or :data:`BLOCKED_COLOR`."""
    return VISIBLE_COLOR if bool(visible) else BLOCKED_COLOR


# -- an in-process MeshCat window ---------------------------------------------------
class RecordingWindow:
    """A MeshCat window that keeps the scene in memory, with no server.

    It stores what ``meshcat.servers.zmqserver`` stores for each command (objects,
    transforms, properties, the animation) and :meth:`get_scene` writes the page that
    the server's ``get_scene`` writes, so ``meshcat.Visualizer(window=RecordingWindow())
    .static_html()`` needs no process, no port and no network. Two differences from
    the server's page: commands are decoded synchronously in their tree order (the
    server's page starts one asynchronous ``fetch`` per command, whose completion order
    is not guaranteed, and an animation must find the objects it moves), and the
    animation comes last. Floats are packed in single precision (the viewer draws in
    single precision anyway), which halves the animation's size.
    """

    web_url: str | None = None

    def __init__(self) -> None:
        self.tree = SceneTree()
        self.animation: bytes | None = None

    def send(self, command: Any) -> None:
        """Store a MeshCat command (``SetObject``, ``SetTransform``, ``SetProperty``, ...)."""
        data = command.lower()
        packed = umsgpack.packb(data, force_float_precision="single")
        kind = data["type"]
        if kind == "set_animation":
            self.animation = packed
            return
        path = [part for part in data["path"].split("/") if part]
        if kind == "delete":
            if not path:
                self.tree = SceneTree()
                return
            parent = find_node(self.tree, path[:-1])
            parent.pop(path[-1], None)
            return
        node = find_node(self.tree, path)
        if kind == "set_object":
            node.object = packed
            node.properties = []
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            node.properties.append(packed)
        else:
            raise ViewerError(f"unknown MeshCat command {kind!r}")

    def commands(self) -> list[bytes]:
        """The packed commands that rebuild the scene, in the order the page runs them."""
        packed: list[bytes] = []
        for node in walk(self.tree):
            if node.object is not None:
                packed.append(node.object)
            packed.extend(node.properties)
            if node.transform is not None:
                packed.append(node.transform)
        if self.animation is not None:
            packed.append(self.animation)
        return packed

    def get_scene(self) -> str:
        """The scene as one self-contained HTML page (MeshCat's viewer inline)."""
        viewer_js = (Path(meshcat.__file__).resolve().parent / "viewer" / "dist" / "main.min.js").read_text()
        # "</script" inside the inline script would end it early.
        viewer_js = viewer_js.replace("</script", "<\\/script")
        commands = ",\n".join(f'"{base64.b64encode(packed).decode("ascii")}"' for packed in self.commands())
        return _PAGE.format(viewer_js=viewer_js, commands=commands)

    # The ViewerWindow interface that meshcat.Visualizer may call.
    def open(self) -> RecordingWindow:
        return self

    def wait(self) -> str:
        return "ok"

    def close(self) -> None:
        pass


_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>vlink: MeshCat animation</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script>
{viewer_js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function () {{
  var commands = [
{commands}
  ];
  for (var i = 0; i < commands.length; i++) {{
    var text = atob(commands[i]);
    var bytes = new Uint8Array(text.length);
    for (var j = 0; j < text.length; j++) bytes[j] = text.charCodeAt(j);
    viewer.handle_command_bytearray(bytes);
  }}
  window.vlink_commands_done = commands.length;
}})();
</script>
</body>
</html>
"""


# -- the scene ----------------------------------------------------------------------
def _obstacles(world: Any) -> list[Any]:
    if world is None:
        return []
    obstacles = getattr(world, "obstacles", world)
    return list(obstacles)


def _obstacle_pose(obstacle: Any, t: float) -> np.ndarray:
    if hasattr(obstacle, "pose_at"):
        pose = obstacle.pose_at(float(t))
        return np.asarray(pose.homogeneous if isinstance(pose, pin.SE3) else pose, dtype=float)
    pose = np.eye(4)
    pose[:3, :3] = np.asarray(getattr(obstacle, "rotation", np.eye(3)), dtype=float)
    pose[:3, 3] = np.asarray(obstacle.position, dtype=float)
    return pose


def _convex_hull(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    points = coal.StdVec_Vec3s()
    for vertex in vertices:
        points.append(np.asarray(vertex, dtype=float))
    hull = coal.ConvexBase.convexHull(points, True, "Qt")  # Qt: triangulated facets
    hull_vertices = np.asarray(hull.points(), dtype=float).reshape(-1, 3)
    faces = np.array([[hull.polygons(i)[k] for k in range(3)] for i in range(hull.num_polygons)], dtype=np.int64)
    return hull_vertices, faces


def _obstacle_parts(obstacle: Any) -> list[tuple[str, Any, np.ndarray]]:
    """Meshes of an obstacle, each ``(name, geometry, transform in the obstacle's frame)``."""
    kind = getattr(obstacle, "kind", None)
    if kind == "sphere":
        return [("shape", mg.Sphere(float(obstacle.radius)), np.eye(4))]
    if kind == "box":
        return [("shape", mg.Box([float(s) for s in np.asarray(obstacle.size, dtype=float)]), np.eye(4))]
    if kind == "cylinder":
        return [("shape", mg.Cylinder(float(obstacle.length), float(obstacle.radius)), _Y_TO_Z)]
    if kind == "capsule":
        radius, half = float(obstacle.radius), 0.5 * float(obstacle.length)
        ends = []
        for name, z in (("end_top", half), ("end_bottom", -half)):
            placement = np.eye(4)
            placement[2, 3] = z
            ends.append((name, mg.Sphere(radius), placement))
        return [("shape", mg.Cylinder(2.0 * half, radius), _Y_TO_Z), *ends]
    if kind == "mesh":
        # The obstacle is the convex hull of its vertices (its faces, if any, lie on the hull).
        vertices, faces = _convex_hull(np.asarray(obstacle.vertices, dtype=float))
        return [("shape", mg.TriangularMeshGeometry(vertices, faces), np.eye(4))]
    raise InvalidInput("obstacle.kind", kind, " | ".join(repr(k) for k in OBSTACLE_KINDS))


def _los_transform(camera: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Placement of a unit cylinder (local y) from ``camera`` to ``target``: (position, rotation, length)."""
    segment = target - camera
    length = float(np.linalg.norm(segment))
    if length < 1e-9:
        return camera.copy(), np.eye(3), 1e-9
    rotation = pin.Quaternion.FromTwoVectors(np.array([0.0, 1.0, 0.0]), segment / length).toRotationMatrix()
    return 0.5 * (camera + target), rotation, length


def _frustum_points(link: VirtualLink) -> np.ndarray:
    """Line segments (pairs of points, shape (3, 2n)) of a camera's field of view in its frame."""
    near, far = link.depth_range
    if link.kind == "planar":  # a fan in the camera's x-y plane, x along the optical axis
        half = math.radians(link.fov[0]) / 2.0
        rays = [np.array([math.cos(a), math.sin(a), 0.0]) for a in (-half, half)]
        segments = [(np.zeros(3), far * ray) for ray in rays]
        segments += [(near * rays[0], near * rays[1]), (far * rays[0], far * rays[1])]
    else:  # optical axis z, x right, y down
        tx, ty = math.tan(math.radians(link.fov[0]) / 2.0), math.tan(math.radians(link.fov[1]) / 2.0)
        corners = [np.array([sx * tx, sy * ty, 1.0]) for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
        segments = [(np.zeros(3), far * c) for c in corners]
        for depth in (near, far):
            segments += [(depth * corners[i], depth * corners[(i + 1) % 4]) for i in range(4)]
    return np.array([p for segment in segments for p in segment], dtype=float).T


def _transform(position: np.ndarray, rotation: np.ndarray, scale: Sequence[float] = (1.0, 1.0, 1.0)) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, :3] = rotation @ np.diag(scale)
    matrix[:3, 3] = position
    return matrix


class Scene:
    r"""The robot, the obstacles, the targets and the lines of sight in a MeshCat tree.

    Args:
        chain: The robot with its virtual links.
        world: A world with ``obstacles`` (or a sequence of obstacles), or ``None``.
            Each obstacle has ``kind`` (one of ``"sphere"``, ``"box"``, ``"capsule"``,
            ``"cylinder"``, ``"mesh"``), ``name``, its shape's fields (``radius``,
            ``length``: full length along the local z, ``size``: full extents,
            ``vertices``) and ``pose_at(t)`` (or ``position`` and ``rotation``).
        viewer: The MeshCat visualizer to draw in; by default one on a new
            :class:`RecordingWindow` (no server).
        frustum: Whether to draw each camera's field of view up to the far range.
        los_radius: Radius of the line-of-sight cylinders in [m].
        target_radius: Radius of the target spheres in [m].
        appear_times: Per obstacle (in the world's order), the time [s] it appears at
            (``appear_time`` of a scenario's obstacle), or ``None`` for one present from
            the start; an obstacle is hidden before it appears.

    Attributes:
        viewer: The ``meshcat.Visualizer``.
        robot_viz: The ``pinocchio.visualize.MeshcatVisualizer`` of the robot's visual model.
        visible: Per virtual link, whether its line of sight is drawn as visible (green).
    """

    def __init__(
        self,
        chain: Chain,
        world: Any = None,
        *,
        viewer: meshcat.Visualizer | None = None,
        frustum: bool = True,
        los_radius: float = 0.008,
        target_radius: float = 0.04,
        appear_times: Sequence[float | None] | None = None,
    ) -> None:
        if not isinstance(chain, Chain):
            raise InvalidInput("chain", type(chain).__name__, "a vlink.Chain (vlink.attach_virtual_link)")
        self.chain = chain
        self.obstacles = _obstacles(world)
        self.appear_times = _appear_times(appear_times, len(self.obstacles))
        self._obstacle_shown: dict[str, bool] = {}
        self.viewer = viewer if viewer is not None else meshcat.Visualizer(window=RecordingWindow())
        self.frustum = bool(frustum)
        self.robot_viz = MeshcatVisualizer(chain.model, None, chain.visual_model)
        self.robot_viz.initViewer(viewer=self.viewer)
        self.robot_viz.loadViewerModel(rootNodeName="robot")
        self.visible: list[bool] = [True] * len(chain.links)
        self._obstacle_poses: dict[str, np.ndarray] = {}
        self._obstacle_names = self._name_obstacles()
        for index, obstacle in enumerate(self.obstacles):
            self._load_obstacle(index, obstacle)
        for link in chain.links:
            self.viewer[self.target_path(link)].set_object(mg.Sphere(float(target_radius)), _material(TARGET_COLOR))
            self.viewer[self.los_path(link)].set_object(mg.Cylinder(1.0, float(los_radius)), _material(VISIBLE_COLOR))
            if self.frustum:
                lines = mg.LineSegments(mg.PointsGeometry(_frustum_points(link)), mg.LineBasicMaterial(color=_hex(FRUSTUM_COLOR)))
                self.viewer[self.frustum_path(link)].set_object(lines)

    # -- names in the tree ----------------------------------------------------------
    def robot_paths(self) -> list[str]:
        """Paths (under ``/meshcat``) of the robot's visuals, one per visual geometry."""
        return [f"robot/visuals/{geometry.name}" for geometry in self.chain.visual_model.geometryObjects]

    def obstacle_paths(self) -> list[str]:
        """Paths of the obstacles, in the world's order."""
        return [f"obstacles/{name}" for name in self._obstacle_names]

    @staticmethod
    def target_path(link: VirtualLink) -> str:
        return f"targets/{link.name}"

    @staticmethod
    def los_path(link: VirtualLink) -> str:
        return f"lines_of_sight/{link.name}"

    @staticmethod
    def frustum_path(link: VirtualLink) -> str:
        return f"frustums/{link.name}"

    def _name_obstacles(self) -> list[str]:
        names: list[str] = []
        for index, obstacle in enumerate(self.obstacles):
            name = str(getattr(obstacle, "name", "") or f"obstacle_{index}").replace("/", "_")
            names.append(name if name not in names else f"{name}_{index}")
        return names

    def _load_obstacle(self, index: int, obstacle: Any) -> None:
        color = getattr(obstacle, "color", None)
        if color is None:
            color = OBSTACLE_COLORS[index % len(OBSTACLE_COLORS)]
        node = self.viewer[self.obstacle_paths()[index]]
        for name, geometry, placement in _obstacle_parts(obstacle):
            node[name].set_object(geometry, _material(color, OBSTACLE_OPACITY))
            node[name].set_transform(placement)

    # -- drawing one instant --------------------------------------------------------
    def display(
        self, q: Any, visible: Any = None, t: float = 0.0, target: Any = None
    ) -> None:
        """Draw the scene at one instant.

        Args:
            q: Extended configuration (``chain.model.nq``).
            visible: Per virtual link (shape (L,)), whether the camera sees the target;
                ``None`` keeps the current colors.
            t: Time in [s], for moving obstacles.
            target: True target positions, shape (L, 3) [m]; by default the ends of
                the virtual links.
        """
        q = self.chain.check_q(q)
        self.robot_viz.display(q)
        self._display_obstacles(t)
        targets = self._targets(q, target)
        flags = self._flags(visible)
        for index, link in enumerate(self.chain.links):
            camera = self.chain.camera_pose(q, link.name)
            self.viewer[self.target_path(link)].set_transform(_transform(targets[index], np.eye(3)))
            position, rotation, length = _los_transform(camera.translation, targets[index])
            self.viewer[self.los_path(link)].set_transform(_transform(position, rotation, (1.0, length, 1.0)))
            if flags is not None and flags[index] != self.visible[index]:
                self.visible[index] = flags[index]
                self.viewer[self.los_path(link)].set_property("color", [*los_color(flags[index]), 1.0])
            if self.frustum:
                self.viewer[self.frustum_path(link)].set_transform(camera.homogeneous)

    def draw_segments(self, segments: Iterable[tuple[Any, Any]]) -> None:
        """Draw nearest-point segments (pairs of points in the world [m]); empty clears them."""
        points = [np.asarray(p, dtype=float) for segment in segments for p in segment]
        node = self.viewer["segments"]
        if not points:
            node.delete()
            return
        geometry = mg.PointsGeometry(np.array(points).T)
        node.set_object(mg.LineSegments(geometry, mg.LineBasicMaterial(color=_hex(SEGMENT_COLOR), linewidth=2)))

    def look_at(self, center: Any, offset: Any = (0.6, -3.6, 1.8)) -> None:
        """Point the viewer's camera at ``center`` [m] from ``center + offset`` [m] (world, z up).

        MeshCat 0.3's orbit controls always look at the page's origin, so the scene
        (with the grid and the axes) is shifted by ``-center`` instead; the
        coordinates of every object under ``/meshcat`` stay those of the world.
        """
        center = np.asarray(center, dtype=float)
        offset = np.asarray(offset, dtype=float)
        shift = np.eye(4)
        shift[:3, 3] = -center
        for path in ("/meshcat", "/Grid", "/Axes"):
            self.viewer[path].set_transform(shift)
        # MeshCat's camera lives in a y-up frame under /Cameras/default/rotated.
        self.viewer["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(offset[0]), float(offset[2]), float(-offset[1])]
        )

    def frame_view(self, q: Any, targets: Any = None) -> None:
        """Point the viewer's camera at the robot, the targets and the obstacles, from the side."""
        q = self.chain.check_q(q)
        points = [self.chain.camera_pose(q, link.name).translation for link in self.chain.links]
        pin.framesForwardKinematics(self.chain.model, self.robot_viz.data, q)
        points += [self.robot_viz.data.oMi[1].translation.copy()] if self.chain.model.njoints > 1 else []
        points += list(self._targets(q, targets))
        points += [_obstacle_pose(obstacle, 0.0)[:3, 3] for obstacle in self.obstacles]
        points = np.array(points)
        low, high = points.min(axis=0), points.max(axis=0)
        center = 0.5 * (low + high)
        extent = float(np.linalg.norm(high - low))
        distance = max(2.0, 1.0 * extent)
        direction = np.array([0.15, -1.0, 0.45])
        self.look_at(center, distance * direction / np.linalg.norm(direction))

    def _display_obstacles(self, t: float) -> None:
        for path, obstacle, appear in zip(self.obstacle_paths(), self.obstacles, self.appear_times):
            shown = appear is None or t >= appear
            if self._obstacle_shown.get(path, True) != shown:
                self._obstacle_shown[path] = shown
                self.viewer[path].set_property("visible", shown)
            pose = _obstacle_pose(obstacle, t)
            last = self._obstacle_poses.get(path)
            if last is None or not np.array_equal(last, pose):
                self._obstacle_poses[path] = pose
                self.viewer[path].set_transform(pose)

    def _targets(self, q: np.ndarray, target: Any) -> np.ndarray:
        if target is None:
            ends = []
            for link in self.chain.links:
                pin.framesForwardKinematics(self.chain.model, self.robot_viz.data, q)
                ends.append(self.robot_viz.data.oMf[link.target_frame_id].translation.copy())
            return np.array(ends)
        target = np.asarray(target, dtype=float)
        if target.ndim == 1:
            target = target[None, :]
        if target.shape[0] != len(self.chain.links) or target.shape[1] not in (2, 3):
            raise InvalidInput("target", target.shape, f"positions of shape ({len(self.chain.links)}, 3) [m]")
        if target.shape[1] == 2:  # planar chains report the target in the x-y plane
            z = [self.chain.camera_pose(q, link.name).translation[2] for link in self.chain.links]
            target = np.column_stack([target, z])
        return target

    def _flags(self, visible: Any) -> list[bool] | None:
        if visible is None:
            return None
        flags = np.atleast_1d(np.asarray(visible, dtype=bool))
        if flags.shape != (len(self.chain.links),):
            raise InvalidInput("visible", flags.shape, f"one flag per virtual link: shape ({len(self.chain.links)},)")
        return [bool(flag) for flag in flags]

    # -- recording a run ------------------------------------------------------------
    def record(self, log: Mapping[str, Any], fps: float = DEFAULT_FPS) -> Animation:
        """Record a run's log as a looping animation and send it to the viewer.

        Poses are sampled at ``fps`` frames per second of simulated time (the log is
        decimated), the line-of-sight colors switch at the log's exact instants.

        Args:
            log: The run's log (LOG CONTRACT): ``t`` (N,) [s], ``q`` (N, nq),
                ``visible`` (N, L); ``target`` (N, L, 3) [m] if present.
            fps: Frames per second of the animation in [1/s] (simulated time).

        Returns:
            The recorded animation.
        """
        t, q, visible, target = _check_log(self.chain, log)
        fps = float(fps)
        if not fps > 0.0:
            raise InvalidInput("fps", fps, "a positive number of frames per second [1/s]")
        elapsed = t - t[0]
        frame_times = np.arange(0.0, elapsed[-1] + 0.5 / fps, 1.0 / fps)
        samples = np.unique(np.clip(np.searchsorted(elapsed, frame_times - 1e-9), 0, len(t) - 1))
        samples = np.union1d(samples, [len(t) - 1])
        frames = elapsed[samples] * fps

        self.display(q[0], visible[0], float(t[0]), None if target is None else target[0])
        self.frame_view(q[0], None if target is None else target[0])
        tracks: dict[str, list[np.ndarray]] = {}
        scales: dict[str, list[float]] = {}
        for sample in samples:
            for path, matrix in self._poses(q[sample], float(t[sample]), None if target is None else target[sample]).items():
                tracks.setdefault(path, []).append(matrix)
                if path.startswith("lines_of_sight/"):
                    scales.setdefault(path, []).append(float(np.linalg.norm(matrix[:3, 1])))

        animation = Animation(default_framerate=fps)
        for path, matrices in tracks.items():
            if all(np.allclose(m, matrices[0], atol=1e-9) for m in matrices):
                continue  # a node that does not move keeps its static transform
            for frame, matrix in zip(frames, matrices):
                with animation.at_frame(self.viewer, float(frame)) as frame_viewer:
                    frame_viewer[path].set_transform(_unscaled(matrix))
                    if path in scales:
                        frame_viewer[path].set_property("scale", "vector3", [1.0, float(np.linalg.norm(matrix[:3, 1])), 1.0])
        for path, appear in zip(self.obstacle_paths(), self.appear_times):
            if appear is None or appear <= t[0]:
                continue
            # hidden until it appears (a boolean track: three.js switches it, no blending)
            for frame, shown in ((0.0, False), (max((appear - t[0]) * fps, 0.0), True)):
                with animation.at_frame(self.viewer, float(frame)) as frame_viewer:
                    frame_viewer[path].set_property("visible", "boolean", shown)
        for index, link in enumerate(self.chain.links):
            for frame, flag in _color_keys(elapsed * fps, visible[:, index]):
                with animation.at_frame(self.viewer, frame) as frame_viewer:
                    frame_viewer[self.los_path(link)]["<object>"].set_property(
                        "material.color", "color", list(los_color(flag))
                    )
        self.viewer.set_animation(animation, play=True, repetitions=math.inf)
        return animation

    def _poses(self, q: np.ndarray, t: float, target: Any) -> dict[str, np.ndarray]:
        """Transform of every moving node at one instant."""
        poses: dict[str, np.ndarray] = {}
        model, data = self.robot_viz.model, self.robot_viz.data
        pin.forwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, self.robot_viz.visual_model, self.robot_viz.visual_data)
        for index, path in enumerate(self.robot_paths()):
            geometry = self.robot_viz.visual_model.geometryObjects[index]
            matrix = self.robot_viz.visual_data.oMg[index].homogeneous.copy()
            matrix[:3, :3] = matrix[:3, :3] @ np.diag(geometry.meshScale)
            poses[path] = matrix
        for path, obstacle in zip(self.obstacle_paths(), self.obstacles):
            poses[path] = _obstacle_pose(obstacle, t)
        targets = self._targets(q, target)
        for index, link in enumerate(self.chain.links):
            camera = self.chain.camera_pose(q, link.name)
            poses[self.target_path(link)] = _transform(targets[index], np.eye(3))
            position, rotation, length = _los_transform(camera.translation, targets[index])
            poses[self.los_path(link)] = _transform(position, rotation, (1.0, length, 1.0))
            if self.frustum:
                poses[self.frustum_path(link)] = camera.homogeneous
        return poses

    def static_html(self) -> str:
        """The scene (and its animation, once recorded) as one self-contained HTML page."""
        return self.viewer.static_html()


def _appear_times(appear_times: Sequence[float | None] | None, count: int) -> tuple[float | None, ...]:
    """Check the obstacles' appear times: ``None`` or one entry (a time [s] or None) per obstacle."""
    if appear_times is None:
        return (None,) * count
    times = tuple(appear_times)
    if len(times) != count:
        raise InvalidInput("appear_times", list(times), f"one entry per obstacle ({count}), a time [s] or None")
    for value in times:
        if value is not None and not (isinstance(value, (int, float)) and math.isfinite(value)):
            raise InvalidInput("appear_times", list(times), "finite times [s] or None")
    return tuple(None if value is None else float(value) for value in times)


def _unscaled(matrix: np.ndarray) -> np.ndarray:
    """The rigid part of a transform whose columns may be scaled."""
    result = matrix.copy()
    norms = np.linalg.norm(matrix[:3, :3], axis=0)
    result[:3, :3] = matrix[:3, :3] / np.where(norms > 0.0, norms, 1.0)
    return result


def _color_keys(frames: np.ndarray, visible: np.ndarray) -> list[tuple[float, bool]]:
    """Keys of a line-of-sight color track: the first and last frames and every switch."""
    keys = [(float(frames[0]), bool(visible[0]))]
    for index in np.flatnonzero(visible[1:] != visible[:-1]) + 1:
        keys.append((max(float(frames[index]) - _COLOR_SWITCH, keys[-1][0]), bool(visible[index - 1])))
        keys.append((float(frames[index]), bool(visible[index])))
    if float(frames[-1]) > keys[-1][0]:
        keys.append((float(frames[-1]), bool(visible[-1])))
    return keys


def _check_log(chain: Chain, log: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    for key in ("t", "q", "visible"):
        if key not in log:
            raise InvalidInput(f"log[{key!r}]", "missing", "a run's log with keys 't', 'q', 'visible' (and 'target')")
    t = np.asarray(log["t"], dtype=float).reshape(-1)
    q = np.asarray(log["q"], dtype=float)
    n, links = len(t), len(chain.links)
    if n == 0:
        raise InvalidInput("log['t']", "empty", "at least one time step")
    if np.any(np.diff(t) < 0.0):
        raise InvalidInput("log['t']", "decreasing", "non-decreasing times [s]")
    if q.shape != (n, chain.model.nq):
        raise InvalidInput("log['q']", q.shape, f"shape ({n}, {chain.model.nq}): the extended configuration per step")
    visible = np.asarray(log["visible"], dtype=bool).reshape(n, -1)
    if visible.shape != (n, links):
        raise InvalidInput("log['visible']", visible.shape, f"shape ({n}, {links})")
    target = None
    if "target" in log:
        target = np.asarray(log["target"], dtype=float).reshape(n, links, -1)
    return t, q, visible, target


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
    from .outputs import write_text

    path = Path(path)
    if path.is_dir():
        path = path / "animation.html"
    scene = Scene(chain, world, frustum=frustum, appear_times=appear_times)
    scene.record(log, fps=fps)
    return write_text(path, scene.static_html())


# -- the live viewer ----------------------------------------------------------------
class _Window(ViewerWindow):
    """MeshCat's client window, with time-outs so that a dead server cannot hang vlink."""

    def __init__(self, zmq_url: str, timeout: float = REQUEST_TIMEOUT) -> None:
        self._timeout_ms = int(1000 * timeout)
        self._sockets: list[zmq.Socket] = []
        with contextlib.redirect_stdout(io.StringIO()):  # ViewerWindow prints its URL; vlink prints its own
            try:
                super().__init__(zmq_url=zmq_url, start_server=False, server_args=[])
            except zmq.ZMQError as error:
                self.close()
                raise ViewerError(f"no MeshCat server answered at {zmq_url} within {timeout} s") from error

    def connect_zmq(self) -> None:
        for socket in self._sockets:
            socket.close(linger=0)
        super().connect_zmq()
        self.zmq_socket.setsockopt(zmq.RCVTIMEO, self._timeout_ms)
        self.zmq_socket.setsockopt(zmq.SNDTIMEO, self._timeout_ms)
        self.zmq_socket.setsockopt(zmq.LINGER, 0)
        self._sockets = [self.zmq_socket]

    def send(self, command: Any) -> None:
        try:
            super().send(command)
        except zmq.ZMQError as error:
            raise ViewerError(f"the MeshCat server at {self.zmq_url} did not answer: {error}") from error

    def close(self) -> None:
        for socket in self._sockets:
            socket.close(linger=0)
        self._sockets = []


class _Server:
    """A MeshCat server process started by vlink, bound to one host."""

    def __init__(self, host: str = LOOPBACK, port: int | None = None) -> None:
        self.host = host
        command = [sys.executable, "-u", "-m", "vlink.viz", "serve", "--host", host, "--parent", str(os.getpid())]
        if port is not None:
            command += ["--port", str(int(port))]
        self._stderr = tempfile.TemporaryFile()
        # A session of its own: Ctrl-C reaches vlink, which then stops the server.
        self.process = subprocess.Popen(
            command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=self._stderr, start_new_session=True
        )
        try:
            lines = self._read_lines(2, SERVER_START_TIMEOUT)
            self.zmq_url = _after(lines[0], "zmq_url=")
            self.web_url = _after(lines[1], "web_url=")
        except BaseException:
            self.stop()
            raise

    @property
    def pid(self) -> int:
        return int(self.process.pid)

    def _read_lines(self, count: int, timeout: float) -> list[str]:
        if self.process.stdout is None:
            raise ViewerError("the MeshCat server's output is not readable")
        lines: list[str] = []
        deadline = time.monotonic() + timeout
        with selectors.DefaultSelector() as selector:
            selector.register(self.process.stdout, selectors.EVENT_READ)
            while len(lines) < count:
                remaining = deadline - time.monotonic()
                if remaining <= 0.0 or not selector.select(remaining):
                    raise ViewerError(f"the MeshCat server gave no URL within {timeout} s{self._output()}")
                line = self.process.stdout.readline().decode("utf-8", "replace")
                if not line:
                    raise ViewerError(f"the MeshCat server exited with code {self.process.wait()}{self._output()}")
                if line.startswith(("zmq_url=", "web_url=")):
                    lines.append(line.strip())
        return lines

    def _output(self) -> str:
        self._stderr.seek(0)
        text = self._stderr.read().decode("utf-8", "replace").strip()
        return f"; its output:\n{text}" if text else ""

    def stop(self) -> None:
        """Stop the process (SIGTERM, then SIGKILL) and wait for it."""
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(SERVER_STOP_TIMEOUT)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        if self.process.stdout is not None:
            self.process.stdout.close()
        self._stderr.close()


def _after(line: str, prefix: str) -> str:
    if not line.startswith(prefix):
        raise ViewerError(f"the MeshCat server printed {line!r}, expected a line starting with {prefix!r}")
    return line[len(prefix):]


# Live viewers to close at exit or on a signal, and the signal handlers they replaced.
_OPEN_VIEWERS: set[LiveViewer] = set()
_PREVIOUS_HANDLERS: dict[int, Any] = {}
_LOCK = threading.Lock()
_HANDLED_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _close_all() -> None:
    for viewer in list(_OPEN_VIEWERS):
        viewer.close()


atexit.register(_close_all)


def _on_signal(signum: int, frame: Any) -> None:
    _close_all()
    previous = _PREVIOUS_HANDLERS.get(signum, signal.SIG_DFL)
    if callable(previous):
        previous(signum, frame)
    elif previous == signal.SIG_IGN:
        return
    elif signum == signal.SIGINT:
        raise KeyboardInterrupt
    else:  # the default action: die of the same signal
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)


def _install_handlers() -> None:
    if threading.current_thread() is not threading.main_thread():
        return  # signal handlers can only be set from the main thread; atexit still applies
    for signum in _HANDLED_SIGNALS:
        if signum in _PREVIOUS_HANDLERS:
            continue
        current = signal.getsignal(signum)
        if current is _on_signal:
            continue
        _PREVIOUS_HANDLERS[signum] = current
        signal.signal(signum, _on_signal)


def _restore_handlers() -> None:
    if threading.current_thread() is not threading.main_thread():
        return
    for signum, previous in list(_PREVIOUS_HANDLERS.items()):
        if signal.getsignal(signum) is _on_signal:
            signal.signal(signum, previous if previous is not None else signal.SIG_DFL)
        del _PREVIOUS_HANDLERS[signum]


class LiveViewer:
    """A MeshCat viewer that follows a run as it goes (``vlink run FILE --viz``).

    Without ``zmq_url`` it starts a MeshCat server of its own, which listens on
    ``host`` only (127.0.0.1 by default: the HTTP/websocket port and the ZeroMQ port),
    and stops it on :meth:`close`, at the end of a ``with`` block, when Python exits and
    on SIGINT/SIGTERM (the handlers that were installed before are called afterwards).
    With ``zmq_url`` it connects to a running server and leaves it running.

    Args:
        chain: The robot with its virtual links.
        world: The obstacles (a world with ``obstacles``, a sequence, or ``None``).
        zmq_url: ZeroMQ URL of a running MeshCat server (``tcp://127.0.0.1:6000``), or
            ``None`` to start one.
        host: Address the started server binds to. Anything but loopback exposes the
            viewer (and the scene) to the network.
        port: HTTP port of the started server; by default the first free one from 7000.
        frustum: Whether to draw the cameras' fields of view.
        print_url: Whether to print the URL to open.
        realtime: If true, :meth:`update` waits so that simulated time runs no faster
            than the wall clock.
        timeout: Time in [s] to wait for the server's answer to one command; past
            it, :class:`ViewerError`.
        appear_times: Per obstacle, the time [s] it appears at (``None``: from the start).

    Attributes:
        url: The page to open in a browser.
        zmq_url: The server's ZeroMQ URL.
        server_pid: Process id of the server this viewer started, else ``None``.
        scene: The :class:`Scene` drawn in the viewer.
    """

    def __init__(
        self,
        chain: Chain,
        world: Any = None,
        zmq_url: str | None = None,
        *,
        host: str = LOOPBACK,
        port: int | None = None,
        frustum: bool = True,
        print_url: bool = True,
        realtime: bool = False,
        timeout: float = REQUEST_TIMEOUT,
        appear_times: Sequence[float | None] | None = None,
    ) -> None:
        self._server: _Server | None = None
        self._window: _Window | None = None
        self._closed = False
        self._framed = False
        self.realtime = bool(realtime)
        self._clock: tuple[float, float] | None = None
        with _LOCK:
            _OPEN_VIEWERS.add(self)
            _install_handlers()
        try:
            if zmq_url is None:
                self._server = _Server(host=host, port=port)
                zmq_url = self._server.zmq_url
            self._window = _Window(zmq_url, timeout=float(timeout))
            self.zmq_url = zmq_url
            self.url = str(self._window.web_url)
            self.scene = Scene(
                chain, world, viewer=meshcat.Visualizer(window=self._window), frustum=frustum, appear_times=appear_times
            )
            self.scene.frame_view(chain.neutral())
        except BaseException:
            self.close()
            raise
        if print_url:
            print(f"vlink: MeshCat viewer at {self.url}", flush=True)

    @property
    def server_pid(self) -> int | None:
        return None if self._server is None else self._server.pid

    @property
    def closed(self) -> bool:
        return self._closed

    def update(self, q: Any, visible: Any = None, t: float = 0.0, target: Any = None) -> None:
        """Draw the run at one step.

        Args:
            q: Extended configuration (``chain.model.nq``).
            visible: Per virtual link, whether the camera sees the target (green/red).
            t: Simulated time in [s] (moving obstacles; pacing when ``realtime``).
            target: True target positions (L, 3) [m]; by default the virtual links' ends.
        """
        if self._closed:
            raise ViewerError("the live viewer is closed")
        if self.realtime:
            now = time.monotonic()
            if self._clock is None:
                self._clock = (now, float(t))
            else:
                delay = (float(t) - self._clock[1]) - (now - self._clock[0])
                if delay > 0.0:
                    time.sleep(delay)
        self.scene.display(q, visible, t, target)
        if not self._framed:  # look at the run where it starts
            self._framed = True
            self.scene.frame_view(q, target)

    def on_step(self, k: int, record: Mapping[str, Any]) -> None:
        """:meth:`update` from one step's record: ``Simulation.run(on_step=viewer.on_step)``.

        Args:
            k: Step number (unused).
            record: The step's log entries: ``q``, ``visible``, ``t``, ``target``.
        """
        self.update(record["q"], record.get("visible"), float(record.get("t", 0.0)), record.get("target"))

    def close(self) -> None:
        """Disconnect and stop the server this viewer started (idempotent)."""
        if self._closed:
            return
        self._closed = True
        if self._window is not None:
            self._window.close()
        if self._server is not None:
            self._server.stop()
        with _LOCK:
            _OPEN_VIEWERS.discard(self)
            if not _OPEN_VIEWERS:
                _restore_handlers()

    def __enter__(self) -> LiveViewer:
        return self

    def __exit__(self, *exc_info: Any) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self._closed else getattr(self, "url", "starting")
        return f"LiveViewer({state})"


# -- the server process (python -m vlink.viz serve) ---------------------------------
def _serve(host: str, port: int | None, parent: int | None) -> None:
    """Run MeshCat's ZeroMQ/websocket bridge with every port bound to ``host``."""
    import tornado.ioloop
    import tornado.web

    class HostApplication(tornado.web.Application):
        bind_host = host

        def listen(self, port: int, address: str | None = None, **kwargs: Any) -> Any:
            return super().listen(port, address=self.bind_host, **kwargs)

    class HostBridge(zmqserver.ZMQWebSocketBridge):
        # MeshCat's bridge binds ZeroMQ to ``host`` but calls ``app.listen(port)``,
        # which binds every interface; this application binds ``host`` only.
        def make_app(self) -> tornado.web.Application:
            return HostApplication([
                (r"/static/(.*)", zmqserver.StaticFileHandlerNoCache,
                 {"path": zmqserver.VIEWER_ROOT, "default_filename": zmqserver.VIEWER_HTML}),
                (r"/", zmqserver.WebSocketHandler, {"bridge": self}),
            ])

    bridge = HostBridge(host=host, port=port)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    # Nothing reads stdout from now on: a full pipe must not block the server.
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    if parent is not None:
        def check_parent() -> None:
            if os.getppid() != parent:  # vlink died without stopping us
                tornado.ioloop.IOLoop.current().stop()

        tornado.ioloop.PeriodicCallback(check_parent, 1000 * PARENT_POLL_PERIOD).start()
    with contextlib.suppress(KeyboardInterrupt):
        bridge.run()


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m vlink.viz", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    serve = commands.add_parser("serve", help="run a MeshCat server bound to one host (127.0.0.1 by default)")
    serve.add_argument("--host", default=LOOPBACK)
    serve.add_argument("--port", type=int, default=None, help="HTTP port; default: the first free one from 7000")
    serve.add_argument("--parent", type=int, default=None, help="exit when this process is no longer the parent")
    args = parser.parse_args(argv)
    if args.command == "serve":
        _serve(args.host, args.port, args.parent)


if __name__ == "__main__":
    main()
