r"""The compiled engine's culls, compiled (:mod:`vlink.compiled`): one call each, no array returned.

:class:`~vlink.geometry.GeometryModelQuery` culls a small world's pairs (the fixed list of
row x column pairs of its matrix: robot shapes and lines of sight against obstacles and
robot shapes) in two passes, the reference's (:class:`~vlink.geometry.DistanceQuery`):

1. :func:`place_boxes`, at each placement: every robot shape's world AABB from its pose
   (``R c + p`` and ``|R| h``), the columns' AABBs, and each pair's AABB gap and the offset
   between the two centres;
2. :func:`near_pairs`, at each update: the pairs whose AABB gap is under the influence
   distance and whose bounding spheres, a line of sight's taken against its segment, come
   within it too (:data:`~vlink.geometry.tolerances.CULL_MARGIN` for round-off); and, beyond
   the reference, whose *capsule hulls* do: a cylinder or capsule lies inside the capsule of
   its radius and half-length, so the distance between the two hulls' segments less their
   radii (:func:`segment_gap`) is a lower bound of the pair's distance too, far tighter than
   the spheres for a long shape beside another (samm's links beside its pillar: 0.57 of the
   0.65 GJK calls a step that ended beyond the influence distance). Any other shape's hull is
   its bounding sphere. A pair culled so is one the reference evaluates and then drops (its
   distance is at least the influence distance): the close pairs are the same.

Pass 1 and pass 2's sphere test are the numpy passes they replace, operation for operation
(the same sums in the same order); both write into arrays the caller made and return a count
at most, so that a signal's handler never runs inside them (``vlink.compiled.interruptible``'s case).
"""

from __future__ import annotations

import math

import numpy as np

from vlink.compiled import kernel


@kernel
def place_boxes(poses: np.ndarray, aabb_centers: np.ndarray, aabb_halves: np.ndarray, centered: bool,
                centers: np.ndarray, halves: np.ndarray, obstacle_centers: np.ndarray, columns: np.ndarray,
                column_halves: np.ndarray, pair_rows: np.ndarray, pair_columns: np.ndarray, pair_cells: np.ndarray,
                gaps: np.ndarray, pair_gaps: np.ndarray, offsets: np.ndarray) -> None:
    r"""Step 1 (module docstring), in place.

    Reads ``poses`` (robot shapes, 4 x 4), their local AABBs (``centered``: all centres 0) and
    ``centers[bodies:]``, ``halves[bodies:]`` (the lines of sight's, set by the caller), and
    ``obstacle_centers``; writes the robot shapes' ``centers``, ``halves``, the ``columns``
    (obstacles, then robot shapes) and the robot shapes' part of ``column_halves``, each pair's
    AABB gap (``pair_gaps``, and into the flat ``gaps`` at ``pair_cells``, inf in every other
    cell) and ``offsets`` (column centre minus row centre).
    """
    for cell in range(gaps.size):
        gaps[cell] = math.inf
    bodies = poses.shape[0]
    obstacles = obstacle_centers.shape[0]
    for b in range(bodies):
        for i in range(3):
            r0, r1, r2 = poses[b, i, 0], poses[b, i, 1], poses[b, i, 2]
            if centered:
                centers[b, i] = poses[b, i, 3]
            else:
                centers[b, i] = r0 * aabb_centers[b, 0] + r1 * aabb_centers[b, 1] + r2 * aabb_centers[b, 2] \
                    + poses[b, i, 3]
            halves[b, i] = abs(r0) * aabb_halves[b, 0] + abs(r1) * aabb_halves[b, 1] + abs(r2) * aabb_halves[b, 2]
    for j in range(obstacles):
        for i in range(3):
            columns[j, i] = obstacle_centers[j, i]
    for b in range(bodies):
        for i in range(3):
            columns[obstacles + b, i] = centers[b, i]
            column_halves[obstacles + b, i] = halves[b, i]
    for p in range(pair_rows.size):
        row, column = pair_rows[p], pair_columns[p]
        total = 0.0
        for i in range(3):
            offset = columns[column, i] - centers[row, i]
            offsets[p, i] = offset
            gap = abs(offset) - halves[row, i] - column_halves[column, i]
            if gap < 0.0:  # np.maximum(gap, 0): a NaN stays NaN
                gap = 0.0
            total += gap * gap
        pair_gaps[p] = math.sqrt(total)
        gaps[pair_cells[p]] = pair_gaps[p]


@kernel
def segment_gap(ox: float, oy: float, oz: float, ax: float, ay: float, az: float, a_half: float, bx: float,
                by: float, bz: float, b_half: float) -> float:
    r"""The distance between the segments :math:`\{s a : |s| \le a_{half}\}` and
    :math:`\{o + t b : |t| \le b_{half}\}` (``a``, ``b`` unit axes; a half-length 0 is a point).

    The least of five candidates, each a pair of points of the two segments (so none is below
    the true distance by more than round-off): the two lines' closest points when both lie
    inside the segments, and on each of the four edges of :math:`(s, t)`'s box the other
    parameter's optimum, clamped (exact: a convex parabola on an interval). The minimum of
    the convex :math:`|s a - o - t b|^2` over the box is on one of these. Unlike the usual
    clamp-then-clamp-again sequence, this stays exact for nearly parallel segments, whose
    interior point is ill-conditioned (it then loses to an edge, whose value is within
    :math:`(1 - (a \cdot b)^2) (2 a_{half})^2` of the minimum's square).
    """
    B = ax * bx + ay * by + az * bz
    D = ax * ox + ay * oy + az * oz  # a . o
    E = bx * ox + by * oy + bz * oz  # b . o
    best = math.inf
    for edge in range(5):
        if edge < 2:  # s at an end, t its optimum: t = B s - E
            s = a_half if edge == 0 else -a_half
            t = min(max(B * s - E, -b_half), b_half)
        elif edge < 4:  # t at an end, s its optimum: s = D + B t
            t = b_half if edge == 2 else -b_half
            s = min(max(D + B * t, -a_half), a_half)
        else:  # both optima: s = D + B t, t = B s - E
            denominator = 1.0 - B * B
            if not denominator > 0.0:
                continue
            s = (D - B * E) / denominator
            t = B * s - E
            if not (abs(s) <= a_half and abs(t) <= b_half):
                continue
        gx, gy, gz = s * ax - ox - t * bx, s * ay - oy - t * by, s * az - oz - t * bz
        best = min(best, gx * gx + gy * gy + gz * gz)
    return math.sqrt(best)


