r"""The close pairs' rate rows, compiled (:mod:`vlink.compiled`): one call for every pair of an update.

:meth:`~vlink.geometry.compiled_rows.RowBuilder.records` gives each close pair its row
:math:`v^T (J_H - J_P)` of eq. (7) from the WORLD joint Jacobians
(:math:`[v; H \times v]^T J` over the columns of the joints that move H, less P's for a
self-occlusion pair) and, for a line of sight, its range column
(the reference's ``reference_records.los_range_terms``: :math:`dH/dr = c\,u`, and where H lies
along the segment). :func:`rate_rows` does all of it in one pass; the sums run over the
Jacobian's six rows in order (BLAS's product may add them in another: the same rows to
round-off). It writes into arrays the caller made and returns nothing (no Python runs in it).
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


def warm_up() -> None:
    """Compile (or load from numba's cache) :func:`rate_rows` with an update's argument types, when a
    distance engine is made rather than in its first step."""
    index = np.zeros(1, dtype=np.intp)
    rate_rows(np.zeros((3, 3)), index, index - 1, index, np.zeros((6, 2)), np.zeros((1, 2)), np.zeros((1, 9)), 0.0,
              index, np.zeros((1, 2)), np.zeros(1), np.zeros(1))
