r"""The compiled distance engine: every shape in one ``pin.GeometryModel``, pairs by ``pin.computeDistance``.

:class:`GeometryModelQuery` is a :class:`~vlink.geometry.distance_query.DistanceQuery`
(the same construction, placement, culls, exclusions, pair order and clearances) whose
narrow phase and Jacobians take the compiled path:

- the robot's shapes (on their joints), the obstacles (on the universe) and one
  line-of-sight capsule per virtual link (resized to the range each placement) are the
  geometry objects of one ``pin.GeometryModel``, with a collision pair for every
  robot x obstacle, line of sight x obstacle and line of sight x robot pair; a pair that
  passes the culls is one ``pin.computeDistance`` (Coal's own routine, with the request
  of the reference's first setting, so the same call), and falls back to the reference's
  looser settings only when its result fails the same checks;
- a world of many obstacles is culled in two stages: obstacles whose AABB is beyond the
  influence distance of the box around every robot shape and line of sight are not paired
  one by one (their gap to that box is a lower bound of every pair's distance, which is
  all the culls and the clearances' branch and bound need), so 1024 mostly-far obstacles
  cost about what 16 do;
- a close pair's rate row comes straight from its joint's Jacobian,
  :math:`v^T J_H = [v; r \times v]^T J_{joint}` (eq. 7, :math:`r = H - p_{joint}`), plus the
  line of sight's range column :math:`c\, v^T u` (the reference's
  ``_los_range_column``); the 3 x nv point Jacobians are built only when read
  (:class:`~vlink.geometry.proximity.PointJacobians`).

One refinement stays in Python: a *close* line-of-sight pair against a box or cylinder
takes its witness points from the closed form of :mod:`vlink.geometry.narrow_phase`. Coal's
GJK gives that pair's distance to ~1e-11 but its normal only to ~sqrt(tolerance x L)
(up to 1e-5 measured on random poses: a distance error of 1e-11 is second order in the
normal's), and the rate row of eq. 7 is made of the normal. Clearances and occlusion
tests read distances alone and stay compiled.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from vlink.geometry.distance_query import DistanceQuery
from vlink.geometry.narrow_phase import NarrowPair, checked, configure, pair_distance
from vlink.geometry.obstacles import World
from vlink.geometry.proximity import PointJacobians, Proximity
from vlink.geometry.shapes import ShapeInfo
from vlink.geometry.tolerances import DEFAULT_INFLUENCE, LWA
from vlink.model.virtual_link import Chain

# Close pairs the reference refines in closed form (a capsule against a box or cylinder).
_REFINED = frozenset({("capsule", "box"), ("capsule", "cylinder"), ("box", "capsule"), ("cylinder", "capsule")})
# Below this many obstacles the one-box stage of the cull costs more than it saves.
_FEW = 32
_Found = tuple[float, np.ndarray, np.ndarray, np.ndarray]
_Close = tuple[int | None, int, int, bool, _Found]


class GeometryModelQuery(DistanceQuery):
    r"""A :class:`~vlink.DistanceQuery` whose pairs are computed by Pinocchio and Coal in C++.

    The arguments, attributes, methods and results are :class:`~vlink.DistanceQuery`'s
    (the reference this engine is tested against: the same close pairs, distances to
    1e-9 and rate rows to 1e-8). :attr:`geometry_model` holds every shape.

    Attributes:
        geometry_model: The ``pin.GeometryModel``: the robot's shapes, then the obstacles,
            then one line-of-sight capsule per virtual link.
        geometry_data: Its ``pin.GeometryData`` (the last placement's ``oMg``).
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
        super().__init__(chain, world, collision, line_of_sight_radius, influence, exclude, robot_pairs,
                         line_of_sight_pairs, record_pairs)
        model = pin.GeometryModel()
        for body in self._bodies:
            model.addGeometryObject(pin.GeometryObject(f"robot/{body.shape.name}", body.joint, body.placement,
                                                       body.shape.geometry))
        for j, shape in enumerate(self._obstacles):
            pose = pin.SE3(self._obstacle_rotations[j], self._obstacle_positions[j])  # at t = 0
            model.addGeometryObject(pin.GeometryObject(f"obstacle/{shape.name}", 0, pose, shape.geometry))
        # The capsules are resized in place each placement (the pairs' Coal functors hold them).
        self._los_capsules = [coal.Capsule(self.line_of_sight_radius, 0.0) for _ in chain.links]
        for k, capsule in enumerate(self._los_capsules):
            model.addGeometryObject(pin.GeometryObject(f"line_of_sight/{self._los_names[k]}", self._los_joint[k],
                                                       pin.SE3.Identity(), capsule))
        bodies, obstacles, links = len(self._bodies), len(self._obstacles), len(chain.links)
        self._first_obstacle, self._first_los = bodies, bodies + obstacles
        # Pair indices: robot x obstacle (i, j) -> i m + j; line of sight x obstacle (k, j)
        # -> n m + k m + j; line of sight x robot (k, i) -> (n + l) m + k n + i.
        for i in range(bodies):
            for j in range(obstacles):
                model.addCollisionPair(pin.CollisionPair(i, bodies + j))
        for k in range(links):
            for j in range(obstacles):
                model.addCollisionPair(pin.CollisionPair(self._first_los + k, bodies + j))
        for k in range(links):
            for i in range(bodies):
                model.addCollisionPair(pin.CollisionPair(self._first_los + k, i))
        self.geometry_model = model
        self.geometry_data = model.createData()
        for request in self.geometry_data.distanceRequests:
            configure(request)
        self._moving = [j for j in range(obstacles) if np.any(self._obstacle_velocities[j] != 0.0)]
        self._synced: Any = None  # the placement (its body poses) geometry_data holds

    # -- placement ------------------------------------------------------------------
    def _sync(self) -> None:
        """Put the placement's poses in :attr:`geometry_data`: the reference's own (also when it
        restored the placement before the last), so both engines see the same shapes to the bit."""
        oMg = self.geometry_data.oMg
        for i, pose in enumerate(self._body_poses):
            oMg[i] = pose
        for j in self._moving if self._synced is not None else range(len(self._obstacles)):
            oMg[self._first_obstacle + j] = self._obstacle_pose(j)
        for k, (capsule, pose) in enumerate(zip(self._los_capsules, self._los_poses)):
            capsule.radius, capsule.halfLength = (float(value) for value in self._los_params[k])
            oMg[self._first_los + k] = pose
        self._synced = self._body_poses

    def _world_gaps(self, centers: np.ndarray, halves: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """AABB gaps as the reference's, but an obstacle beyond the influence distance of the
        box around every shape gets its gap to that box (a lower bound, one subtraction per obstacle)."""
        if len(self._obstacles) < _FEW or not len(centers):
            return super()._world_gaps(centers, halves)
        low, high = (centers - halves).min(axis=0), (centers + halves).max(axis=0)
        outside = np.maximum(np.abs(self._obstacle_centers - 0.5 * (low + high)) - 0.5 * (high - low)
                             - self._obstacle_halves, 0.0)
        bound = np.sqrt(np.einsum("ij,ij->i", outside, outside))
        near = bound < self.influence
        if near.all():
            return super()._world_gaps(centers, halves)
        gaps = np.empty((len(centers), len(self._obstacles)))
        gaps[:] = bound
        if near.any():
            index = np.flatnonzero(near)
            shown = np.abs(centers[:, None, :] - self._obstacle_centers[None, index, :]) - halves[:, None, :] \
                - self._obstacle_halves[None, index, :]
            np.maximum(shown, 0.0, out=shown)
            gaps[:, index] = np.sqrt(np.einsum("ijk,ijk->ij", shown, shown))
        return gaps[: len(self._bodies)], gaps[len(self._bodies):]

    # -- pairs ----------------------------------------------------------------------
    def _compiled(self, pair: int, a: ShapeInfo, pose_a: pin.SE3, b: ShapeInfo, pose_b: pin.SE3) -> _Found:
        """One pair by ``pin.computeDistance``; the reference's looser settings if its result fails the checks.

        A capsule against a box or cylinder takes the closed form instead (module docstring).
        """
        if (a.kind, b.kind) in _REFINED:
            return pair_distance(a, pose_a, b, pose_b)
        if self._body_poses is not self._synced:
            self._sync()
        try:
            result = pin.computeDistance(self.geometry_model, self.geometry_data, pair)
        except Exception:  # noqa: BLE001 - Coal raises its own types; the reference retries
            return pair_distance(a, pose_a, b, pose_b)
        found = checked(a, pose_a.rotation, pose_a.translation, b, pose_b.rotation, pose_b.translation,
                        result.min_distance, result)
        if found is None:
            return pair_distance(a, pose_a, b, pose_b)
        distance, point_a, point_b, normal = found
        return distance, point_a, point_b, -normal

    def _narrow_robot(self, i: int, j: int) -> _Found:
        shape, pose = self._bodies[i].shape, self._body_poses[i]
        obstacle, obstacle_pose = self._obstacles[j], self._obstacle_pose(j)
        if self.record_pairs:
            self.recorded_pairs.append(NarrowPair.of(shape, pose, obstacle, obstacle_pose))
        return self._compiled(i * len(self._obstacles) + j, shape, pose, obstacle, obstacle_pose)

    def _narrow_los(self, k: int, index: int, on_robot: bool) -> _Found:
        bodies, obstacles, links = len(self._bodies), len(self._obstacles), len(self.chain.links)
        if on_robot:
            other, pose = self._bodies[index].shape, self._body_poses[index]
            pair = (bodies + links) * obstacles + k * bodies + index
        else:
            other, pose = self._obstacles[index], self._obstacle_pose(index)
            pair = (bodies + k) * obstacles + index
        if self.record_pairs:
            self.recorded_pairs.append(NarrowPair.of(self._los_shapes[k], self._los_poses[k], other, pose))
        return self._compiled(pair, self._los_shapes[k], self._los_poses[k], other, pose)

    def _proximities(self, close: list[_Close]) -> list[Proximity]:
        """The :class:`Proximity` of every close pair, rate rows from the joint Jacobians (eq. 7)."""
        if not close:
            return []
        nv, count = self.model.nv, len(close)
        data, cache = self._data_step, self._jacobian_cache
        # One row of the stack per point: each pair's H, then P of the self-occlusion pairs.
        on_robot = [n for n, entry in enumerate(close) if entry[3]]
        joints = [self._bodies[i].joint if k is None else self._los_joint[k] for k, i, *_ in close]
        joints += [self._bodies[close[n][2]].joint for n in on_robot]
        points = np.array([found[1] for *_, found in close] + [close[n][4][2] for n in on_robot])
        normals = np.array([found[3] for *_, found in close])
        stacked = np.zeros((len(joints), 6, nv))
        origins = np.zeros((len(joints), 3))
        held: list[np.ndarray | None] = []
        for n, joint in enumerate(joints):
            jacobian = None
            if joint != 0:
                jacobian = cache.get(joint)
                if jacobian is None:
                    jacobian = cache[joint] = pin.getJointJacobian(self.model, data, joint, LWA)
                stacked[n] = jacobian
                origins[n] = data.oMi[joint].translation
            held.append(jacobian)
        # v^T (J_lin - [r]_x J_ang) = [v; r x v]^T J (eq. 7 without the 3 x nv products);
        # P's side of a self-occlusion pair enters with the opposite sign.
        offsets = points - origins
        signs = np.ones(len(joints))
        signs[count:] = -1.0
        v = np.vstack([normals, normals[on_robot]]) * signs[:, None]
        r = offsets
        moments = r[:, [1, 2, 0]] * v[:, [2, 0, 1]] - r[:, [2, 0, 1]] * v[:, [1, 2, 0]]
        weighted = np.einsum("pi,pij->pj", np.hstack([v, moments]), stacked)
        rows = weighted[:count]
        if on_robot:
            rows[on_robot] += weighted[count:]
        obstacle_of = {n: count + m for m, n in enumerate(on_robot)}
        proximities = []
        for n, (k, i, j, robot, (distance, point_body, point_obstacle, normal)) in enumerate(close):
            column, fraction = None, None
            if k is not None:
                coefficient, fraction = self._los_range_terms(k, point_body, normal)
                column = (self._los_range_v[k], coefficient * self._los_axes[k])
                rows[n, column[0]] += float(normal @ column[1])
            m = obstacle_of.get(n)
            rate = 0.0 if robot else -float(normal @ self._obstacle_velocities[j])
            if k is None:
                body, obstacle = self._bodies[i].shape.name, self._obstacles[j].name
            else:
                body = self._los_names[k]
                obstacle = self._bodies[j].shape.name if robot else self._obstacles[j].name
            jacobians = PointJacobians(nv=nv, joint_body=held[n], offset_body=offsets[n], range_column=column,
                                       joint_obstacle=None if m is None else held[m],
                                       offset_obstacle=None if m is None else offsets[m])
            proximities.append(Proximity("robot" if k is None else "line_of_sight", body, obstacle, k, distance,
                                         point_body, point_obstacle, normal, rows[n], rate, robot, fraction, jacobians))
        return proximities
