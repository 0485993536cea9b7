r"""The reference engine's records: each close pair's :class:`Proximity`, its point Jacobians and rate row.

What :class:`~vlink.geometry.DistanceQuery.update` makes of its close pairs, in numpy: the points'
linear Jacobians :math:`J_H = J_{lin} - [H - p_j]_\times J_{ang}` (eq. 7) over the joint Jacobians,
a line of sight's range column (how its segment's point moves with the range), and the rate row
:math:`v^T (J_H - J_P)`. The compiled engine's counterpart is :mod:`vlink.geometry.compiled_rows`
(its rate rows straight from the joint Jacobians, :mod:`vlink.geometry.row_kernels`), held to these.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from vlink.geometry.narrow_phase import skew
from vlink.geometry.proximity import PointJacobians, Proximity
from vlink.geometry.tolerances import LEVI_CIVITA, LWA

if TYPE_CHECKING:  # distance_query imports this module
    from vlink.geometry.distance_query import DistanceQuery


def stacked_point_jacobians(query: DistanceQuery, joints: list[int], points: np.ndarray) -> np.ndarray:
    r"""Linear Jacobians (LOCAL_WORLD_ALIGNED) of points fixed on joints' bodies, stacked (n x 3 x nv).

    The same as :func:`point_jacobian` per point, :math:`J_H = J_{lin} - [H - p_j]_\times J_{ang}`
    (eq. 7), with one ``getJointJacobian`` per distinct joint and the cross
    products of the whole stack in one ``einsum`` (joint 0, the universe, gives zeros).
    """
    count = len(joints)
    stacked = np.zeros((count, 6, query.model.nv))
    origins = np.zeros((count, 3))
    data, cache = query._data_step, query._jacobian_cache
    for n, joint in enumerate(joints):
        if joint != 0:
            jacobian = cache.get(joint)
            if jacobian is None:
                jacobian = cache[joint] = pin.getJointJacobian(query.model, data, joint, LWA)
            stacked[n] = jacobian
            origins[n] = data.oMi[joint].translation
    # [w]_x J_ang = w x (each column of J_ang): eps_ijk w_j a_kc.
    return stacked[:, :3] - np.einsum("ijk,pj,pkc->pic", LEVI_CIVITA, points - origins, stacked[:, 3:])


def proximities(
    query: DistanceQuery, close: list[tuple[int | None, int, int, bool, tuple[float, np.ndarray, np.ndarray, np.ndarray]]]
) -> list[Proximity]:
    """The :class:`Proximity` of every close pair, Jacobians computed for all of them at once."""
    if not close:
        return []
    count = len(close)
    joints = [query._bodies[i].joint if k is None else query._los_joint[k] for k, i, _, _, _ in close]
    points = [found[1] for *_, found in close]
    # The robot-side points of self-occlusion pairs go in the same stack.
    on_robot = [n for n, entry in enumerate(close) if entry[3]]
    joints += [query._bodies[close[n][2]].joint for n in on_robot]
    points += [close[n][4][2] for n in on_robot]
    stacked = stacked_point_jacobians(query, joints, np.array(points))
    jacobians = stacked[:count]
    fractions: list[float | None] = [None] * count
    for n, (k, *_, found) in enumerate(close):
        if k is not None:
            fractions[n] = los_range_column(query, k, found[1], found[3], jacobians[n])
    jacobians_obstacle = np.zeros_like(jacobians)
    if on_robot:
        jacobians_obstacle[on_robot] = stacked[count:]
    normals = np.array([found[3] for *_, found in close])
    rate_rows = np.einsum("pi,pij->pj", normals, jacobians - jacobians_obstacle)
    proximities = []
    for n, (k, i, j, robot, (distance, point_body, point_obstacle, normal)) in enumerate(close):
        rate = 0.0 if robot else -float(normal @ query._obstacle_velocities[j])
        fraction = fractions[n]
        if k is None:
            body, obstacle = query._bodies[i].shape.name, query._obstacles[j].name
        else:
            body = query._los_names[k]
            obstacle = query._bodies[j].shape.name if robot else query._obstacles[j].name
        proximities.append(
            Proximity(
                "robot" if k is None else "line_of_sight", body, obstacle, k, distance, point_body,
                point_obstacle, normal, rate_rows[n], rate, robot, fraction,
                PointJacobians(jacobians[n], jacobians_obstacle[n]),
            )
        )
    return proximities


def los_range_column(query: DistanceQuery, k: int, point: np.ndarray, normal: np.ndarray, jacobian: np.ndarray) -> float:
    r"""Put :math:`\partial H / \partial r` in the range column of a line-of-sight point's
    Jacobian (in place; the rest is the material point's, fixed after the last angle);
    return the fraction of the way to the target (0 at the camera, 1 at the target).

    The segment runs from ``near`` to ``r`` along the axis ``u`` (``near`` =
    ``min(radius, r / 2)``). Its point at the fixed parameter ``lambda`` moves with the
    range by ``((1 - lambda) d near/dr + lambda) u``: at the target's end
    (``lambda = 1``) the nearest point moves with the target (``dL/dr = v^T u``); inside
    the segment ``v`` is normal to ``u`` and the column adds nothing to ``v^T J_H``
    (the envelope theorem: the nearest point's own sliding along the segment does not
    change ``L`` to first order). ``lambda`` is that of the segment's point under ``H``
    (``H - radius v``: on a cap, ``H`` itself projects inside the segment).
    """
    coefficient, fraction = los_range_terms(query, k, point, normal)
    jacobian[:, query._los_range_v[k]] += coefficient * query._los_axes[k]
    return fraction


def los_range_terms(query: DistanceQuery, k: int, point: np.ndarray, normal: np.ndarray) -> tuple[float, float]:
    """``(c, fraction)`` of :func:`los_range_column`: ``dH/dr = c u`` and the fraction along the segment."""
    r, axis, start = query._los_ranges[k], query._los_axes[k], query._los_starts[k]
    if r <= 0.0:
        return 0.0, 0.0
    along = float((point - start) @ axis)
    radius = query.line_of_sight_radius
    near = min(radius, 0.5 * r)
    on_segment = float((point - radius * normal - start) @ axis)
    parameter = min(max((on_segment - near) / (r - near), 0.0), 1.0) if r > near else 1.0
    d_near = 0.5 if radius > 0.5 * r else 0.0
    return (1.0 - parameter) * d_near + parameter, min(max(along / r, 0.0), 1.0)


def point_jacobian(query: DistanceQuery, joint: int, point: np.ndarray) -> np.ndarray:
    """Linear Jacobian (LOCAL_WORLD_ALIGNED) of the point ``point`` fixed on joint ``joint``'s body.

    One point at a time: the reference that :func:`stacked_point_jacobians` is tested against.
    """
    if joint == 0:
        return np.zeros((3, query.model.nv))
    if joint not in query._jacobian_cache:
        query._jacobian_cache[joint] = pin.getJointJacobian(query.model, query._data_step, joint, LWA)
    jacobian = query._jacobian_cache[joint]
    offset = point - query._data_step.oMi[joint].translation
    return jacobian[:3] - skew(offset) @ jacobian[3:]
