r"""The MeshCat scene of a chain in a world: robot, obstacles, targets, lines of sight and camera frusta."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from vlink.viz.style import meshcat_deprecations_silenced  # noqa: I001 - before MeshCat's import

with meshcat_deprecations_silenced():
    import meshcat
    import meshcat.geometry as mg
    from meshcat.animation import Animation
    from pinocchio.visualize import MeshcatVisualizer

from vlink.exceptions import InvalidInput
from vlink.model.virtual_link import Chain, VirtualLink
from vlink.viz.clock import add_clock
from vlink.viz.recording import RecordingWindow
from vlink.vocabulary import SHAPE_KINDS
from vlink.viz.style import (
    COLOR_SWITCH_TIME,
    DEFAULT_FPS,
    FRUSTUM_COLOR,
    OBSTACLE_COLORS,
    OBSTACLE_OPACITY,
    SEGMENT_COLOR,
    TARGET_COLOR,
    VISIBLE_COLOR,
    Y_UP_TO_Z_UP,
    hex_color,
    los_color,
    phong_material,
)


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
        return [("shape", mg.Cylinder(float(obstacle.length), float(obstacle.radius)), Y_UP_TO_Z_UP)]
    if kind == "capsule":
        radius, half = float(obstacle.radius), 0.5 * float(obstacle.length)
        ends = []
        for name, z in (("end_top", half), ("end_bottom", -half)):
            placement = np.eye(4)
            placement[2, 3] = z
            ends.append((name, mg.Sphere(radius), placement))
        return [("shape", mg.Cylinder(2.0 * half, radius), Y_UP_TO_Z_UP), *ends]
    if kind == "mesh":
        # The obstacle is the convex hull of its vertices (its faces, if any, lie on the hull).
        vertices, faces = _convex_hull(np.asarray(obstacle.vertices, dtype=float))
        return [("shape", mg.TriangularMeshGeometry(vertices, faces), np.eye(4))]
    raise InvalidInput("obstacle.kind", kind, " | ".join(repr(k) for k in SHAPE_KINDS))


def _los_transform(camera: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Placement of a unit cylinder (local y) from ``camera`` to ``target``: (position, rotation, length)."""
    segment = target - camera
    length = float(np.linalg.norm(segment))
    if length < 1e-9:
        return camera.copy(), np.eye(3), 1e-9
    rotation = pin.Quaternion.FromTwoVectors(np.array([0.0, 1.0, 0.0]), segment / length).toRotationMatrix()
    return 0.5 * (camera + target), rotation, length


def _side_view(camera: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Unit direction from the scene to the opening view: level with and square to the first
    line of sight (camera to target), a little past the camera towards the target and above, so that what
    stands between them (Fig. 2's pillar) is seen from the side, not hidden behind either."""
    along = np.array([target[0] - camera[0], target[1] - camera[1], 0.0])
    if np.linalg.norm(along) < 1e-6:  # a line of sight straight up or down: the default side
        along = np.array([1.0, 0.0, 0.0])
    along /= np.linalg.norm(along)
    side = np.cross(along, [0.0, 0.0, 1.0])  # to the right of the line of sight, seen from above
    direction = side + 0.15 * along + 0.45 * np.array([0.0, 0.0, 1.0])
    return direction / np.linalg.norm(direction)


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
        # What frame_view chose: the scene's centre, the viewer's offset from it, the top corner [m].
        self.view: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._obstacle_poses: dict[str, np.ndarray] = {}
        self._obstacle_names = self._name_obstacles()
        for index, obstacle in enumerate(self.obstacles):
            self._load_obstacle(index, obstacle)
        for link in chain.links:
            self.viewer[self.target_path(link)].set_object(mg.Sphere(float(target_radius)), phong_material(TARGET_COLOR))
            self.viewer[self.los_path(link)].set_object(mg.Cylinder(1.0, float(los_radius)), phong_material(VISIBLE_COLOR))
            if self.frustum:
                lines = mg.LineSegments(mg.PointsGeometry(_frustum_points(link)), mg.LineBasicMaterial(color=hex_color(FRUSTUM_COLOR)))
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
            node[name].set_object(geometry, phong_material(color, OBSTACLE_OPACITY))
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
        node.set_object(mg.LineSegments(geometry, mg.LineBasicMaterial(color=hex_color(SEGMENT_COLOR), linewidth=2)))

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
        cameras = [self.chain.camera_pose(q, link.name).translation for link in self.chain.links]
        targets = self._targets(q, targets)
        points = list(cameras)
        pin.framesForwardKinematics(self.chain.model, self.robot_viz.data, q)
        points += [self.robot_viz.data.oMi[1].translation.copy()] if self.chain.model.njoints > 1 else []
        points += list(targets)
        points += [_obstacle_pose(obstacle, 0.0)[:3, 3] for obstacle in self.obstacles]
        stacked = np.array(points)
        low, high = stacked.min(axis=0), stacked.max(axis=0)
        center = 0.5 * (low + high)
        extent = float(np.linalg.norm(high - low))
        distance = max(2.0, 1.0 * extent)
        direction = _side_view(cameras[0], targets[0])  # the first link's line of sight
        self.look_at(center, distance * direction)
        self.view = (center, distance * direction, high)

    def clock_pose(self) -> tuple[np.ndarray, float]:
        """Placement (4 x 4) and width [m] of the animation's time labels: above the scene,
        facing the opening view (set by :meth:`frame_view`), read left to right."""
        if self.view is None:
            raise InvalidInput("scene view", None, "a view chosen first (Scene.frame_view)")
        center, offset, high = self.view
        distance = float(np.linalg.norm(offset))
        toward = offset / distance  # from the scene to the viewer
        right = np.cross(-toward, [0.0, 0.0, 1.0])
        right = right / np.linalg.norm(right) if np.linalg.norm(right) > 1e-9 else np.array([1.0, 0.0, 0.0])
        up = np.cross(toward, right)
        pose = np.eye(4)
        pose[:3, :3] = np.column_stack((right, up, toward))
        pose[:3, 3] = [center[0], center[1], high[2] + 0.15 * distance]
        return pose, 0.4 * distance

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
        pose, width = self.clock_pose()
        add_clock(self.viewer, animation, fps, float(elapsed[-1]), pose, width)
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
        keys.append((max(float(frames[index]) - COLOR_SWITCH_TIME, keys[-1][0]), bool(visible[index - 1])))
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


