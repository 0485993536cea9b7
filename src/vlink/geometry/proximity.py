r"""One close pair of the distance engine: nearest points, distance, direction and their Jacobians."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
    jacobian: np.ndarray
    jacobian_obstacle: np.ndarray
    distance_rate_row: np.ndarray
    obstacle_rate: float
    obstacle_on_robot: bool = False
    fraction: float | None = None


# -- shapes -------------------------------------------------------------------------


