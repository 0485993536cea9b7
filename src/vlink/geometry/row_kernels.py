r"""The close pairs' rate rows, compiled (:mod:`vlink.compiled`): one call for every pair of an update.

:meth:`~vlink.geometry.compiled_rows.RowBuilder.records` gives each close pair its row
:math:`v^T (J_H - J_P)` of eq. (7) from the WORLD joint Jacobians
(:math:`[v; H \times v]^T J` over the columns of the joints that move H, less P's for a
self-occlusion pair) and, for a line of sight, its range column
(the reference's ``reference_records.los_range_terms``: :math:`dH/dr = c\,u`, and where H lies
along the segment). :func:`rate_rows` does all of it in one pass; the sums run over the
Jacobian's six rows in order (BLAS's product may add them in another: the same rows to
round-off). It writes into arrays the caller made and returns nothing (no Python runs in it).
:func:`gathered` runs it after picking an update's close pairs from its evaluated ones and ordering
them (the robot's, then the lines of sight's, each by distance, ties in order: the reference's stable
sort), with each pair's points, indices and values: an update's whole Python loop, in one call.
"""

from __future__ import annotations

import numpy as np

from vlink.compiled import kernel


@kernel
def rate_rows(stacked: np.ndarray, joints: np.ndarray, others: np.ndarray, links: np.ndarray, world: np.ndarray,
              supports: np.ndarray, line_terms: np.ndarray, radius: float, range_columns: np.ndarray,
              rows: np.ndarray, coefficients: np.ndarray, fractions: np.ndarray) -> None:
    r"""Every close pair's rate row, and a line of sight's range terms (module docstring), in place.

    ``stacked`` ``(3c, 3)``: the pairs' H, then their P, then their v; ``joints`` H's joint,
    ``others`` P's (a self-occlusion pair; -1 for a world obstacle), ``links`` the line of sight
    (-1: a robot pair); ``world`` ``(6, nv)``; ``supports`` ``(njoints, nv)``; ``line_terms``
    ``(K, 9)`` per line of sight ``(r, u, start, near, d near / d r)``; ``range_columns`` the
    range's index in v per line. Writes ``rows`` ``(c, nv)``, and for a line of sight's pair
    ``coefficients`` (:math:`c`) and ``fractions``.
    """
    count, nv = rows.shape
    weights = np.empty(6)
    for n in range(count):
        hx, hy, hz = stacked[n, 0], stacked[n, 1], stacked[n, 2]
        vx, vy, vz = stacked[2 * count + n, 0], stacked[2 * count + n, 1], stacked[2 * count + n, 2]
        weights[0], weights[1], weights[2] = vx, vy, vz
        weights[3], weights[4], weights[5] = hy * vz - hz * vy, hz * vx - hx * vz, hx * vy - hy * vx
        joint = joints[n]
        for j in range(nv):
            total = 0.0
            for i in range(6):
                total += weights[i] * world[i, j]
            rows[n, j] = total * supports[joint, j]
        other = others[n]
        if other >= 0:  # P on the robot too: less v^T J_P
            px, py, pz = stacked[count + n, 0], stacked[count + n, 1], stacked[count + n, 2]
            weights[3], weights[4], weights[5] = py * vz - pz * vy, pz * vx - px * vz, px * vy - py * vx
            for j in range(nv):
                total = 0.0
                for i in range(6):
                    total += weights[i] * world[i, j]
                rows[n, j] -= total * supports[other, j]
        coefficients[n], fractions[n] = 0.0, 0.0
        k = links[n]
        if k < 0:
            continue
        r, ax, ay, az = line_terms[k, 0], line_terms[k, 1], line_terms[k, 2], line_terms[k, 3]
        sx, sy, sz, near, d_near = line_terms[k, 4], line_terms[k, 5], line_terms[k, 6], line_terms[k, 7], \
            line_terms[k, 8]
        if r <= 0.0:  # a line of sight of zero range: no range term (c = 0, fraction 0)
            continue
        along = (hx - sx) * ax + (hy - sy) * ay + (hz - sz) * az
        # lambda is that of the segment's point under H (H - radius v: on a cap, H itself projects inside).
        on_segment = (hx - radius * vx - sx) * ax + (hy - radius * vy - sy) * ay + (hz - radius * vz - sz) * az
        parameter = min(max((on_segment - near) / (r - near), 0.0), 1.0) if r > near else 1.0
        coefficient = (1.0 - parameter) * d_near + parameter
        coefficients[n], fractions[n] = coefficient, min(max(along / r, 0.0), 1.0)
        rows[n, range_columns[k]] += coefficient * (vx * ax + vy * ay + vz * az)