@kernel
def near_pairs(pair_gaps: np.ndarray, offsets: np.ndarray, radii: np.ndarray, pair_rows: np.ndarray,
               pair_columns: np.ndarray, axes: np.ndarray, half_lengths: np.ndarray, limit: float, margin: float,
               first: int, last: int, obstacles: int, obstacles_first: bool, poses: np.ndarray, body_hulls: np.ndarray,
               obstacle_hulls: np.ndarray, line_radius: float, rows: np.ndarray, columns: np.ndarray) -> int:
    r"""Step 2 (module docstring): the count of pairs kept, written into ``rows``, ``columns``.

    A pair is kept when its row is in ``[first, last)``, its AABB gap is under ``limit``,
    the distance from the column's centre to the row's segment (its centre for a robot
    shape, whose half-length is 0) less the sum of their bounding radii is under ``limit +
    margin``, and so is the distance between their capsule hulls' segments less the hulls'
    radii: a robot shape's ``body_hulls`` row ``(half-length, radius)`` along its pose's z axis
    (``poses``), an obstacle's ``obstacle_hulls`` row ``(axis, half-length, radius)``, a line of
    sight's its own capsule (``axes``, ``half_lengths``, ``line_radius``). In the matrix's
    row-major order; with ``obstacles_first`` the pairs of an
    obstacle column before those of a robot shape, each in that order (the reference's
    order with several lines of sight).
    """
    count = 0
    bodies = poses.shape[0]
    for sweep in range(2 if obstacles_first else 1):
        for p in range(pair_rows.size):
            row, column = pair_rows[p], pair_columns[p]
            if obstacles_first and (column >= obstacles) != (sweep == 1):
                continue
            if not pair_gaps[p] < limit or row < first or row >= last:
                continue
            half = half_lengths[row]
            ox, oy, oz = offsets[p, 0], offsets[p, 1], offsets[p, 2]
            along = ox * axes[row, 0] + oy * axes[row, 1] + oz * axes[row, 2]
            along = min(max(along, -half), half)
            d0 = ox - along * axes[row, 0]
            d1 = oy - along * axes[row, 1]
            d2 = oz - along * axes[row, 2]
            if not math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - radii[p] < limit + margin:
                continue
            if row < bodies:
                ax, ay, az = poses[row, 0, 2], poses[row, 1, 2], poses[row, 2, 2]
                a_half, a_radius = body_hulls[row, 0], body_hulls[row, 1]
            else:
                ax, ay, az, a_half, a_radius = axes[row, 0], axes[row, 1], axes[row, 2], half, line_radius
            if column < obstacles:
                bx, by, bz = obstacle_hulls[column, 0], obstacle_hulls[column, 1], obstacle_hulls[column, 2]
                b_half, b_radius = obstacle_hulls[column, 3], obstacle_hulls[column, 4]
            else:
                body = column - obstacles
                bx, by, bz = poses[body, 0, 2], poses[body, 1, 2], poses[body, 2, 2]
                b_half, b_radius = body_hulls[body, 0], body_hulls[body, 1]
            if segment_gap(ox, oy, oz, ax, ay, az, a_half, bx, by, bz, b_half) - a_radius - b_radius < limit + margin:
                rows[count], columns[count] = row, column
                count += 1
    return count


def hull(kind: str, params: tuple[float, ...], bounding: float) -> tuple[float, float]:
    """A shape's capsule hull as :func:`near_pairs` takes it, ``(half-length along its z axis, radius)``:
    a cylinder's or capsule's own (centred on its frame's origin, which is its AABB's centre), any other
    shape's bounding sphere ``bounding`` about its AABB's centre (half-length 0)."""
    if kind in ("cylinder", "capsule"):
        return float(params[1]), float(params[0])
    return 0.0, float(bounding)


def warm_up() -> None:
    """Compile (or load from numba's cache) both kernels at an engine's construction, with the array
    types a placement passes (the poses read-only, as ``oMg``'s bytes give them; the rest writable)."""
    poses = np.eye(4)[None].copy()
    poses.setflags(write=False)
    three, pairs = np.zeros((1, 3)), np.zeros(1, dtype=np.intp)
    centers, halves, columns, column_halves = np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3))
    place_boxes(poses, three, three, False, centers, halves, three, columns, column_halves, pairs, pairs, pairs,
                np.zeros(2), np.zeros(1), np.zeros((1, 3)))
    near_pairs(np.zeros(1), np.zeros((1, 3)), np.zeros(1), pairs, pairs, np.zeros((2, 3)), np.zeros(2), 1.0, 0.0, 0,
               2, 1, True, poses, np.zeros((1, 2)), np.zeros((1, 5)), 0.0, np.zeros(1, dtype=np.intp),
               np.zeros(1, dtype=np.intp))
