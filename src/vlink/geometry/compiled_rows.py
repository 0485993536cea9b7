r"""What the compiled engine keeps of one placement, and the close pairs' records it builds from it.

:class:`Placement` holds one placement of :class:`~vlink.GeometryModelQuery`: the robot's
shape poses read once from ``pin.GeometryData.oMg`` (stacked 4 x 4 arrays, which the closed
forms' kernels read as they are), the lines of sight, and the cull's gaps and spheres.

:class:`RowBuilder` turns the close pairs of an update into :class:`~vlink.Proximity`
records. The velocity of a point H fixed on a joint's body is :math:`J_{lin} - [H]_\times J_{ang}`
over the columns of the joints that move it (``data.J``, the WORLD joint Jacobians that
``computeJointJacobians`` leaves, masked by the joint's support), so a pair's rate row is
:math:`v^T (J_H - J_P) = [v; H \times v]^T J - [v; P \times v]^T J'` (eq. 7): each pair's
six weights on plain floats, one product for every pair, plus the line of sight's range
column (the reference's ``reference_records.los_range_terms``, docs/design.md section 2).
"""

from __future__ import annotations

import math

from collections.abc import Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from vlink.geometry.proximity import PointJacobians, Proximity, made_proximity

# A pair's (L, H, P, v), the points and the normal as float triples.
Found = tuple[float, Sequence[float], Sequence[float], Sequence[float]]
_EMPTY = np.zeros(0)
# A close pair: (link or None, body or link index, obstacle or robot-shape index, on the robot, found).
Close = tuple[int | None, int, int, bool, Found]


class Placement:
    """One placement's poses (stacked arrays, read once), the cull's gaps and
    sphere data, and the objects made from them when first asked for (``made``)."""

    __slots__ = ("t", "key", "radius", "poses", "lines", "centers", "axes", "half_lengths", "radii", "columns",
                 "gaps", "shown", "obstacle_centers", "obstacle_positions", "line_poses", "row_params", "obstacle_poses",
                 "made", "influence", "pairs", "found", "answers")

    t: float
    key: bytes  # the configuration's bytes
    radius: float  # the lines of sight's
    poses: np.ndarray  # the robot's shapes, 4 x 4 each
    # Per line of sight: (r, half-length, axis, centre, start, theta's pose).
    lines: list[tuple[Any, ...]]
    centers: np.ndarray  # rows of the cull (robot shapes, then lines of sight): AABB centres
    axes: np.ndarray  # rows: segment axes (0 for the robot's shapes)
    half_lengths: np.ndarray
    radii: np.ndarray  # rows x columns: the sums of their bounding radii
    columns: np.ndarray  # columns (obstacles, then robot shapes): AABB centres
    gaps: np.ndarray  # rows x columns, inf where no pair is
    shown: np.ndarray | None  # the columns that may hold a pair (a large world's near obstacles), None: all
    obstacle_centers: np.ndarray
    obstacle_positions: np.ndarray
    # The closed forms' poses (4 x 4 each, as vlink.geometry.closed_forms reads them): per line of
    # sight (its capsule's axis and centre) and per obstacle; and per row its shape's parameters.
    line_poses: np.ndarray
    row_params: list[tuple[float, ...]]
    obstacle_poses: np.ndarray
    made: dict[tuple[str, int], Any]
    influence: float  # the engine's when placed: a large world's shown columns depend on it
    # A small world's pairs (the matrix's, row-major): their AABB gaps, the offsets from the
    # row's AABB centre to the column's, and the sums of their bounding radii (set by the engine;
    # empty in a large world, whose pairs are those of `shown`).
    pairs: tuple[np.ndarray, np.ndarray, np.ndarray]
    # What the engine answered at this placement, for the next asker: each pair's (L, H, P, v) by
    # (row, column), and the clearances and occlusion tests by what was asked.
    found: dict[tuple[int, int], Found]
    answers: dict[tuple[Any, ...], Any]

    def __init__(self, t: float, key: bytes, radius: float, poses: np.ndarray, lines: list[tuple[Any, ...]],
                 centers: np.ndarray, axes: np.ndarray, half_lengths: np.ndarray, radii: np.ndarray,
                 columns: np.ndarray, gaps: np.ndarray, shown: np.ndarray | None, obstacle_centers: np.ndarray,
                 obstacle_positions: np.ndarray, line_poses: np.ndarray, row_params: list[tuple[float, ...]],
                 obstacle_poses: np.ndarray) -> None:
        self.t, self.key, self.radius, self.poses, self.lines = t, key, radius, poses, lines
        self.centers, self.axes, self.half_lengths, self.radii = centers, axes, half_lengths, radii
        self.columns, self.gaps, self.shown = columns, gaps, shown
        self.obstacle_centers, self.obstacle_positions = obstacle_centers, obstacle_positions
        self.line_poses, self.row_params, self.obstacle_poses = line_poses, row_params, obstacle_poses
        self.made = {}
        self.influence = math.inf  # set by the engine when it places (GeometryModelQuery.place)
        self.pairs = (_EMPTY, _EMPTY, _EMPTY)
        self.found, self.answers = {}, {}

    @property
    def at(self) -> tuple[float, float, bytes, float]:
        """What the placement depends on: ``(t, radius, key, influence)`` (placed again only when one changes)."""
        return self.t, self.radius, self.key, self.influence