@kernel
def gathered(found: np.ndarray, pair_rows: np.ndarray, pair_columns: np.ndarray, kept: int, limit: float,
             bodies: int, obstacles: int, body_joints: np.ndarray, link_joints: np.ndarray, velocities: np.ndarray,
             robot_kind: float, line_kind: float, world: np.ndarray, supports: np.ndarray, line_terms: np.ndarray,
             radius: float, range_columns: np.ndarray, stacked: np.ndarray, indices: np.ndarray, rows: np.ndarray,
             values: np.ndarray, coefficients: np.ndarray) -> int:
    r"""An update's close pairs from its evaluated pairs, in their records' order, and their rate rows: the count.

    Pair ``i < kept`` is row ``pair_rows[i]`` (a robot shape, then the lines of sight) against column
    ``pair_columns[i]`` (an obstacle, then the robot shapes), evaluated as ``found[i, 1:]`` = ``(L, H, P, v)``.
    The close pairs are those with ``L < limit``: the robot's first, then the lines of sight's, each group
    by distance, ties in their order (the reference's stable sort). Per close pair ``n`` of ``count``:
    ``stacked`` its H at ``n``, P at ``count + n``, v at ``2 count + n`` (:func:`rate_rows`' layout);
    ``indices[n]`` its line of sight (-1: a robot pair), its body or line, its obstacle or robot shape,
    whether that is on the robot, H's joint and P's (-1: a world obstacle); ``values[n]`` its kind
    (``robot_kind`` or ``line_kind``), distance, obstacle rate :math:`-v^T \dot P` (0 on the robot) and
    fraction; ``rows[n]`` and ``coefficients[n]`` from :func:`rate_rows`."""
    order = np.empty(kept, dtype=np.intp)
    count = 0
    for group in range(2):  # the robot's pairs, then the lines of sight's
        start = count
        for i in range(kept):
            if (pair_rows[i] < bodies) != (group == 0):
                continue
            distance = found[i, 1]
            if not distance < limit:
                continue
            m = count  # after every earlier pair of its group at a distance <= its own
            while m > start and found[order[m - 1], 1] > distance:
                order[m] = order[m - 1]
                m -= 1
            order[m] = i
            count += 1
    for n in range(count):
        i = order[n]
        row, column = pair_rows[i], pair_columns[i]
        if row < bodies:
            link, body, other, robot = -1, row, column, False
        elif column < obstacles:
            link, body, other, robot = row - bodies, row - bodies, column, False
        else:
            link, body, other, robot = row - bodies, row - bodies, column - obstacles, True
        for axis in range(3):
            stacked[n, axis] = found[i, 2 + axis]
            stacked[count + n, axis] = found[i, 5 + axis]
            stacked[2 * count + n, axis] = found[i, 8 + axis]
        indices[n, 0], indices[n, 1], indices[n, 2], indices[n, 3] = link, body, other, 1 if robot else 0
        indices[n, 4] = body_joints[body] if link < 0 else link_joints[link]
        indices[n, 5] = body_joints[other] if robot else -1
        rate = 0.0
        if not robot:  # -v^T P_dot, the obstacle's own velocity
            vx, vy, vz = found[i, 8], found[i, 9], found[i, 10]
            rate = -(vx * velocities[other, 0] + vy * velocities[other, 1] + vz * velocities[other, 2])
        values[n, 0], values[n, 1], values[n, 2] = robot_kind if link < 0 else line_kind, found[i, 1], rate
    joints, others, links = np.empty(count, dtype=np.intp), np.empty(count, dtype=np.intp), \
        np.empty(count, dtype=np.intp)
    for n in range(count):
        joints[n], others[n], links[n] = indices[n, 4], indices[n, 5], indices[n, 0]
    fractions = np.empty(count)
    rate_rows(stacked[:3 * count], joints, others, links, world, supports, line_terms, radius, range_columns,
              rows[:count], coefficients[:count], fractions)
    for n in range(count):
        values[n, 3] = fractions[n]
    return count


def warm_up() -> None:
    """Compile (or load from numba's cache) :func:`rate_rows` with an update's argument types, when a
    distance engine is made rather than in its first step."""
    index = np.zeros(1, dtype=np.intp)
    rate_rows(np.zeros((3, 3)), index, index - 1, index, np.zeros((6, 2)), np.zeros((1, 2)), np.zeros((1, 9)), 0.0,
              index, np.zeros((1, 2)), np.zeros(1), np.zeros(1))
    gathered(np.zeros((1, 11)), index, index, 1, 1.0, 1, 1, index, index, np.zeros((1, 3)), 0.0, 1.0,
             np.zeros((6, 2)), np.zeros((1, 2)), np.zeros((1, 9)), 0.0, index, np.zeros((3, 3)),
             np.zeros((1, 6), dtype=np.intp), np.zeros((1, 2)), np.zeros((1, 4)), np.zeros(1))
