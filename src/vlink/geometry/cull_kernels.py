r"""The compiled engine's culls, compiled (:mod:`vlink.compiled`): one call each, no array returned.

:class:`~vlink.geometry.GeometryModelQuery` culls a small world's pairs (the fixed list of
row x column pairs of its matrix: robot shapes and lines of sight against obstacles and
robot shapes) in two passes, the reference's (:class:`~vlink.geometry.DistanceQuery`):

1. :func:`place_boxes`, at each placement: every robot shape's world AABB from its pose
   (``R c + p`` and ``|R| h``), the columns' AABBs, and each pair's AABB gap and the offset
   between the two centres;
2. :func:`near_pairs`, at each update: the pairs whose AABB gap is under the influence
   distance and whose bounding spheres, a line of sight's taken against its segment, come
   within it too (:data:`~vlink.geometry.tolerances.CULL_MARGIN` for round-off).

These are the numpy passes they replace, operation for operation (the same sums in the
same order); they write into arrays the caller made and return a count at most, so that a
signal's handler never runs inside them (``vlink.compiled.interruptible``'s case).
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
def near_pairs(pair_gaps: np.ndarray, offsets: np.ndarray, radii: np.ndarray, pair_rows: np.ndarray,
               pair_columns: np.ndarray, axes: np.ndarray, half_lengths: np.ndarray, limit: float, margin: float,
               first: int, last: int, obstacles: int, obstacles_first: bool, rows: np.ndarray,
               columns: np.ndarray) -> int:
    r"""Step 2 (module docstring): the count of pairs kept, written into ``rows``, ``columns``.

    A pair is kept when its row is in ``[first, last)``, its AABB gap is under ``limit``
    and the distance from the column's centre to the row's segment (its centre for a robot
    shape, whose half-length is 0) less the sum of their bounding radii is under ``limit +
    margin``. In the matrix's row-major order; with ``obstacles_first`` the pairs of an
    obstacle column before those of a robot shape, each in that order (the reference's
    order with several lines of sight).
    """
    count = 0
    for sweep in range(2 if obstacles_first else 1):
        for p in range(pair_rows.size):
            row, column = pair_rows[p], pair_columns[p]
            if obstacles_first and (column >= obstacles) != (sweep == 1):
                continue
            if not pair_gaps[p] < limit or row < first or row >= last:
                continue
            half = half_lengths[row]
            along = offsets[p, 0] * axes[row, 0] + offsets[p, 1] * axes[row, 1] + offsets[p, 2] * axes[row, 2]
            along = min(max(along, -half), half)
            d0 = offsets[p, 0] - along * axes[row, 0]
            d1 = offsets[p, 1] - along * axes[row, 1]
            d2 = offsets[p, 2] - along * axes[row, 2]
            if math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - radii[p] < limit + margin:
                rows[count], columns[count] = row, column
                count += 1
    return count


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
               2, 1, True, np.zeros(1, dtype=np.intp), np.zeros(1, dtype=np.intp))
