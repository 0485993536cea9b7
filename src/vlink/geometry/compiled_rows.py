r"""The close pairs' records the compiled engine builds from a placement (:mod:`vlink.geometry.placements`).

:class:`RowBuilder` turns the close pairs of an update into their rate rows and values
(:class:`~vlink.geometry.close_pairs.ClosePairs`), and their :class:`~vlink.Proximity`
records when first read. The velocity of a point H fixed on a joint's body is :math:`J_{lin} - [H]_\times J_{ang}`
over the columns of the joints that move it (``data.J``, the WORLD joint Jacobians that
``computeJointJacobians`` leaves, masked by the joint's support), so a pair's rate row is
:math:`v^T (J_H - J_P) = [v; H \times v]^T J - [v; P \times v]^T J'` (eq. 7): each pair's
six weights on plain floats, one product for every pair, plus the line of sight's range
column (the reference's ``reference_records.los_range_terms``, docs/design.md section 2).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from vlink.geometry.close_pairs import LINE_OF_SIGHT_PAIR, ROBOT_PAIR, ClosePairs, no_pairs
from vlink.geometry.proximity import PointJacobians, Proximity, made_proximity

if TYPE_CHECKING:  # placements imports this module's Found
    from vlink.geometry.placements import Placement

# A pair's (L, H, P, v), the points and the normal as float triples.
Found = tuple[float, Sequence[float], Sequence[float], Sequence[float]]
# A close pair: (link or None, body or link index, obstacle or robot-shape index, on the robot, found).
Close = tuple[int | None, int, int, bool, Found]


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

    def pairs(self, close: list[Close], placement: Placement, data: pin.Data) -> ClosePairs:
        """The close pairs, in order, as arrays now and :class:`Proximity` records when first read
        (:mod:`vlink.geometry.close_pairs`; ``data``: the placement's kinematics and Jacobians)."""
        if not close:
            return no_pairs(self.nv)
        count, nv, body_joints, link_joints = len(close), self.nv, self.body_joints, self.link_joints
        joints: list[int] = []
        others: list[int] = []
        links: list[int] = []
        # Flat lists of floats: numpy makes an array of them several times faster than of tuples.
        points: list[float] = []
        obstacle_points: list[float] = []
        normals: list[float] = []
        values: list[float] = []  # per pair: kind, distance, obstacle rate (the fraction after the kernel)
        velocities = self.velocities
        for k, i, j, robot, (distance, point, obstacle_point, normal) in close:
            points.extend(point)
            obstacle_points.extend(obstacle_point)
            normals.extend(normal)
            joints.append(body_joints[i] if k is None else link_joints[k])
            others.append(body_joints[j] if robot else -1)  # P's joint on a self-occlusion pair
            links.append(-1 if k is None else k)
            if robot:
                rate = 0.0
            else:  # -v^T P_dot, the obstacle's own velocity
                vx, vy, vz = normal
                wx, wy, wz = velocities[j]
                rate = -(vx * wx + vy * wy + vz * wz)
            values += (ROBOT_PAIR if k is None else LINE_OF_SIGHT_PAIR, distance, rate)
        # A copy: data.J is the kinematics' own buffer, and the point Jacobians are built later.
        world = data.J.copy()
        stacked = np.array(points + obstacle_points + normals).reshape(-1, 3)
        lines, radius = placement.lines, placement.radius
        terms = np.array([_link_terms(line, radius) for line in lines]) if lines else self._no_lines
        rows, coefficients, fractions = np.empty((count, nv)), np.empty(count), np.empty(count)
        self._kernels.rate_rows(stacked, np.array(joints), np.array(others), np.array(links), world, self.supports,
                                terms, radius, self._range_columns, rows, coefficients, fractions)
        return ClosePairs(rows, lambda: _table(values, fractions),
                          lambda: self._records(close, world, stacked, rows, values, coefficients, fractions, joints,
                                                others, lines))

    def _records(self, close: list[Close], world: np.ndarray, stacked: np.ndarray, rows: np.ndarray,
                 values: list[float], coefficients: np.ndarray, fractions: np.ndarray, joints: list[int],
                 others: list[int], lines: list[Any]) -> list[Proximity]:
        """:meth:`pairs`' records, from what it computed."""
        count, nv = len(close), self.nv
        proximities = []
        fraction: float | None
        for n, ((k, i, j, robot, (distance, point_body, point_obstacle, _)), coefficient, along) in enumerate(
                zip(close, coefficients.tolist(), fractions.tolist())):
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
                other = others[n]
                jacobians = PointJacobians(None, None, nv, world if joint else None, point_body, column,
                                           world if other else None, point_obstacle, self.supports[joint],
                                           self.supports[other])
            else:
                jacobians = PointJacobians(None, None, nv, world if joint else None, point_body, column, None, None,
                                           self.supports[joint])
            proximities.append(made_proximity("robot" if k is None else "line_of_sight", body, obstacle, k, distance,
                                              stacked[n], stacked[count + n], stacked[2 * count + n], rows[n],
                                              values[3 * n + 2], robot, fraction, jacobians))
        return proximities


def _table(values: list[float], fractions: np.ndarray) -> np.ndarray:
    """:attr:`ClosePairs.values`: per pair its kind, distance and obstacle rate (``values``), and its fraction."""
    count = fractions.size
    table = np.empty((count, 4))
    table[:, :3] = np.array(values).reshape(count, 3)
    table[:, 3] = fractions  # 0 for a robot pair (the kernel's)
    return table


def _link_terms(line: tuple[Any, ...], radius: float) -> tuple[float, ...]:
    """What the range terms read of one line of sight (``row_kernels.rate_rows``' ``line_terms``):
    ``(r, u, start, near, d near / d r)``."""
    r, _, (ax, ay, az), _, (sx, sy, sz), *_ = line
    near = min(radius, 0.5 * r)
    return r, ax, ay, az, sx, sy, sz, near, 0.5 if radius > 0.5 * r else 0.0
