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
- a placement is one ``pin.updateGeometryPlacements``; the robot's shape poses are read
  once from ``oMg`` (:class:`~vlink.geometry.placements.Placement`), and the two culls
  (AABB gaps, then bounding spheres and segments) are one pass each over the pairs of a
  matrix of rows (robot shapes, lines of sight) and columns (obstacles, robot shapes): in a
  small world over the fixed list of its pairs (``ndarray.take``, no broadcast or fancy
  indexing: on arrays this small those cost more than the arithmetic);
- a close pair's rate row comes from the world-frame joint Jacobians,
  :math:`v^T J_H = [v; H \times v]^T J` (eq. 7, :class:`~vlink.geometry.compiled_rows.RowBuilder`),
  plus the line of sight's range column :math:`c\, v^T u` (the reference's
  ``reference_records.los_range_terms``); the 3 x nv point Jacobians are built only when read
  (:class:`~vlink.geometry.proximity.PointJacobians`).

One refinement is vlink's own: a capsule (a robot link's or a line of sight) against a box
or cylinder takes its witness points from a closed form, a compiled kernel of
:mod:`vlink.geometry.closed_forms` (``capsule_solid``, on the placement's 4 x 4 pose arrays). Against a cylinder Coal's GJK stops at its tolerance
on a curved support, so its normal is off by up to ~1e-3 (random poses, default request; a
distance error is second order in the normal's), and the rate row of eq. 7 is made of the
normal. Against a box GJK ends on the exact simplex (normals within 1e-14 of the closed form on
460 random poses), but the closed form costs less than the call and its read-back.
A capsule against a sphere, which Coal solves in closed form too, is solved by a kernel as well
(``capsule_sphere``): a few float operations cost less than one call.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from vlink.exceptions import CollisionError, InvalidInput, ModelMismatch
from vlink.geometry.close_pairs import ClosePairs
from vlink.geometry.compiled_rows import Found, RowBuilder
from vlink.geometry.distance_query import DistanceQuery
from vlink.geometry.narrow_phase import (
    COAL_CLOSED_FORMS,
    WITNESS_TOLERANCE,
    NarrowPair,
    branch_and_bound,
    checked,
    configure,
    pair_distance,
)
from vlink.geometry.obstacles import World
from vlink.geometry.placements import Placement, placed_at
from vlink.geometry.proximity import Proximity
from vlink.geometry.shapes import ShapeInfo
from vlink.geometry.tolerances import CULL_MARGIN, DEFAULT_INFLUENCE, REFINE_CONTACT
from vlink.model.virtual_link import Chain
from vlink.validation import all_finite, as_float

# Close pairs the reference refines in closed form (a capsule against a box or cylinder).
_REFINED = frozenset({("capsule", "box"), ("capsule", "cylinder"), ("box", "capsule"), ("cylinder", "capsule")})
# Pairs Coal solves in closed form that are cheaper as a kernel than one call (closed_forms.capsule_sphere).
_SPHERE = frozenset({("capsule", "sphere"), ("sphere", "capsule")})
# The planar link's capsule: theta about z, r along x, so the capsule's z is turned onto x.
_Z_ONTO_X = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])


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
        # The cull's matrix: rows are the robot's shapes, then the lines of sight; columns
        # the obstacles, then the robot's shapes. Robot x robot is never a pair; line of
        # sight x robot only where the camera's body and `exclude` allow it.
        blocked = np.full((bodies + links, obstacles + bodies), np.inf)
        blocked[:, :obstacles] = 0.0
        blocked[bodies:, obstacles:][self._los_mask] = 0.0
        self._blocked = blocked
        # The pairs of the matrix (row-major, the order np.nonzero gives): a small world's culls
        # run over this list of pairs, not over the matrix (fewer and cheaper numpy calls).
        # Contiguous (np.nonzero's are strided views): the culls' kernels take one array type.
        self._pair_rows, self._pair_columns = (np.ascontiguousarray(index) for index in np.nonzero(blocked == 0.0))
        self._pair_cells = self._pair_rows * (obstacles + bodies) + self._pair_columns
        self._column_halves = np.concatenate([self._obstacle_halves, np.zeros((bodies, 3))])
        self._body_columns = np.arange(obstacles, obstacles + bodies)
        # (the lines of sight's radius, the sums of the rows' and columns' bounding radii, and
        # those of the pairs)
        self._row_radii: tuple[float, np.ndarray, np.ndarray] = (math.nan, np.zeros((0, 0)), np.zeros(0))
        self._column_radii = np.concatenate([self._obstacle_radii, self._body_radii])
        self._centered = not np.any(self._body_aabb_centers)
        # Per row x column: 1 = the row is a capsule and the column a box or cylinder (the
        # closed form closed_forms.capsule_solid), 2 a sphere (capsule_sphere); negative
        # the other way round; 0 Coal.
        kinds = [body.shape.kind for body in self._bodies] + ["capsule"] * links
        others = [shape.kind for shape in self._obstacles] + [body.shape.kind for body in self._bodies]
        self._refine = [[(1 if (a, b) in _REFINED else 2 if (a, b) in _SPHERE else 0) * (1 if a == "capsule" else -1)
                         for b in others] for a in kinds]
        # The obstacles' poses, 4 x 4 each, as the closed forms read them (a moving obstacle's
        # translation is replaced at each placement).
        self._obstacle_poses = np.array([pin.SE3(self._obstacle_rotations[j], self._obstacle_positions[j]).homogeneous
                                         for j in range(obstacles)]).reshape(obstacles, 4, 4)
        self._obstacle_poses.setflags(write=False)  # every pose read-only: one array type for the kernels
        # The closed forms' kernels (imported here, not with the module: they import numba, which
        # `import vlink` does not pay for) and each row's and column's solid as they take it.
        from vlink.geometry import closed_forms

        self._closed_forms = closed_forms
        closed_forms.warm_up()
        from vlink.geometry import cull_kernels

        self._culls = cull_kernels
        # Each shape's capsule hull for the cull's third test (cull_kernels.near_pairs): the robot's
        # (half-length, radius) along their poses' z axes, the obstacles' (world axis, half-length, radius).
        self._body_hulls = np.array([cull_kernels.hull(body.shape.kind, body.shape.params, radius)
                                     for body, radius in zip(self._bodies, self._body_radii)]).reshape(bodies, 2)
        self._obstacle_hulls = np.array([(*self._obstacle_rotations[j][:, 2], *cull_kernels.hull(
            shape.kind, shape.params, self._obstacle_radii[j])) for j, shape in enumerate(self._obstacles)]).reshape(
            obstacles, 5)
        cull_kernels.warm_up()
        self._row_solids = [closed_forms.solid(kind, params) for kind, params in
                            zip(kinds, [body.shape.params for body in self._bodies] + [(0.0, 0.0)] * links)]
        self._column_solids = [closed_forms.solid(shape.kind, shape.params) for shape in self._obstacles] + \
            [closed_forms.solid(body.shape.kind, body.shape.params) for body in self._bodies]
        self._body_params = [body.shape.params for body in self._bodies]
        # The same as arrays, for every closed-form pair of an update in one call (closed_forms.closed_pairs):
        # the codes of _refine, the capsule rows' (radius, half-length), the solids (box flag 1 or 0).
        self._codes = _read_only(np.array(self._refine, dtype=np.int64).reshape(bodies + links, obstacles + bodies))
        self._row_capsules = _read_only(np.array([body.shape.params[:2] if body.shape.kind == "capsule" else (0.0, 0.0)
                                                  for body in self._bodies], dtype=float).reshape(bodies, 2))
        self._row_solid_array = _read_only(np.array(self._row_solids, dtype=float).reshape(bodies + links, 4))
        self._column_solid_array = _read_only(np.array(self._column_solids, dtype=float).reshape(obstacles + bodies,
                                                                                                   4))
        closed_forms.warm_up_pairs(self._codes, self._row_capsules, self._row_solid_array, self._column_solid_array)
        # Coal's answers for the robot shapes checked in one kernel (closed_forms.checked_pair): every robot
        # shape's and obstacle's kind and size, and per robot shape x obstacle whether Coal solves it in
        # closed form (its points then need no check).
        self._body_checks = _read_only(np.array([closed_forms.shape_row(body.shape.kind, body.shape.params)
                                                 for body in self._bodies]).reshape(bodies, 4))
        self._obstacle_checks = _read_only(np.array([closed_forms.shape_row(shape.kind, shape.params)
                                                     for shape in self._obstacles]).reshape(obstacles, 4))
        self._coal_closed = [[(body.shape.kind, shape.kind) in COAL_CLOSED_FORMS for shape in self._obstacles]
                             for body in self._bodies]
        if bodies and obstacles:
            closed_forms.warm_up_checks(self._body_checks, self._obstacle_poses)
        # The collision pair of each row x column (-1: none; the order of the loops above).
        self._pair_index = [[i * obstacles + j for j in range(obstacles)] + [-1] * bodies for i in range(bodies)]
        self._pair_index += [[(bodies + k) * obstacles + j for j in range(obstacles)]
                             + [(bodies + links) * obstacles + k * bodies + i for i in range(bodies)]
                             for k in range(links)]
        # What `checked` reads of a line of sight (its kind and size, kept up to date by _sync).
        self._los_checks = [ShapeInfo(name, capsule, "capsule", (self.line_of_sight_radius, 0.0), np.zeros(3),
                                      np.zeros(3)) for name, capsule in zip(self._los_names, self._los_capsules)]
        self._los_q = [int(link.q_indices[-1]) for link in chain.links]
        self._los_planar = [link.kind != "spatial" for link in chain.links]
        self._rows = RowBuilder(self.model, [body.joint for body in self._bodies], self.body_names,
                                [shape.name for shape in self._obstacles], self._obstacle_velocities, self._los_joint,
                                self._los_names, self._los_range_v)
        # What geometry_data holds: the placements whose robot poses, moving obstacles and lines
        # of sight (sizes and poses) are in oMg.
        self._held_robot: Any = None
        self._held_obstacles: Any = None
        self._held_lines: Any = None
        self._placement: Placement | None = None
        self._q_shape = (int(self.model.nq),)
        self._checked_data: pin.Data | None = None  # the last data given to place, checked
        self._before: Placement | None = None

    # -- placement ------------------------------------------------------------------
    def place(self, q: Any, t: float = 0.0, data: pin.Data | None = None, jacobians: bool = False) -> None:
        """:meth:`DistanceQuery.place`, with the robot's shapes placed by ``pin.updateGeometryPlacements``
        and every body's world AABB and bounding sphere from one stack of their poses."""
        current, before = self._placement, self._before
        # The q of the current placement again (the simulator's camera, log and controller place
        # one q up to four times a step): its bytes were checked when it was placed.
        # A read-only float vector that owns its memory (a State's q: it cannot change under the placement)
        # is kept as it is once finite; anything else is checked and copied.
        if not (type(q) is np.ndarray and q.dtype == np.float64 and q.shape == self._q_shape and (
                (current is not None and q.tobytes() == current.key)
                or (not q.flags.writeable and q.base is None and all_finite(q)))):
            q = self.chain.check_q(q)
        t = as_float("t", t)
        if data is not None and data is not self._checked_data:  # a Data's joint count is fixed: checked once
            if not isinstance(data, pin.Data) or len(data.oMi) != self.model.njoints:
                raise ModelMismatch(f"data does not belong to chain.model ({self.model.njoints} joints)")
            self._checked_data = data
        # Placed again at the same q, t and radius (the simulator's occlusion test, then its
        # log), or at the one before (the controller at the measured q between the two, the
        # reference's rule), only the kinematics the Jacobians come from are brought up to date.
        key, radius, influence = q.tobytes(), self.line_of_sight_radius, self.influence
        at = (t, radius, key, influence)
        same = current is not None and current.at == at
        if not same and current is not None:
            self._before = current
            if before is not None and before.at == at:
                self._apply(before)
                same = True
                self._data_step = None  # the kinematics at hand are of the other q
        self.t = t
        data = self._step_kinematics(q, data, jacobians, same)
        if same:
            return
        if data is None:
            raise CollisionError("the robot", "the world", "a placement without its forward kinematics (a bug)")
        placement = placed_at(self, q, t, key, data)
        placement.influence = influence
        self._apply(placement)
        # updateGeometryPlacements put this placement's robot poses in geometry_data, and
        # the lines of sight and the obstacles at their (moving: t = 0) placements.
        self._held_robot, self._held_obstacles, self._held_lines = placement, None, None
        self._placed = True

    def _apply(self, placement: Placement) -> None:
        """Make ``placement`` the current one (with the attributes the reference's methods read)."""
        self._placement, self.t, self._placed_radius = placement, placement.t, placement.radius
        self._obstacle_centers, self._obstacle_positions_t = placement.obstacle_centers, placement.obstacle_positions
        bodies, obstacles = len(self._bodies), len(self._obstacles)
        gaps = placement.gaps
        self._gap_robot, self._gap_los, self._gap_self = gaps[:bodies, :obstacles], gaps[bodies:, :obstacles], \
            gaps[bodies:, obstacles:]

    @property
    def _at(self) -> Placement:
        placement = self._placement
        if placement is None:
            raise InvalidInput("query state", "not placed", "a call to update(q) or place(q) first")
        return placement

    # -- the placement's objects, made when first asked for -----------------------------
    def _body_pose(self, i: int) -> pin.SE3:
        return pin.SE3(self._at.poses[i])

    def _los_pose(self, k: int) -> pin.SE3:
        placement = self._at
        made = placement.made
        if ("pose", k) not in made:
            joint = placement.lines[k][5]
            rotation = np.array([row[:3] for row in joint[:3]])
            if self._los_planar[k]:  # theta about z, r along x: the capsule's z turned onto x
                rotation = rotation @ _Z_ONTO_X
            made["pose", k] = pin.SE3(rotation, np.array(placement.lines[k][3]))
        pose: pin.SE3 = made["pose", k]
        return pose

    def _los_shape(self, k: int) -> ShapeInfo:
        placement = self._at
        made = placement.made
        if ("shape", k) not in made:
            radius, half = placement.radius, placement.lines[k][1]
            made["shape", k] = ShapeInfo(self._los_names[k], coal.Capsule(radius, 2.0 * half), "capsule",
                                         (radius, half), np.zeros(3), np.zeros(3))
        shape: ShapeInfo = made["shape", k]
        return shape

    # -- geometry_data and the pairs -----------------------------------------------------
    def _sync(self, row: int, column: int) -> None:
        """Put in :attr:`geometry_data` what a compiled pair of this placement reads, before the
        first pair that reads it: the robot's poses (already there unless the placement was
        restored from the one before), the moving obstacles' and the lines of sight's (resized to
        the range; a world whose line-of-sight pairs all take the closed forms never needs them)."""
        placement, oMg = self._at, self.geometry_data.oMg
        bodies, obstacles = len(self._bodies), len(self._obstacles)
        if (row < bodies or column >= obstacles) and self._held_robot is not placement:
            for i in range(bodies):
                oMg[i] = pin.SE3(placement.poses[i])
            self._held_robot = placement
        if column < obstacles and self._held_obstacles is not placement:
            for j in self._moving:
                oMg[self._first_obstacle + j] = self._obstacle_pose(j)
            self._held_obstacles = placement
        if row >= bodies and self._held_lines is not placement:
            for k, capsule in enumerate(self._los_capsules):
                capsule.radius, capsule.halfLength = placement.radius, placement.lines[k][1]
                self._los_checks[k].params = (placement.radius, placement.lines[k][1])
                oMg[self._first_los + k] = self._los_pose(k)
            self._held_lines = placement

    def _shape(self, index: int, row: bool) -> tuple[ShapeInfo, pin.SE3]:
        """A row's or column's shape (a fresh one for a line of sight, as the reference's) and pose."""
        bodies, obstacles = len(self._bodies), len(self._obstacles)
        if row and index >= bodies:
            return self._los_shape(index - bodies), self._los_pose(index - bodies)
        if not row and index < obstacles:
            return self._obstacles[index], self._obstacle_pose(index)
        i = index if row else index - obstacles
        return self._bodies[i].shape, self._body_pose(i)

    def _pair(self, row: int, column: int) -> Found:
        """``(L, H, P, v)`` of one pair of the cull's matrix, H on the row's shape, v from P to H.

        Evaluated once per placement (a pair depends on the placement alone): the camera's
        occlusion test, the update and the log's clearances ask for the same pairs in a step.
        While recording, every ask is an evaluation and a record, as in the reference.
        """
        if self.record_pairs:
            self.recorded_pairs.append(NarrowPair.of(*self._shape(row, True), *self._shape(column, False)))
            return self._evaluate(row, column)
        found = self._at.found
        result = found.get((row, column))
        if result is None:
            result = found[row, column] = self._evaluate(row, column)
        return result

    def _evaluate(self, row: int, column: int) -> Found:
        """One pair's narrow phase: a capsule against a box or cylinder takes the closed form (module
        docstring), every other pair ``pin.computeDistance``; the reference's when either fails."""
        bodies, obstacles, placement = len(self._bodies), len(self._obstacles), self._at
        refine = self._refine[row][column]
        if refine:
            # The poses as 4 x 4 arrays, straight to the kernels (closed_forms; a minimiser on a
            # cylinder's side in closed form, which the reference leaves to the search).
            closed = self._closed_forms
            row_pose = placement.line_poses[row - bodies] if row >= bodies else placement.poses[row]
            column_pose = placement.obstacle_poses[column] if column < obstacles else placement.poses[column - obstacles]
            if refine > 0:  # the row is the capsule
                radius, half = placement.row_params[row]
                box, p0, p1, p2 = self._column_solids[column]
                found = closed.capsule_solid(radius, half, row_pose, box, p0, p1, p2, column_pose, True,
                                             REFINE_CONTACT) if refine == 1 else \
                    closed.capsule_sphere(radius, half, row_pose, p0, column_pose, REFINE_CONTACT)
                if found[0]:
                    return found[1], found[2:5], found[5:8], found[8:11]
            else:
                radius, half = self._column_solids[column][1:3]  # the column is a capsule: (radius, half-length)
                box, p0, p1, p2 = self._row_solids[row]
                found = closed.capsule_solid(radius, half, column_pose, box, p0, p1, p2, row_pose, True,
                                             REFINE_CONTACT) if refine == -1 else \
                    closed.capsule_sphere(radius, half, column_pose, p0, row_pose, REFINE_CONTACT)
                if found[0]:
                    return found[1], found[5:8], found[2:5], (-found[8], -found[9], -found[10])
            return self._reference_pair(row, column)
        self._sync(row, column)
        if row < bodies:  # a robot shape against an obstacle (never another robot shape: _pair_index)
            try:
                result = pin.computeDistance(self.geometry_model, self.geometry_data, self._pair_index[row][column])
            except Exception:  # noqa: BLE001 - Coal raises its own types; the reference retries
                return self._reference_pair(row, column)
            # narrow_phase.checked's checks in one kernel, on the placement's poses (closed_forms.checked_pair).
            found = self._closed_forms.checked_pair(result.min_distance, result.getNearestPoint1(),
                                                    result.getNearestPoint2(), result.normal, self._body_checks, row,
                                                    placement.poses, row, self._obstacle_checks, column,
                                                    placement.obstacle_poses, column,
                                                    self._coal_closed[row][column], WITNESS_TOLERANCE)
            if not found[0]:
                return self._reference_pair(row, column)
            return found[1], found[2:5], found[5:8], found[8:11]
        # A line of sight (its pose is not a full 4 x 4 in the placement): narrow_phase.checked.
        pose = self._los_pose(row - bodies)
        a, rotation_a, translation_a = self._los_checks[row - bodies], pose.rotation, pose.translation
        if column < obstacles:
            b, rotation_b, translation_b = self._obstacles[column], self._obstacle_rotations[column], \
                self._obstacle_positions_t[column]
        else:
            i = column - obstacles
            b, rotation_b, translation_b = self._bodies[i].shape, placement.poses[i, :3, :3], \
                placement.poses[i, :3, 3]
        try:
            result = pin.computeDistance(self.geometry_model, self.geometry_data, self._pair_index[row][column])
        except Exception:  # noqa: BLE001 - Coal raises its own types; the reference retries
            return self._reference_pair(row, column)
        checks = checked(a, rotation_a, translation_a, b, rotation_b, translation_b, result.min_distance, result)
        if checks is None:
            return self._reference_pair(row, column)
        distance, point_a, point_b, normal = checks
        return distance, point_a.tolist(), point_b.tolist(), (-normal).tolist()

    def _reference_pair(self, row: int, column: int) -> Found:
        """The reference's narrow phase (Coal's looser settings; Coal's signed depth in contact)."""
        distance, point_a, point_b, normal = pair_distance(*self._shape(row, True), *self._shape(column, False))
        return distance, point_a.tolist(), point_b.tolist(), normal.tolist()

    def _narrow_robot(self, i: int, j: int) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        return _arrays(self._pair(i, j))

    def _narrow_los(self, k: int, index: int, on_robot: bool) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        return _arrays(self._pair(len(self._bodies) + k, len(self._obstacles) + index if on_robot else index))

    # -- clearances: the reference's, each answered once per placement --------------------
    def line_of_sight_clearance(self, link: int | str = 0, obstacles: bool = True, robot: bool = True) -> float:
        self._require_placed()
        key = ("line_of_sight", self._link_index(link), bool(obstacles), bool(robot))
        return self._answer(key, lambda: super(GeometryModelQuery, self).line_of_sight_clearance(link, obstacles, robot))

    def robot_clearance(self) -> float:
        """:meth:`DistanceQuery.robot_clearance`: its branch and bound, on the pairs' distances alone.

        In a small world each pair's bound is also the gap of the robot shape's bounding sphere to
        the obstacle's AABB (less :data:`CULL_MARGIN` for round-off), tighter for slanted links: the
        same minimum (every pair left out has a distance above it) from about half the pairs.
        """
        self._require_placed()
        count = max(len(self._obstacles), 1)
        return self._answer(("robot",), lambda: branch_and_bound(
            self._robot_bounds(), lambda index: self._pair(index // count, index % count)[0]))

    def _robot_bounds(self) -> np.ndarray:
        """Lower bounds of the robot x obstacle pairs' distances, flat (robot_clearance's)."""
        bounds = self._gap_robot.ravel()
        placement, bodies = self._at, len(self._bodies)
        if placement.shown is None and bodies and self._obstacles:
            outside = np.abs(placement.obstacle_centers[None, :, :] - placement.centers[:bodies, None, :])
            outside -= self._obstacle_halves[None, :, :]
            np.maximum(outside, 0.0, out=outside)
            spheres = np.sqrt(np.einsum("ijk,ijk->ij", outside, outside)) - (self._body_radii + CULL_MARGIN)[:, None]
            bounds = np.maximum(bounds, spheres.ravel())
        return bounds

    def is_occluded(self, link: int | str | None = None) -> bool:
        self._require_placed()
        key = ("occluded", None if link is None else self._link_index(link))
        return self._answer(key, lambda: super(GeometryModelQuery, self).is_occluded(link))

    def _answer(self, key: tuple[Any, ...], compute: Any) -> Any:
        """A clearance or occlusion test of this placement: computed once (each time while recording)."""
        if self.record_pairs:
            return compute()
        answers = self._at.answers
        if key not in answers:
            answers[key] = compute()
        return answers[key]

    # -- update ---------------------------------------------------------------------
    def update(self, q: Any, t: float = 0.0, data: pin.Data | None = None) -> tuple[Proximity, ...]:
        """:meth:`DistanceQuery.update`: the same pairs, in the same order."""
        self.refresh(q, t, data)
        return self.proximities

    @property
    def proximities(self) -> tuple[Proximity, ...]:
        """The close pairs of the last update (their records made when first read: :meth:`refresh`)."""
        pairs = self._close_pairs
        return self._given_pairs if pairs is None else pairs.records()

    @proximities.setter
    def proximities(self, records: tuple[Proximity, ...]) -> None:
        self._close_pairs: ClosePairs | None = None
        self._given_pairs = tuple(records)

    def refresh(self, q: Any, t: float = 0.0, data: pin.Data | None = None) -> ClosePairs:
        """:meth:`update` but for the records: the close pairs' rate rows and values as arrays, their
        :class:`Proximity` records made when :attr:`proximities` (or the answer's ``records()``) is
        first read (:mod:`vlink.geometry.close_pairs`: a control step's compiled assembly reads the arrays)."""
        self.place(q, t, data, jacobians=True)
        limit, bodies, obstacles, placement = self.influence, len(self._bodies), len(self._obstacles), self._at
        first = 0 if self.robot_pairs else bodies
        last = len(placement.centers) if self.line_of_sight_pairs else bodies
        # The reference's second cull, by bounding spheres, then by capsule hulls (cull_kernels.near_pairs): in a small
        # world over the matrix's pairs in its row-major order, in a large one over the pairs of the
        # columns shown (the far obstacles' gaps are at least the influence distance).
        if placement.shown is None:
            pair_gaps, offsets, radii = placement.pairs
            pair_rows, pair_columns = self._pair_rows, self._pair_columns
        else:
            pair_rows, pair_columns = np.nonzero(placement.gaps[first:last, placement.shown] < limit)
            pair_columns = placement.shown[pair_columns]
            pair_rows = pair_rows + first  # (a contiguous copy, as the kernel takes it)
            pair_gaps = placement.gaps[pair_rows, pair_columns]
            offsets = placement.columns[pair_columns] - placement.centers[pair_rows]
            radii = placement.radii[pair_rows, pair_columns]
        rows, columns = np.empty(len(pair_rows), dtype=np.intp), np.empty(len(pair_rows), dtype=np.intp)
        kept = self._culls.near_pairs(pair_gaps, offsets, radii, pair_rows, pair_columns, placement.axes,
                                      placement.half_lengths, limit, CULL_MARGIN, first, last, obstacles,
                                      len(self.chain.links) > 1, placement.poses, self._body_hulls,
                                      self._obstacle_hulls, placement.radius, rows, columns)
        # Every closed-form pair in one call (each as _evaluate gives it); the others, and those in
        # contact, pair by pair (_pair: Coal). While recording, every pair is asked for (the reference's).
        # found[i] = (1, L, H, P, v): its answers kept for the placement's other askers too (_pair's).
        found = np.empty((kept, 11))
        if kept:
            if not self.record_pairs:
                self._closed_forms.closed_pairs(rows, columns, kept, self._codes, bodies, obstacles, placement.poses,
                                                placement.line_poses, placement.obstacle_poses, self._row_capsules,
                                                placement.radius, placement.half_lengths, self._row_solid_array,
                                                self._column_solid_array, REFINE_CONTACT, found)
            else:
                found[:, 0] = 0.0
            evaluated = placement.found
            for i, (row, column, answer) in enumerate(zip(rows[:kept].tolist(), columns[:kept].tolist(),
                                                          found.tolist())):
                if answer[0]:
                    evaluated[row, column] = (answer[1], answer[2:5], answer[5:8], answer[8:11])
                else:
                    distance, point, other, normal = self._pair(row, column)
                    found[i, 1:] = [distance, *point, *other, *normal]
        # The close pairs, the robot's then the lines of sight's, each by distance (a stable sort: the
        # reference's order), their rows and values in one call (RowBuilder.pairs).
        pairs = self._close_pairs = self._rows.pairs(found, rows, columns, kept, limit, bodies, obstacles, placement,
                                                     self._data_step)
        return pairs


def _read_only(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)  # one array type for the kernels
    return array


def _arrays(found: Found) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    distance, point_a, point_b, normal = found
    return distance, np.array(point_a), np.array(point_b), np.array(normal)