class RowBuilder:
    """The :class:`Proximity` records of an update's close pairs (module docstring).

    Args:
        model: The chain's ``pin.Model``.
        body_joints, body_names: Per robot shape: its joint and its name.
        obstacle_names, obstacle_velocities: Per obstacle.
        link_joints, link_names, range_columns: Per virtual link: the theta joint, the link's
            name, and the range's index in v.
    """

    def __init__(self, model: pin.Model, body_joints: Sequence[int], body_names: Sequence[str],
                 obstacle_names: Sequence[str], obstacle_velocities: np.ndarray, link_joints: Sequence[int],
                 link_names: Sequence[str], range_columns: Sequence[int]) -> None:
        self.nv = int(model.nv)
        self.body_joints, self.body_names = list(body_joints), list(body_names)
        self.obstacle_names, self.velocities = list(obstacle_names), obstacle_velocities.tolist()
        self.link_joints, self.link_names, self.range_columns = list(link_joints), list(link_names), list(range_columns)
        # Per joint: 1 in the columns of v of the joints that move it (0 for the universe).
        self.supports = np.zeros((model.njoints, self.nv))
        for joint in range(1, model.njoints):
            for support in model.supports[joint]:
                if support:
                    index, width = model.joints[support].idx_v, model.joints[support].nv
                    self.supports[joint, index:index + width] = 1.0
        # The rate rows' kernel (imported here, not with the module: it imports numba, which
        # `import vlink` does not pay for), with the arrays it takes made once.
        from vlink.geometry import row_kernels

        self._kernels = row_kernels
        row_kernels.warm_up()
        self._range_columns = np.array(self.range_columns, dtype=np.intp)
        self._no_lines = np.zeros((0, 9))

    def records(self, close: list[Close], placement: Placement, data: pin.Data) -> list[Proximity]:
        """One :class:`Proximity` per close pair, in order (``data``: the placement's kinematics and Jacobians)."""
        if not close:
            return []
        count, nv, body_joints, link_joints = len(close), self.nv, self.body_joints, self.link_joints
        joints: list[int] = []
        others: list[int] = []
        links: list[int] = []
        # Flat lists of floats: numpy makes an array of them several times faster than of tuples.
        points: list[float] = []
        obstacle_points: list[float] = []
        normals: list[float] = []
        for k, i, j, robot, (_, point, obstacle_point, normal) in close:
            points.extend(point)
            obstacle_points.extend(obstacle_point)
            normals.extend(normal)
            joints.append(body_joints[i] if k is None else link_joints[k])
            others.append(body_joints[j] if robot else -1)  # P's joint on a self-occlusion pair
            links.append(-1 if k is None else k)
        # A copy: data.J is the kinematics' own buffer, and the point Jacobians are built later.
        world = data.J.copy()
        stacked = np.array(points + obstacle_points + normals).reshape(-1, 3)
        lines, radius = placement.lines, placement.radius
        terms = np.array([_link_terms(line, radius) for line in lines]) if lines else self._no_lines
        rows, coefficients, fractions = np.empty((count, nv)), np.empty(count), np.empty(count)
        self._kernels.rate_rows(stacked, np.array(joints), np.array(others), np.array(links), world, self.supports,
                                terms, radius, self._range_columns, rows, coefficients, fractions)
        proximities = []
        fraction: float | None
        for n, ((k, i, j, robot, (distance, point_body, point_obstacle, normal)), coefficient, along) in enumerate(
                zip(close, coefficients.tolist(), fractions.tolist())):
            vx, vy, vz = normal
            joint = joints[n]
            if k is None:
                body, obstacle, column, fraction = self.body_names[i], self.obstacle_names[j], None, None
            else:
                fraction = along
                body = self.link_names[k]
                obstacle = self.body_names[j] if robot else self.obstacle_names[j]
                ax, ay, az = lines[k][2]  # the line's axis u: dH/dr = c u
                column = (self.range_columns[k], (coefficient * ax, coefficient * ay, coefficient * az))
            if robot:
                rate, other = 0.0, others[n]
                jacobians = PointJacobians(None, None, nv, world if joint else None, point_body, column,
                                           world if other else None, point_obstacle, self.supports[joint],
                                           self.supports[other])
            else:
                wx, wy, wz = self.velocities[j]
                rate = -(vx * wx + vy * wy + vz * wz)
                jacobians = PointJacobians(None, None, nv, world if joint else None, point_body, column, None, None,
                                           self.supports[joint])
            proximities.append(made_proximity("robot" if k is None else "line_of_sight", body, obstacle, k, distance,
                                         stacked[n], stacked[count + n], stacked[2 * count + n], rows[n], rate, robot,
                                         fraction, jacobians))
        return proximities


def _link_terms(line: tuple[Any, ...], radius: float) -> tuple[float, ...]:
    """What the range terms read of one line of sight (``row_kernels.rate_rows``' ``line_terms``):
    ``(r, u, start, near, d near / d r)``."""
    r, _, (ax, ay, az), _, (sx, sy, sz), *_ = line
    near = min(radius, 0.5 * r)
    return r, ax, ay, az, sx, sy, sz, near, 0.5 if radius > 0.5 * r else 0.0
