r"""The close pairs' records the compiled engine builds from a placement (:mod:`vlink.geometry.placements`).

:class:`RowBuilder` turns the evaluated pairs of an update into its close pairs, in the
reference's order, with their rate rows and values (:class:`~vlink.geometry.close_pairs.ClosePairs`,
one call of :func:`vlink.geometry.row_kernels.gathered`), and their :class:`~vlink.Proximity`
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
# A pair's kind as row_kernels.gathered writes it (values[:, 0]).
_ROBOT, _LINE = float(ROBOT_PAIR), float(LINE_OF_SIGHT_PAIR)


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
        self._body_joints = np.array(self.body_joints, dtype=np.intp)
        self._link_joints = np.array(self.link_joints, dtype=np.intp)
        self._velocities = np.array(obstacle_velocities, dtype=float).reshape(len(self.obstacle_names), 3)

    def pairs(self, found: np.ndarray, pair_rows: np.ndarray, pair_columns: np.ndarray, kept: int, limit: float,
              bodies: int, obstacles: int, placement: Placement, data: pin.Data) -> ClosePairs:
        """The close pairs of an update, in order, as arrays now and :class:`Proximity` records when first read
        (:mod:`vlink.geometry.close_pairs`): of the ``kept`` pairs ``(pair_rows[i], pair_columns[i])`` (a robot
        shape or line of sight against an obstacle or robot shape) evaluated as ``found[i, 1:]`` = ``(L, H, P, v)``,
        those closer than ``limit`` (``row_kernels.gathered``: the order and every number in one call;
        ``data``: the placement's kinematics and Jacobians)."""
        nv = self.nv
        if not kept:
            return no_pairs(nv)
        # A copy: data.J is the kinematics' own buffer, and the point Jacobians are built later.
        world = data.J.copy()
        lines, radius = placement.lines, placement.radius
        terms = np.array([_link_terms(line, radius) for line in lines]) if lines else self._no_lines
        stacked, indices = np.empty((3 * kept, 3)), np.empty((kept, 6), dtype=np.intp)
        rows, values, coefficients = np.empty((kept, nv)), np.empty((kept, 4)), np.empty(kept)
        count = self._kernels.gathered(found, pair_rows, pair_columns, kept, limit, bodies, obstacles,
                                       self._body_joints, self._link_joints, self._velocities, _ROBOT, _LINE, world,
                                       self.supports, terms, radius, self._range_columns, stacked, indices, rows,
                                       values, coefficients)
        if not count:
            return no_pairs(nv)
        stacked, rows, values, coefficients = stacked[:3 * count], rows[:count], values[:count], coefficients[:count]
        return ClosePairs(rows, values, lambda: self._records(indices[:count].tolist(), world, stacked, rows, values,
                                                              coefficients, lines))

    def _records(self, indices: list[list[int]], world: np.ndarray, stacked: np.ndarray, rows: np.ndarray,
                 values: np.ndarray, coefficients: np.ndarray, lines: list[Any]) -> list[Proximity]:
        """:meth:`pairs`' records, from what it computed."""
        count, nv = len(indices), self.nv
        proximities = []
        fraction: float | None
        points = stacked.tolist()
        for n, ((k, i, j, robot, joint, other), (_, distance, rate, along), coefficient) in enumerate(
                zip(indices, values.tolist(), coefficients.tolist())):
            point_body, point_obstacle = points[n], points[count + n]
            if k < 0:
                body, obstacle, column, fraction = self.body_names[i], self.obstacle_names[j], None, None
            else:
                fraction = along
                body = self.link_names[k]
                obstacle = self.body_names[j] if robot else self.obstacle_names[j]
                ax, ay, az = lines[k][2]  # the line's axis u: dH/dr = c u
                column = (self.range_columns[k], (coefficient * ax, coefficient * ay, coefficient * az))
            if robot:
                jacobians = PointJacobians(None, None, nv, world if joint else None, point_body, column,
                                           world if other else None, point_obstacle, self.supports[joint],
                                           self.supports[other])
            else:
                jacobians = PointJacobians(None, None, nv, world if joint else None, point_body, column, None, None,
                                           self.supports[joint])
            proximities.append(made_proximity("robot" if k < 0 else "line_of_sight", body, obstacle,
                                              None if k < 0 else k, distance, stacked[n], stacked[count + n],
                                              stacked[2 * count + n], rows[n], rate, bool(robot), fraction, jacobians))
        return proximities


def _link_terms(line: tuple[Any, ...], radius: float) -> tuple[float, ...]:
    """What the range terms read of one line of sight (``row_kernels.rate_rows``' ``line_terms``):
    ``(r, u, start, near, d near / d r)``."""
    r, _, (ax, ay, az), _, (sx, sy, sz), *_ = line
    near = min(radius, 0.5 * r)
    return r, ax, ay, az, sx, sy, sz, near, 0.5 if radius > 0.5 * r else 0.0
