r"""One close pair of the distance engine: nearest points, distance, direction and their Jacobians."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vlink.exceptions import InvalidInput


class PointJacobians:
    r""":math:`J_H` and :math:`J_P` (3 x nv each) of one pair, given or computed on first use.

    The compiled engine forms a pair's rate row straight from the joint Jacobians,
    :math:`v^T J_H = [v; r \times v]^T J_{joint}` (eq. 7 with :math:`J_H = J_{lin} - [r]_\times J_{ang}`),
    and keeps what the full point Jacobians are made of for the few consumers that read
    them (the force form of eq. 6, tests): they are built here the first time they are asked for.

    Args:
        body: :math:`J_H`, or ``None`` to build it from ``joint_body`` (6 x nv; ``None`` for the
            universe) and ``offset_body`` (:math:`r`, from the point the Jacobian's linear part is
            the velocity of: the joint's origin for LOCAL_WORLD_ALIGNED, the world's for WORLD),
            over the columns where ``support_body`` is 1 (all if ``None``: the joints that move
            the point), plus ``range_column`` (``(index, dH/dr)``: the line of sight's range
            column, eq. 7's extra term).
        obstacle: :math:`J_P`, or ``None`` to build it likewise (zeros when ``joint_obstacle`` is None).
    """

    __slots__ = ("_body", "_obstacle", "_parts")

    def __init__(self, body: np.ndarray | None = None, obstacle: np.ndarray | None = None, nv: int = 0,
                 joint_body: np.ndarray | None = None, offset_body: Sequence[float] | None = None,
                 range_column: tuple[int, Sequence[float]] | None = None, joint_obstacle: np.ndarray | None = None,
                 offset_obstacle: Sequence[float] | None = None, support_body: np.ndarray | None = None,
                 support_obstacle: np.ndarray | None = None) -> None:
        self._body, self._obstacle = body, obstacle
        self._parts: tuple[Any, ...] = (nv, joint_body, offset_body, range_column, joint_obstacle, offset_obstacle,
                                        support_body, support_obstacle)

    @staticmethod
    def _point(nv: int, joint: np.ndarray | None, offset: Sequence[float] | None,
               support: np.ndarray | None) -> np.ndarray:
        if joint is None or offset is None:
            if nv == 0:  # made with nothing to build them from (a Proximity given no point_jacobians)
                raise InvalidInput("point_jacobians", "none given", "the pair's Jacobians, or nv and the joint "
                                   "Jacobians to build them from (the distance engines give them)")
            return np.zeros((3, nv))
        # J_lin - [r]_x J_ang (eq. 7).
        x, y, z = (float(c) for c in offset)
        jacobian = joint[:3] - np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]]) @ joint[3:]
        return jacobian if support is None else jacobian * support

    @property
    def body(self) -> np.ndarray:
        if self._body is None:
            nv, joint, offset, column, _, _, support, _ = self._parts
            jacobian = self._point(nv, joint, offset, support)
            if column is not None:
                jacobian[:, column[0]] += column[1]
            self._body = jacobian
        return self._body

    @property
    def obstacle(self) -> np.ndarray:
        if self._obstacle is None:
            nv, _, _, _, joint, offset, _, support = self._parts
            self._obstacle = self._point(nv, joint, offset, support)
        return self._obstacle


@dataclass(frozen=True, eq=False, slots=True)
class Proximity:
    r"""One close pair of a :class:`DistanceQuery` at one update.

    Attributes:
        kind: ``"robot"`` (a robot geometry) or ``"line_of_sight"`` (a virtual link's
            line-of-sight capsule).
        body: The robot geometry's name, or the virtual link's name.
        obstacle: The world obstacle's name, or the robot geometry's name when
            ``obstacle_on_robot``.
        link: Index of the virtual link for the line of sight, ``None`` for robot pairs.
        distance: :math:`L` [m], signed: negative when the shapes overlap.
        point_body: :math:`H` in the world [m], on the body.
        point_obstacle: :math:`P` in the world [m], on the obstacle.
        normal: :math:`v = (H - P) / L`, unit, pointing from the obstacle to the body.
        jacobian: :math:`J_H` (eq. 7), 3 x nv: linear velocity of the material point
            :math:`H` of the body, LOCAL_WORLD_ALIGNED. For the line of sight, the
            point fixed on the link after the last angle, but for the range column
            :math:`\partial H / \partial r = \lambda u` (``u`` the segment's axis,
            :math:`\lambda` the place of H's segment point between the segment's
            start, 0, and the target, 1), so that :math:`v^T J_H` is :math:`dL/d\Phi`
            also where the nearest point is the target's end (there
            :math:`dL/dr = v^T u`; inside the segment :math:`v \perp u`).
        jacobian_obstacle: :math:`J_P`, 3 x nv, of the material point :math:`P` when
            the obstacle is a robot link; zeros for world obstacles.
        (Both are properties over ``point_jacobians``, a :class:`PointJacobians`: the
        compiled engine builds them only when read.)
        distance_rate_row: :math:`v^T (J_H - J_P)`, shape (nv,).
        obstacle_rate: :math:`-v^T \dot P` [m/s] from the obstacle's own velocity;
            :math:`\dot L = ` ``distance_rate_row @ Phi_dot + obstacle_rate``.
        obstacle_on_robot: True when the obstacle is one of the robot's links.
        fraction: Line of sight only: where :math:`H` lies between the camera (0)
            and the target (1), by projection on the segment; ``None`` otherwise.
    """

    kind: str
    body: str
    obstacle: str
    link: int | None
    distance: float
    point_body: np.ndarray
    point_obstacle: np.ndarray
    normal: np.ndarray
    distance_rate_row: np.ndarray
    obstacle_rate: float
    obstacle_on_robot: bool = False
    fraction: float | None = None
    point_jacobians: PointJacobians = field(default_factory=PointJacobians, repr=False)

    @property
    def jacobian(self) -> np.ndarray:
        r""":math:`J_H` (3 x nv; built on first access by the compiled engine)."""
        return self.point_jacobians.body

    @property
    def jacobian_obstacle(self) -> np.ndarray:
        r""":math:`J_P` (3 x nv; zeros for world obstacles)."""
        return self.point_jacobians.obstacle


def _proximity_maker():
    """:func:`made_proximity`: a :class:`Proximity` filled through its slots' own descriptors."""
    new = object.__new__
    (kind, body, obstacle, link, distance, point_body, point_obstacle, normal, distance_rate_row, obstacle_rate,
     obstacle_on_robot, fraction, point_jacobians) = (Proximity.__dict__[name].__set__ for name in (
        "kind", "body", "obstacle", "link", "distance", "point_body", "point_obstacle", "normal",
        "distance_rate_row", "obstacle_rate", "obstacle_on_robot", "fraction", "point_jacobians"))

    def made_proximity(kind_: str, body_: str, obstacle_: str, link_: int | None, distance_: float,
                       point_body_: np.ndarray, point_obstacle_: np.ndarray, normal_: np.ndarray,
                       distance_rate_row_: np.ndarray, obstacle_rate_: float, obstacle_on_robot_: bool,
                       fraction_: float | None, point_jacobians_: PointJacobians) -> Proximity:
        """``Proximity(...)`` with every field given, at half its cost (a frozen dataclass's ``__init__``
        goes through ``object.__setattr__`` per field): the distance engine makes one per close pair
        and step. The fields must be what ``Proximity`` takes; nothing is checked."""
        record = new(Proximity)
        kind(record, kind_)
        body(record, body_)
        obstacle(record, obstacle_)
        link(record, link_)
        distance(record, distance_)
        point_body(record, point_body_)
        point_obstacle(record, point_obstacle_)
        normal(record, normal_)
        distance_rate_row(record, distance_rate_row_)
        obstacle_rate(record, obstacle_rate_)
        obstacle_on_robot(record, obstacle_on_robot_)
        fraction(record, fraction_)
        point_jacobians(record, point_jacobians_)
        return record

    return made_proximity


made_proximity = _proximity_maker()


# -- shapes -------------------------------------------------------------------------


