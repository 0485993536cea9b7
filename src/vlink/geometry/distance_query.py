r"""The distance engine: nearest points between the robot's links, the lines of sight and the world's obstacles."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from vlink.exceptions import CollisionError, InvalidInput, ModelMismatch, NameNotFound
from vlink.geometry.camera_body import camera_body, excluded_names
from vlink.geometry.narrow_phase import NarrowPair, aabb_gaps, branch_and_bound, bounding_radius, pair_distance
from vlink.geometry.obstacles import World, as_world
from vlink.geometry.proximity import Proximity
from vlink.geometry.reference_records import proximities
from vlink.geometry.shapes import ShapeInfo, describe_shape, robot_geometry
from vlink.vocabulary import COLLISION_MODES
from vlink.geometry.tolerances import CULL_MARGIN, DEFAULT_INFLUENCE, KINDS
from vlink.model.virtual_link import Chain
from vlink.validation import as_float, one_of

# What DistanceQuery.place sets: one placement (its q, t and radius with it).
_PLACEMENT = (
    "t", "_q", "_placed_radius", "_body_poses", "_body_centers", "_body_halves", "_los_shapes", "_los_poses",
    "_los_ranges", "_los_starts", "_los_centers", "_los_halves", "_obstacle_centers", "_obstacle_positions_t",
    "_gap_robot", "_gap_los", "_gap_self", "_los_axes", "_los_params",
)


@dataclass
class _Body:
    shape: ShapeInfo
    joint: int
    link: str
    placement: pin.SE3  # joint frame -> shape frame


class DistanceQuery:
    r"""Distances of a chain's robot links and lines of sight to a world, once per step.

    Args:
        chain: The extended chain (:func:`vlink.attach_virtual_link`).
        world: A :class:`~vlink.World`, a sequence of obstacles, or ``None`` (only
            self-occlusion pairs then).
        collision: Robot geometry: ``"capsules"`` (default; a bounding capsule per
            mesh), ``"convex"`` (Coal convex hulls of meshes) or ``"urdf"`` (as is).
            Primitives are kept as they are in every mode.
        line_of_sight_radius: Radius [m] of every line-of-sight capsule (e.g. the
            target's size); 0 for the bare segment. Default 0.
        influence: Influence distance :math:`L_i` [m]: :meth:`update` reports the
            pairs closer than this. Default :data:`DEFAULT_INFLUENCE` (0.5 m);
            ``math.inf`` reports every pair.
        exclude: Names of robot links or collision geometries that never occlude a
            line of sight, added to the camera's own body (the links that carry the
            camera, and those that contain or touch its origin in every pose: the rule
            of :mod:`vlink.geometry.camera_body`; :meth:`line_of_sight_excluded` lists them).
        robot_pairs: Report robot-link x obstacle pairs (default True).
        line_of_sight_pairs: Report line-of-sight pairs (default True).
        record_pairs: Record every narrow-phase evaluation in :attr:`recorded_pairs`
            (default False; settable later as ``query.record_pairs``).

    Attributes:
        record_pairs: While True, each narrow-phase evaluation (of :meth:`update`,
            :meth:`line_of_sight_clearance`, :meth:`robot_clearance`,
            :meth:`is_occluded`) appends a :class:`vlink.geometry.NarrowPair` (Coal
            geometries and placements) to :attr:`recorded_pairs`. Benchmarks replay
            them as bare Coal calls to find the compiled floor of a step; off, it
            costs one attribute test per pair.
        recorded_pairs: The records, oldest first; never emptied by the query
            (the caller clears it, e.g. once per step).

    Raises:
        InvalidInput: bad ``collision``, radius or influence, or ``chain`` not a Chain.
        NameNotFound: a name in ``exclude`` that is neither a link nor a geometry.
    """

    def __init__(
        self,
        chain: Chain,
        world: World | Sequence[Any] | None = None,
        collision: str = "capsules",
        line_of_sight_radius: float = 0.0,
        influence: float = DEFAULT_INFLUENCE,
        exclude: Iterable[str] = (),
        robot_pairs: bool = True,
        line_of_sight_pairs: bool = True,
        record_pairs: bool = False,
    ) -> None:
        if not isinstance(chain, Chain):
            raise InvalidInput("chain", type(chain).__name__, "a vlink Chain (vlink.attach_virtual_link)")
        self.chain = chain
        self.model = chain.model
        self.world = as_world(world)
        self.collision = one_of("collision", collision, COLLISION_MODES)
        self.line_of_sight_radius = as_float("line_of_sight_radius", line_of_sight_radius, nonnegative=True)
        if isinstance(influence, bool) or not isinstance(influence, (int, float, np.floating, np.integer)) or not (
            influence > 0.0
        ):
            raise InvalidInput("influence", influence, "a distance > 0 [m] (math.inf for every pair)")
        self.influence = float(influence)
        self.robot_pairs = bool(robot_pairs)
        self.line_of_sight_pairs = bool(line_of_sight_pairs)
        self.record_pairs = bool(record_pairs)
        self.recorded_pairs: list[NarrowPair] = []
        self._data = self.model.createData()

        # Robot bodies.
        self._bodies: list[_Body] = []
        for geometry_object in chain.collision_model.geometryObjects:
            geometry, extra = robot_geometry(geometry_object.geometry, self.collision)
            frame = self.model.frames[geometry_object.parentFrame] if geometry_object.parentFrame < len(self.model.frames) else None
            link = frame.name if frame is not None else self.model.names[geometry_object.parentJoint]
            self._bodies.append(
                _Body(
                    describe_shape(geometry_object.name, geometry),
                    int(geometry_object.parentJoint),
                    link,
                    geometry_object.placement * extra,
                )
            )
        names = {body.shape.name for body in self._bodies} | {body.link for body in self._bodies}
        excluded_names = []
        for name in exclude if not isinstance(exclude, str) else [exclude]:
            if name not in names:
                raise NameNotFound("robot link or geometry", name, names, hint="exclude takes link or geometry names")
            excluded_names.append(name)
        self.exclude = tuple(excluded_names)

        # Per virtual link: the joint after pan/tilt (theta), and the robot bodies it may
        # meet: all but the camera's own body and the excluded names (vlink.geometry.camera_body).
        self._los_mask = np.ones((len(chain.links), len(self._bodies)), dtype=bool)
        self._los_joint = []
        shapes = [(body.joint, body.shape, body.placement) for body in self._bodies]
        for k, link in enumerate(chain.links):
            own = camera_body(self.model, chain.neutral(), link.camera_frame_id, shapes, self.line_of_sight_radius)
            for i, body in enumerate(self._bodies):
                if own[i] or body.shape.name in self.exclude or body.link in self.exclude:
                    self._los_mask[k, i] = False
            self._los_joint.append(int(link.joint_ids[-2]))
        # Per virtual link: the range's index in v (the one column of J_H not from the joint above).
        self._los_range_v = [int(link.v_indices[-1]) for link in chain.links]
        self._los_names = [link.name for link in chain.links]

        # World obstacles, with AABBs at t = 0.
        self._obstacles = [describe_shape(str(obstacle.name), obstacle.make_shape()) for obstacle in self.world]
        count = len(self._obstacles)
        self._obstacle_rotations = np.array([obstacle.rotation for obstacle in self.world]).reshape(count, 3, 3)
        self._obstacle_positions = np.array([obstacle.position for obstacle in self.world]).reshape(count, 3)
        self._obstacle_velocities = np.array([obstacle.velocity for obstacle in self.world]).reshape(count, 3)
        centers = np.zeros((count, 3))
        halves = np.zeros((count, 3))
        for j, shape in enumerate(self._obstacles):
            rotation = self._obstacle_rotations[j]
            centers[j] = rotation @ shape.aabb_center + self._obstacle_positions[j]
            halves[j] = np.abs(rotation) @ shape.aabb_half
        self._obstacle_centers0, self._obstacle_halves = centers, halves

        # Per shape: a bounding sphere (centre = the AABB's, in the shape's frame) for
        # the second cull of update(); AABB centres and half-extents, stacked.
        self._body_aabb_centers = np.array([body.shape.aabb_center for body in self._bodies]).reshape(-1, 3)
        self._body_aabb_halves = np.array([body.shape.aabb_half for body in self._bodies]).reshape(-1, 3)
        self._body_radii = np.array([bounding_radius(body.shape) for body in self._bodies])
        self._obstacle_radii = np.array([bounding_radius(shape) for shape in self._obstacles])

        self.proximities: tuple[Proximity, ...] = ()
        self.t = 0.0
        self._placed = False
        self._placed_radius = self.line_of_sight_radius
        self._q: np.ndarray | None = None
        # The kinematics of the last placement; None after a placement restored from the
        # one before, whose kinematics are of another q (only update() reads them).
        self._data_step: Any = None
        self._previous: dict[str, Any] | None = None

    # -- descriptions ---------------------------------------------------------------
    @property
    def body_names(self) -> list[str]:
        """Names of the robot's collision geometries, in order."""
        return [body.shape.name for body in self._bodies]

    def occluders(self, link: int | str = 0) -> list[str]:
        """Robot geometries that can occlude a virtual link's line of sight."""
        k = self._link_index(link)
        return [body.shape.name for i, body in enumerate(self._bodies) if self._los_mask[k, i]]

    def line_of_sight_excluded(self, link: int | str = 0) -> list[str]:
        """What a virtual link's line of sight leaves out (the camera's own body and
        ``exclude``): link names, or geometry names where only part of a link is left out."""
        k = self._link_index(link)
        return excluded_names([(body.link, body.shape.name) for body in self._bodies], self._los_mask[k])

    def _link_index(self, link: int | str | None) -> int:
        virtual_link = self.chain.link(link if link is not None else 0)
        return self.chain.links.index(virtual_link)

    # -- per step -------------------------------------------------------------------
    def place(self, q: Any, t: float = 0.0, data: pin.Data | None = None, jacobians: bool = False) -> None:
        """Place every shape for ``q`` at time ``t`` [s] and cull pairs by AABB (no narrow phase).

        Args:
            q: Extended configuration (size ``chain.model.nq``).
            t: Time [s] for moving obstacles.
            data: Pinocchio data of ``chain.model`` on which ``forwardKinematics`` (and,
                for Jacobians, ``computeJointJacobians``) already ran for ``q``; ``None``
                computes them on the query's own data.
            jacobians: Compute joint Jacobians too (only when ``data`` is None).
        """
        q = self.chain.check_q(q)
        t = as_float("t", t)
        if data is not None and (not isinstance(data, pin.Data) or len(data.oMi) != self.model.njoints):
            raise ModelMismatch(f"data does not belong to chain.model ({self.model.njoints} joints)")
        # The shapes' placement depends on q, t and the radius alone: placed again at
        # the same ones (the simulator's occlusion test, then its log, at the true q),
        # only the kinematics the Jacobians come from are brought up to date.
        same = (
            self._placed
            and t == self.t
            and self.line_of_sight_radius == self._placed_radius
            and self._q is not None
            and np.array_equal(q, self._q)
        )
        if not same and self._placed:
            # One placement before the last is kept too: a query shared by the
            # simulator's camera and log (at the true q) and the controller (at the
            # measured q, which differs when there is noise) then never places the
            # same (q, t) twice in a step.
            previous = self._previous
            current = {name: getattr(self, name) for name in _PLACEMENT}
            if (
                previous is not None
                and t == previous["t"]
                and self.line_of_sight_radius == previous["_placed_radius"]
                and np.array_equal(q, previous["_q"])
            ):
                for name, value in previous.items():
                    setattr(self, name, value)
                same = True
                # The kinematics at hand are of the other q: none for this placement
                # (only update() reads them, and it always passes or computes them).
                self._data_step = None
            self._previous = current
        self.t = t
        data = self._step_kinematics(q, data, jacobians, same)
        if same:
            return
        if data is None:  # a new placement always has kinematics (computed above when not given)
            raise CollisionError("the robot", "the world", "a placement without its forward kinematics (a bug)")
        self._placed_radius = self.line_of_sight_radius

        self._body_poses = [data.oMi[body.joint] * body.placement for body in self._bodies]
        if self._bodies:
            # Every body's world AABB at once: R c + p and |R| h (c, h in the shape's frame).
            rotations = np.array([pose.rotation for pose in self._body_poses])
            translations = np.array([pose.translation for pose in self._body_poses])
            body_centers = np.einsum("bij,bj->bi", rotations, self._body_aabb_centers) + translations
            body_halves = np.einsum("bij,bj->bi", np.abs(rotations), self._body_aabb_halves)
        else:
            body_centers = body_halves = np.zeros((0, 3))
        self._body_centers, self._body_halves = body_centers, body_halves

        # Line-of-sight capsules, resized to the current range.
        radius = self.line_of_sight_radius
        self._los_shapes, self._los_poses, self._los_ranges, self._los_starts = [], [], [], []
        los_centers = np.zeros((len(self.chain.links), 3))
        los_halves = np.zeros((len(self.chain.links), 3))
        for k, link in enumerate(self.chain.links):
            r = max(float(q[link.q_indices[-1]]), 0.0)
            joint_pose = data.oMi[self._los_joint[k]]
            # The segment starts `radius` in front of the camera so that its cap does
            # not reach behind the camera (into the links right behind it).
            near = min(radius, 0.5 * r)
            middle, half = 0.5 * (near + r), 0.5 * (r - near)
            if link.kind == "spatial":
                local = pin.SE3(np.eye(3), np.array([0.0, 0.0, middle]))
            else:  # theta about z, r along x: turn the capsule's z onto x
                local = pin.SE3(np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]), np.array([middle, 0.0, 0.0]))
            pose = joint_pose * local
            shape = ShapeInfo(link.name, coal.Capsule(radius, 2.0 * half), "capsule", (radius, half), np.zeros(3), np.zeros(3))
            start = joint_pose.translation.copy()
            axis = pose.rotation[:, 2]
            los_centers[k] = pose.translation
            los_halves[k] = half * np.abs(axis) + radius
            self._los_shapes.append(shape)
            self._los_poses.append(pose)
            self._los_ranges.append(r)
            self._los_starts.append(start)
        self._los_centers, self._los_halves = los_centers, los_halves
        # Stacked for the culls and the fractions: axes, half-lengths, radii.
        self._los_axes = np.array([pose.rotation[:, 2] for pose in self._los_poses]).reshape(-1, 3)
        self._los_params = np.array([shape.params for shape in self._los_shapes]).reshape(-1, 2)

        # World obstacles at time t, and the AABB lower bounds of every pair.
        self._obstacle_centers = self._obstacle_centers0 + self._obstacle_velocities * self.t
        self._obstacle_positions_t = self._obstacle_positions + self._obstacle_velocities * self.t
        self._gap_robot, self._gap_los = self._world_gaps(np.vstack([body_centers, los_centers]),
                                                          np.vstack([body_halves, los_halves]))
        self._gap_self = aabb_gaps(los_centers, los_halves, body_centers, body_halves)
        self._gap_self[~self._los_mask] = np.inf
        self._placed = True

    def _world_gaps(self, centers: np.ndarray, halves: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """AABB gaps of the robot's shapes, then the lines of sight (stacked), to every obstacle."""
        gaps = aabb_gaps(centers, halves, self._obstacle_centers, self._obstacle_halves)
        return gaps[: len(self._bodies)], gaps[len(self._bodies):]

    def update(self, q: Any, t: float = 0.0, data: pin.Data | None = None) -> tuple[Proximity, ...]:
        """Every pair closer than the influence distance, at ``q`` and time ``t`` [s].

        Args:
            q: Extended configuration.
            t: Time [s] (moving obstacles are at ``position + velocity * t``).
            data: Pinocchio data of ``chain.model`` on which ``computeJointJacobians``
                (which runs forward kinematics) already ran for ``q`` (e.g.
                :class:`vlink.State`'s); ``None`` computes it here.

        Returns:
            The :class:`Proximity` of every active pair (also kept in ``proximities``),
            robot pairs first, then line-of-sight pairs, each sorted by distance.
        """
        self.place(q, t, data, jacobians=True)
        limit = self.influence
        # Narrow phase first, then every close pair's Jacobians at once (reference_records.proximities):
        # one getJointJacobian per distinct joint and stacked products, instead of
        # small numpy calls per pair.
        # A close pair: (link or None, body index, other index, on_robot, narrow result).
        close: list[tuple[int | None, int, int, bool, tuple[float, np.ndarray, np.ndarray, np.ndarray]]] = []
        if self.robot_pairs:
            bodies, obstacles = np.nonzero(self._gap_robot < limit)
            if bodies.size:
                # Second cull, by bounding spheres: |c_a - c_b| - r_a - r_b is a lower
                # bound of the distance too, much tighter than the AABB gap for slanted
                # links; a pair it puts beyond the influence distance cannot be reported.
                gaps = self._body_centers[bodies] - self._obstacle_centers[obstacles]
                bounds = np.sqrt(np.einsum("ij,ij->i", gaps, gaps)) - self._body_radii[bodies] - self._obstacle_radii[obstacles]
                keep = bounds < limit + CULL_MARGIN
                for i, j in zip(bodies[keep].tolist(), obstacles[keep].tolist()):
                    found = self._narrow_robot(i, j)
                    if found[0] < limit:
                        close.append((None, i, j, False, found))
        robot_count = len(close)
        if self.line_of_sight_pairs:
            for k, j in zip(*self._los_candidates(self._gap_los, self._obstacle_centers, self._obstacle_radii, limit)):
                found = self._narrow_los(k, j, on_robot=False)
                if found[0] < limit:
                    close.append((k, k, j, False, found))
            for k, i in zip(*self._los_candidates(self._gap_self, self._body_centers, self._body_radii, limit)):
                found = self._narrow_los(k, i, on_robot=True)
                if found[0] < limit:
                    close.append((k, k, i, True, found))
        found_all = proximities(self, close)
        found_robot = sorted(found_all[:robot_count], key=lambda p: p.distance)
        found_los = sorted(found_all[robot_count:], key=lambda p: p.distance)
        self.proximities = tuple(found_robot + found_los)
        return self.proximities

    def _los_candidates(
        self, gap: np.ndarray, centers: np.ndarray, radii: np.ndarray, limit: float
    ) -> tuple[list[int], list[int]]:
        """Pairs (link, other) that pass the AABB cull and the bounding-sphere cull:
        the distance from the sphere's centre to the line of sight's segment, minus
        both radii, is a lower bound of the pair's distance."""
        links, others = np.nonzero(gap < limit)
        if not links.size:
            return [], []
        axes = self._los_axes[links]
        middles = self._los_centers[links]
        halves = self._los_params[links, 1]
        radius = self._los_params[links, 0]
        offsets = centers[others] - middles
        along = np.clip(np.einsum("ij,ij->i", offsets, axes), -halves, halves)
        off_axis = offsets - along[:, None] * axes
        bounds = np.sqrt(np.einsum("ij,ij->i", off_axis, off_axis)) - radius - radii[others]
        keep = bounds < limit + CULL_MARGIN
        return links[keep].tolist(), others[keep].tolist()

    def closest(self, kind: str | None = None) -> Proximity | None:
        """The closest pair of the last update (of one ``kind`` if given), or None."""
        if kind is not None:
            one_of("kind", kind, KINDS)
        candidates = [p for p in self.proximities if kind is None or p.kind == kind]
        return min(candidates, key=lambda p: p.distance) if candidates else None

    # -- clearances (exact minima, not limited to the influence distance) -------------
    def line_of_sight_clearance(self, link: int | str = 0, obstacles: bool = True, robot: bool = True) -> float:
        """Signed distance [m] from a line of sight to the nearest obstacle or robot link.

        Uses the placement of the last :meth:`place` or :meth:`update`. ``<= 0`` when
        the line of sight is blocked; ``math.inf`` when there is nothing to meet.

        Args:
            link: The virtual link.
            obstacles: Count the world's obstacles (default True).
            robot: Count the robot's own links (default True). Links right behind the
                camera (a wrist) set this clearance to their constant distance to the
                camera; ``robot=False`` gives the clearance to the world alone.
        """
        self._require_placed()
        k = self._link_index(link)
        gaps_los = self._gap_los[k] if obstacles else np.full_like(self._gap_los[k], np.inf)
        gaps_self = self._gap_self[k] if robot else np.full_like(self._gap_self[k], np.inf)
        bounds = np.concatenate([gaps_los, gaps_self])
        count = len(self._obstacles)

        def distance(index: int) -> float:
            if index < count:
                return self._narrow_los(k, index, on_robot=False)[0]
            return self._narrow_los(k, index - count, on_robot=True)[0]

        return branch_and_bound(bounds, distance)

    def robot_clearance(self) -> float:
        """Signed distance [m] from the robot's links to the nearest world obstacle (``math.inf`` if none)."""
        self._require_placed()
        bounds = self._gap_robot.ravel()
        count = max(len(self._obstacles), 1)
        return branch_and_bound(bounds, lambda index: self._narrow_robot(index // count, index % count)[0])

    def is_occluded(self, link: int | str | None = None) -> bool:
        """True when a line of sight (any, or the given link's) touches or enters an obstacle or robot link.

        Uses the placement of the last :meth:`place` or :meth:`update`.
        """
        self._require_placed()
        links = range(len(self.chain.links)) if link is None else [self._link_index(link)]
        for k in links:
            for j in np.nonzero(self._gap_los[k] <= 0.0)[0]:
                if self._narrow_los(k, int(j), on_robot=False)[0] <= 0.0:
                    return True
            for i in np.nonzero(self._gap_self[k] <= 0.0)[0]:
                if self._narrow_los(k, int(i), on_robot=True)[0] <= 0.0:
                    return True
        return False

    def blockers(self, link: int | str = 0) -> list[str]:
        """Names of what a line of sight touches or enters at the last placement: world
        obstacles first, then robot geometries (empty when it is clear)."""
        self._require_placed()
        k = self._link_index(link)
        names = [str(self.world[int(j)].name) for j in np.nonzero(self._gap_los[k] <= 0.0)[0]
                 if self._narrow_los(k, int(j), on_robot=False)[0] <= 0.0]
        names += [self._bodies[int(i)].shape.name for i in np.nonzero(self._gap_self[k] <= 0.0)[0]
                  if self._narrow_los(k, int(i), on_robot=True)[0] <= 0.0]
        return names

    def _step_kinematics(self, q: np.ndarray, data: pin.Data | None, jacobians: bool, same: bool) -> pin.Data | None:
        """The kinematics of this placement's Jacobians, kept with ``q``: ``data`` if given, else the
        joint Jacobians when asked for, forward kinematics for a new placement, or those at hand."""
        if data is None and (jacobians or not same):
            data = self._data
            (pin.computeJointJacobians if jacobians else pin.forwardKinematics)(self.model, data, q)
        elif data is None:
            data = self._data_step  # of this q already; no Jacobian is read
        self._data_step, self._q = data, q
        self._jacobian_cache: dict[int, np.ndarray] = {}
        return data

    def _require_placed(self) -> None:
        if not self._placed:
            raise InvalidInput("query state", "not placed", "a call to update(q) or place(q) first")

    # -- pairs ----------------------------------------------------------------------
    def _obstacle_pose(self, j: int) -> pin.SE3:
        return pin.SE3(self._obstacle_rotations[j], self._obstacle_positions_t[j])

    def _narrow_robot(self, i: int, j: int) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        shape, pose = self._bodies[i].shape, self._body_poses[i]
        obstacle, obstacle_pose = self._obstacles[j], self._obstacle_pose(j)
        if self.record_pairs:
            self.recorded_pairs.append(NarrowPair.of(shape, pose, obstacle, obstacle_pose))
        return pair_distance(shape, pose, obstacle, obstacle_pose)

    def _narrow_los(self, k: int, index: int, on_robot: bool) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        if on_robot:
            other, pose = self._bodies[index].shape, self._body_poses[index]
        else:
            other, pose = self._obstacles[index], self._obstacle_pose(index)
        if self.record_pairs:
            self.recorded_pairs.append(NarrowPair.of(self._los_shapes[k], self._los_poses[k], other, pose))
        return pair_distance(self._los_shapes[k], self._los_poses[k], other, pose)

    def __repr__(self) -> str:
        return (f"{type(self).__name__}({self.chain.robot.name!r}, {len(self._bodies)} robot shapes, "
                f"{len(self.chain.links)} lines of sight, {len(self.world)} obstacles, collision={self.collision!r}, "
                f"influence={self.influence})")

