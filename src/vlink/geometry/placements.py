r"""One placement of the compiled distance engine: its shapes' poses, lines of sight and cull data.

:class:`Placement` holds what :class:`~vlink.GeometryModelQuery` keeps of one placement: the
robot's shape poses read once from ``pin.GeometryData.oMg`` (stacked 4 x 4 arrays, which the
closed forms' kernels read as they are), the lines of sight, and the cull's gaps and spheres.
:func:`placed_at` makes one (``pin.updateGeometryPlacements``, then every robot shape's AABB and each
pair's gap in one compiled pass, :mod:`vlink.geometry.cull_kernels`); :func:`cull_gaps` is a large
world's first cull (an obstacle beyond the influence distance of the box around every shape gets its
gap to that box and is never paired).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from vlink.geometry.narrow_phase import aabb_gaps

if TYPE_CHECKING:  # the engine and the records import this module
    from vlink.geometry.compiled_rows import Found
    from vlink.geometry.geometry_model_engine import GeometryModelQuery

# Below this many obstacles the one-box stage of the cull costs more than it saves.
FEW = 32
# A large world's empty pair list and gaps for cull_kernels.place_boxes (writable, as the small
# world's are: one array type for the kernel); no robot shapes' poses (read-only, as oMg's are).
_NO_PAIRS = np.zeros(0, dtype=np.intp)
_NO_GAPS = np.zeros(0)
_NO_POSES = np.zeros((0, 4, 4))
_NO_POSES.setflags(write=False)
_EMPTY = np.zeros(0)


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


def placed_at(query: GeometryModelQuery, q: np.ndarray, t: float, key: bytes, data: pin.Data) -> Placement:
    """One placement's attributes: the poses (as stacked arrays, read once),
    the AABB gaps of every pair and what the bounding-sphere cull needs."""
    bodies, obstacles, links = len(query._bodies), len(query._obstacles), len(query.chain.links)
    geometry = query.geometry_data
    pin.updateGeometryPlacements(query.model, data, query.geometry_model, geometry)
    # oMg once (each attribute access wraps the vector anew), its poses stacked through
    # their bytes (several times cheaper than np.array of the arrays; read-only).
    poses = np.frombuffer(b"".join([pose.homogeneous for pose in geometry.oMg.tolist()[:bodies]])).reshape(
        bodies, 4, 4) if bodies else _NO_POSES
    rows = bodies + links
    centers, halves = np.empty((rows, 3)), np.empty((rows, 3))  # the robot shapes' by cull_kernels.place_boxes
    # Lines of sight: the segment from `near` in front of the camera (so that its cap
    # does not reach behind it) to the target, on the theta joint (the reference's place()).
    radius = query.line_of_sight_radius
    lines, axes, half_lengths = [], np.zeros((rows, 3)), np.zeros(rows)
    line_poses: list[float] = []  # per line of sight, its capsule's pose as the closed forms read it
    for k in range(links):
        r = max(float(q[query._los_q[k]]), 0.0)
        joint = data.oMi[query._los_joint[k]].homogeneous.tolist()
        (r00, _, r02, px), (r10, _, r12, py), (r20, _, r22, pz), _ = joint
        near = min(radius, 0.5 * r)
        middle, half = 0.5 * (near + r), 0.5 * (r - near)
        ax, ay, az = (r00, r10, r20) if query._los_planar[k] else (r02, r12, r22)
        center = (ax * middle + px, ay * middle + py, az * middle + pz)
        lines.append((r, half, (ax, ay, az), center, (px, py, pz), joint))
        line_poses += 0.0, 0.0, ax, center[0], 0.0, 0.0, ay, center[1], 0.0, 0.0, az, center[2], 0.0, 0.0, 0.0, 1.0
        centers[bodies + k] = center
        axes[bodies + k] = ax, ay, az
        half_lengths[bodies + k] = half
        halves[bodies + k] = half * abs(ax) + radius, half * abs(ay) + radius, half * abs(az) + radius
    moving = bool(query._moving)
    if moving:
        obstacle_centers = query._obstacle_centers0 + query._obstacle_velocities * t
        positions = query._obstacle_positions + query._obstacle_velocities * t
    else:
        obstacle_centers, positions = query._obstacle_centers0, query._obstacle_positions
    if query._row_radii[0] != radius:  # the lines of sight's radius, set since the last placement
        row_radii = np.concatenate([query._body_radii, np.full(links, radius)])
        radii = row_radii[:, None] + query._column_radii[None, :]
        query._row_radii = (radius, radii, radii.ravel().take(query._pair_cells))
    obstacle_poses = query._obstacle_poses
    if moving:
        obstacle_poses = obstacle_poses.copy()
        obstacle_poses[query._moving, :3, 3] = positions[query._moving]
        obstacle_poses.setflags(write=False)
    # The robot shapes' world AABBs, the columns (obstacles, then robot shapes) and, in a small
    # world, each pair's AABB gap and centre offset, in one compiled pass (cull_kernels).
    column_halves = query._column_halves  # the obstacles' are fixed; the robot shapes' set here
    columns = np.empty((obstacles + bodies, 3))
    small = obstacles < FEW or not len(centers)
    pairs = len(query._pair_rows) if small else 0
    gaps = np.empty(query._blocked.shape) if small else _NO_GAPS  # inf but at the pairs (place_boxes)
    pair_gaps, offsets = np.empty(pairs), np.empty((pairs, 3))
    pair_rows, pair_columns, pair_cells = (query._pair_rows, query._pair_columns, query._pair_cells) if small else \
        (_NO_PAIRS, _NO_PAIRS, _NO_PAIRS)
    query._culls.place_boxes(poses, query._body_aabb_centers, query._body_aabb_halves, query._centered, centers, halves,
                            obstacle_centers, columns, column_halves, pair_rows, pair_columns, pair_cells,
                            gaps.reshape(-1), pair_gaps, offsets)
    shown = None
    if not small:
        gaps, shown = cull_gaps(query, centers, halves, obstacle_centers, columns, column_halves)
    line_pose_array = np.array(line_poses).reshape(links, 4, 4)
    line_pose_array.setflags(write=False)
    placement = Placement(t, key, radius, poses, lines, centers, axes, half_lengths, query._row_radii[1], columns,
                          gaps, shown, obstacle_centers, positions, line_pose_array,
                          query._body_params + [(radius, line[1]) for line in lines], obstacle_poses)
    if shown is None:
        placement.pairs = (pair_gaps, offsets, query._row_radii[2])
    return placement

def cull_gaps(query: GeometryModelQuery, centers: np.ndarray, halves: np.ndarray, obstacle_centers: np.ndarray,
               columns: np.ndarray, column_halves: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A large world's AABB gaps of every row to every column (inf where no pair is), and the
    columns that may hold a pair.

    An obstacle beyond the influence distance of the box around every shape gets its gap to
    that box (a lower bound of every pair's, one subtraction per obstacle), and only the
    others are paired one by one.
    """
    bodies, obstacles = len(query._bodies), len(query._obstacles)
    low, high = (centers - halves).min(axis=0), (centers + halves).max(axis=0)
    outside = np.maximum(np.abs(obstacle_centers - 0.5 * (low + high)) - 0.5 * (high - low)
                         - query._obstacle_halves, 0.0)
    bound = np.sqrt(np.einsum("ij,ij->i", outside, outside))
    shown = np.concatenate((np.flatnonzero(bound < query.influence), query._body_columns))
    gaps = np.empty((len(centers), obstacles + bodies))
    gaps[:, :obstacles] = bound
    gaps[:, shown] = aabb_gaps(centers, halves, columns[shown], column_halves[shown]) + query._blocked[:, shown]
    gaps[:bodies, obstacles:] = np.inf
    return gaps, shown
