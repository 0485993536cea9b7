r"""The narrow phase's closed forms as compiled kernels: a capsule against a box, a cylinder or a sphere.

A capsule (a robot link's, or a line of sight) against a box or cylinder takes its witness
points from the segment's closest points to the solid (:func:`segment_solid`: Illinois'
regula falsi on the distance's derivative, or a cylinder's side in closed form,
:func:`lateral`); against a sphere from the segment's point nearest the centre
(:func:`capsule_sphere`). These were plain-float Python (a handful of numpy calls on
3-vectors cost more than the arithmetic); as kernels (:mod:`vlink.compiled`) a search of
tens of iterations is one call. The operations are those of the Python they replace, in
the same order (no fastmath: no fused multiply-adds, no reassociation), so the same
numbers; only ``math.hypot`` is numba's (libm's) rather than CPython's, which may differ in
the last bit.

The poses are 4 x 4 homogeneous arrays (a ``pin.SE3``'s ``homogeneous``, or a row of the
compiled engine's stacked poses); of a capsule's pose only its z axis (column 2) and its
centre (column 3) are read. A kernel returns ``(found, L, H, P, v)`` flattened to floats:
``found`` False when the shapes touch or overlap within ``contact`` [m] (the caller then
asks Coal for the signed depth; the other numbers are then meaningless).

:func:`closed_pairs` runs the compiled engine's closed-form pairs of one update in one call (the
single-pair kernels on the placement's pose arrays, each pair as the engine's ``_evaluate`` would),
so that a step's few pairs do not pay a kernel call and its Python each. :func:`checked_pair` checks
one of Coal's answers as ``narrow_phase.checked`` does (finite, the witness points as far apart as the
distance, each on its solid, by :func:`point_gap` and :func:`project`, and a normal), for the pairs the
closed forms leave to Coal. (Kernels that call each other live in one module: numba's cache does not
notice a change to a kernel another file's kernel calls.)

This module imports numba: it is imported by the code that first evaluates a closed form
(:mod:`vlink.geometry.narrow_phase`'s functions, the compiled engine's construction), never
by ``import vlink``. ``contact`` is an argument, not a global: a cached kernel freezes a
global of another module at its value when compiled.
"""

from __future__ import annotations

import math

import numpy as np

from vlink.compiled import kernel
from vlink.geometry.tolerances import REFINE_CONTACT

# (found, L, Hx, Hy, Hz, Px, Py, Pz, vx, vy, vz)
Flat = tuple[bool, float, float, float, float, float, float, float, float, float, float]


def solid(kind: str, params: tuple[float, ...]) -> tuple[bool, float, float, float]:
    """A shape as the kernels take it: ``(box, p0, p1, p2)``, its first three parameters zero-padded
    (a box's half-sizes; a cylinder's or capsule's radius and half-length; a sphere's radius)."""
    values = [float(value) for value in params[:3]] + [0.0] * (3 - len(params[:3]))
    return kind == "box", values[0], values[1], values[2]


@kernel
def project(box: bool, p0: float, p1: float, p2: float, x: float, y: float,
            z: float) -> tuple[float, float, float]:
    """Closest point of a solid box (half-sizes ``p0, p1, p2``) or cylinder (radius ``p0``, half-length
    ``p1``), in its own frame, to the point ``(x, y, z)``."""
    if box:
        return min(max(x, -p0), p0), min(max(y, -p1), p1), min(max(z, -p2), p2)
    rho = math.hypot(x, y)
    qz = min(max(z, -p1), p1)
    if rho <= p0:
        return x, y, qz
    scale = p0 / rho
    return x * scale, y * scale, qz


@kernel
def evaluate(t: float, ax: float, ay: float, az: float, dx: float, dy: float, dz: float, box: bool, p0: float,
             p1: float, p2: float) -> tuple[float, float, float, float, float, float, float, float]:
    r"""``(h(t), g(t), p(t), pi_S(p(t)))`` of :func:`segment_solid`, the points as floats."""
    px, py, pz = ax + t * dx, ay + t * dy, az + t * dz
    qx, qy, qz = project(box, p0, p1, p2, px, py, pz)
    wx, wy, wz = px - qx, py - qy, pz - qz
    return wx * dx + wy * dy + wz * dz, math.sqrt(wx * wx + wy * wy + wz * wz), px, py, pz, qx, qy, qz


@kernel
def lateral(ax: float, ay: float, az: float, dx: float, dy: float, dz: float, radius: float, half: float,
            contact: float) -> tuple[bool, float, float]:
    """``(on_side, g, t)`` of a segment's nearest point to a cylinder's side (``on_side`` False: not there).

    When the segment's point nearest to the axis line, ``t*`` (inside the segment), is
    beside the side (``|z| < half``) and outside the radius, ``g >= rho - radius >= rho(t*) -
    radius = g(t*)`` everywhere: ``t*`` is the minimiser the search would find, in closed
    form. A segment within ~0.6 deg of the axis (the minimiser ill-defined) is left to the search.
    """
    across = dx * dx + dy * dy
    if not across > 1e-4 * (across + dz * dz):
        return False, 0.0, 0.0
    t = -(ax * dx + ay * dy) / across
    if not 0.0 < t < 1.0:
        return False, 0.0, 0.0
    px, py, pz = ax + t * dx, ay + t * dy, az + t * dz
    rho = math.hypot(px, py)
    if not (-half < pz < half and rho - radius > contact):
        return False, 0.0, 0.0
    scale = radius / rho
    wx, wy = px - px * scale, py - py * scale
    return True, math.sqrt(wx * wx + wy * wy), t


@kernel
def segment_solid(ax: float, ay: float, az: float, dx: float, dy: float, dz: float, box: bool, p0: float, p1: float,
                  p2: float, side: bool, contact: float) -> tuple[bool, float, float, float, float, float, float,
                                                                  float, float]:
    r"""Closest points of the segment ``a + t d``, ``0 <= t <= 1``, and a solid box/cylinder, in its frame.

    :math:`g(t) = d(p(t), S)` is convex along the segment and :math:`C^1` where
    positive, with :math:`g'(t) = (p - \pi_S(p))^T d / g`. The sign of
    :math:`h(t) = (p - \pi_S(p))^T d` brackets the minimiser; Illinois' regula falsi on
    :math:`h` finds it to round-off, the points those of the last evaluation (the
    minimiser's). With ``side``, a minimiser on a cylinder's side is taken in closed form
    (:func:`lateral`; the same points to ~1e-14).

    Returns:
        ``(found, g, point on the segment, point on the solid, t)``; ``found`` False when the
        segment comes within ``contact`` of the solid.
    """
    h_low, g_low, px, py, pz, qx, qy, qz = evaluate(0.0, ax, ay, az, dx, dy, dz, box, p0, p1, p2)
    if g_low <= contact:
        return False, g_low, px, py, pz, qx, qy, qz, 0.0
    if h_low >= 0.0:
        return True, g_low, px, py, pz, qx, qy, qz, 0.0
    h_high, g_high, px, py, pz, qx, qy, qz = evaluate(1.0, ax, ay, az, dx, dy, dz, box, p0, p1, p2)
    if g_high <= contact:
        return False, g_high, px, py, pz, qx, qy, qz, 1.0
    if h_high <= 0.0:
        return True, g_high, px, py, pz, qx, qy, qz, 1.0
    if side and not box:
        on_side, best, t = lateral(ax, ay, az, dx, dy, dz, p0, p1, contact)
        if on_side:
            px, py, pz = ax + t * dx, ay + t * dy, az + t * dz
            qx, qy, qz = project(box, p0, p1, p2, px, py, pz)
            return True, best, px, py, pz, qx, qy, qz, t
    low, high, last, t = 0.0, 1.0, 0, 0.0
    best = g_high
    for _ in range(200):
        previous = t
        t = (low * h_high - high * h_low) / (h_high - h_low)
        if not low < t < high:  # round-off at the bracket's end
            t = 0.5 * (low + high)
        h_t, best, px, py, pz, qx, qy, qz = evaluate(t, ax, ay, az, dx, dy, dz, box, p0, p1, p2)
        if best <= contact:
            return False, best, px, py, pz, qx, qy, qz, t
        if h_t == 0.0 or abs(t - previous) <= 4e-16 or high - low <= 4e-16:
            break
        if h_t < 0.0:
            low, h_low = t, h_t
            if last == -1:
                h_high *= 0.5
            last = -1
        else:
            high, h_high = t, h_t
            if last == 1:
                h_low *= 0.5
            last = 1
    return True, best, px, py, pz, qx, qy, qz, t


@kernel
def capsule_solid(radius: float, half: float, capsule: np.ndarray, box: bool, p0: float, p1: float, p2: float,
                  solid: np.ndarray, side: bool, contact: float) -> Flat:
    """A capsule (radius, half-length, pose) against a box or cylinder (``box``, its parameters, pose):
    ``(found, L, H, P, v)``, H on the capsule, P on the solid, v from the solid to the capsule.

    ``side``: a minimiser on a cylinder's side in closed form (:func:`segment_solid`); the
    reference (``narrow_phase.pair_distance``) keeps the search alone.
    """
    ax, cx, ay, cy, az, cz = capsule[0, 2], capsule[0, 3], capsule[1, 2], capsule[1, 3], capsule[2, 2], capsule[2, 3]
    s00, s01, s02, ox = solid[0, 0], solid[0, 1], solid[0, 2], solid[0, 3]
    s10, s11, s12, oy = solid[1, 0], solid[1, 1], solid[1, 2], solid[1, 3]
    s20, s21, s22, oz = solid[2, 0], solid[2, 1], solid[2, 2], solid[2, 3]
    # The segment's ends in the solid's frame: S^T (c -/+ half axis - o).
    ux, uy, uz = cx - half * ax - ox, cy - half * ay - oy, cz - half * az - oz
    vx, vy, vz = cx + half * ax - ox, cy + half * ay - oy, cz + half * az - oz
    sx, sy, sz = s00 * ux + s10 * uy + s20 * uz, s01 * ux + s11 * uy + s21 * uz, s02 * ux + s12 * uy + s22 * uz
    ex, ey, ez = s00 * vx + s10 * vy + s20 * vz, s01 * vx + s11 * vy + s21 * vz, s02 * vx + s12 * vy + s22 * vz
    found, g, px, py, pz, qx, qy, qz, _ = segment_solid(sx, sy, sz, ex - sx, ey - sy, ez - sz, box, p0, p1, p2, side,
                                                        contact)
    if not found:
        return False, g, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    # Back to the world: S p + o.
    px, py, pz = s00 * px + s01 * py + s02 * pz + ox, s10 * px + s11 * py + s12 * pz + oy, s20 * px + s21 * py + s22 * pz + oz
    qx, qy, qz = s00 * qx + s01 * qy + s02 * qz + ox, s10 * qx + s11 * qy + s12 * qz + oy, s20 * qx + s21 * qy + s22 * qz + oz
    nx, ny, nz = (px - qx) / g, (py - qy) / g, (pz - qz) / g  # from the solid to the segment
    return True, g - radius, px - radius * nx, py - radius * ny, pz - radius * nz, qx, qy, qz, nx, ny, nz


@kernel
def capsule_sphere(radius: float, half: float, capsule: np.ndarray, sphere_radius: float, sphere: np.ndarray,
                   contact: float) -> Flat:
    """A capsule against a sphere, as :func:`capsule_solid` returns it (v from the sphere to the capsule).

    Coal solves this pair in closed form too (no GJK): the segment's point nearest the centre.
    """
    ax, cx, ay, cy, az, cz = capsule[0, 2], capsule[0, 3], capsule[1, 2], capsule[1, 3], capsule[2, 2], capsule[2, 3]
    ox, oy, oz = sphere[0, 3], sphere[1, 3], sphere[2, 3]
    along = min(max((ox - cx) * ax + (oy - cy) * ay + (oz - cz) * az, -half), half)
    px, py, pz = cx + along * ax, cy + along * ay, cz + along * az
    gx, gy, gz = px - ox, py - oy, pz - oz
    gap = math.sqrt(gx * gx + gy * gy + gz * gz)
    if gap - radius - sphere_radius <= contact:
        return False, gap - radius - sphere_radius, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    nx, ny, nz = gx / gap, gy / gap, gz / gap  # from the sphere to the segment
    return (True, gap - radius - sphere_radius, px - radius * nx, py - radius * ny, pz - radius * nz,
            ox + sphere_radius * nx, oy + sphere_radius * ny, oz + sphere_radius * nz, nx, ny, nz)


@kernel
def closed_pairs(rows: np.ndarray, columns: np.ndarray, count: int, codes: np.ndarray, bodies: int, obstacles: int,
                 body_poses: np.ndarray, line_poses: np.ndarray, obstacle_poses: np.ndarray, row_capsules: np.ndarray,
                 line_radius: float, half_lengths: np.ndarray, row_solids: np.ndarray, column_solids: np.ndarray,
                 contact: float, found: np.ndarray) -> None:
    """The compiled engine's closed-form pairs of one placement in one call (its ``_evaluate``, pair by pair).

    Pair ``i < count`` is row ``rows[i]`` (a robot shape, then the lines of sight) against column
    ``columns[i]`` (an obstacle, then the robot shapes); ``codes[row, column]`` says which form: 1 the row a
    capsule and the column a box or cylinder (:func:`capsule_solid`), 2 a sphere (:func:`capsule_sphere`),
    negative the other way round, 0 none (Coal's). The poses: a robot shape's ``body_poses[i]``, a line of
    sight's ``line_poses[k]``, an obstacle's ``obstacle_poses[j]``; a capsule row's (radius, half-length):
    a robot shape's ``row_capsules[i]``, a line's ``(line_radius, half_lengths[row])``; every row's and
    column's solid as :func:`solid` gives it (the box flag 1 or 0). ``found[i]`` is ``(1, L, H, P, v)``,
    H on the row's shape, P on the column's, v from P to H, or ``found[i, 0] = 0`` where the pair has no
    closed form or the shapes touch (the caller then asks Coal)."""
    for i in range(count):
        row, column = rows[i], columns[i]
        code = codes[row, column]
        found[i, 0] = 0.0
        if code == 0:
            continue
        row_pose = body_poses[row] if row < bodies else line_poses[row - bodies]
        column_pose = obstacle_poses[column] if column < obstacles else body_poses[column - obstacles]
        if code > 0:  # the row is the capsule
            if row < bodies:
                radius, half = row_capsules[row, 0], row_capsules[row, 1]
            else:
                radius, half = line_radius, half_lengths[row]
            box, p0, p1, p2 = column_solids[column, 0] != 0.0, column_solids[column, 1], column_solids[column, 2], \
                column_solids[column, 3]
            result = capsule_solid(radius, half, row_pose, box, p0, p1, p2, column_pose, True, contact) if code == 1 \
                else capsule_sphere(radius, half, row_pose, p0, column_pose, contact)
            if result[0]:
                found[i, 0], found[i, 1] = 1.0, result[1]
                found[i, 2], found[i, 3], found[i, 4] = result[2], result[3], result[4]
                found[i, 5], found[i, 6], found[i, 7] = result[5], result[6], result[7]
                found[i, 8], found[i, 9], found[i, 10] = result[8], result[9], result[10]
        else:  # the column is the capsule: its (radius, half-length) as its solid holds them
            radius, half = column_solids[column, 1], column_solids[column, 2]
            box, p0, p1, p2 = row_solids[row, 0] != 0.0, row_solids[row, 1], row_solids[row, 2], row_solids[row, 3]
            result = capsule_solid(radius, half, column_pose, box, p0, p1, p2, row_pose, True, contact) if code == -1 \
                else capsule_sphere(radius, half, column_pose, p0, row_pose, contact)
            if result[0]:  # H on the row's shape (the solid's point), v from the capsule to it
                found[i, 0], found[i, 1] = 1.0, result[1]
                found[i, 2], found[i, 3], found[i, 4] = result[5], result[6], result[7]
                found[i, 5], found[i, 6], found[i, 7] = result[2], result[3], result[4]
                found[i, 8], found[i, 9], found[i, 10] = -result[8], -result[9], -result[10]


# The witness check of a Coal answer (checked_pair): a shape is a row (code, p0, p1, p2); a shape of
# another kind is not checked (gap 0), as in narrow_phase._gap_to_solid.
OTHER, SPHERE, CAPSULE, BOX, CYLINDER = 0.0, 1.0, 2.0, 3.0, 4.0
_CODES = {"sphere": SPHERE, "capsule": CAPSULE, "box": BOX, "cylinder": CYLINDER}

# (accepted, L, Hx, Hy, Hz, Px, Py, Pz, vx, vy, vz): v from the second shape to the first.
Checked = tuple[bool, float, float, float, float, float, float, float, float, float, float]


def shape_row(kind: str, params: tuple[float, ...]) -> list[float]:
    """A shape as :func:`checked_pair` reads it: its code, then its first three parameters (zero-padded, as
    :func:`solid` pads them)."""
    return [_CODES.get(kind, OTHER), *solid(kind, params)[1:]]


@kernel
def point_gap(shapes: np.ndarray, index: int, poses: np.ndarray, pose: int, px: float, py: float, pz: float) -> float:
    """:func:`~vlink.geometry.narrow_phase._gap_to_solid`: the distance [m] from the world point ``p`` to
    the solid ``shapes[index]`` at ``poses[pose]``, 0 inside or on it (and for a shape of another kind)."""
    code = shapes[index, 0]
    if code == OTHER:
        return 0.0
    r00, r01, r02, tx = poses[pose, 0, 0], poses[pose, 0, 1], poses[pose, 0, 2], poses[pose, 0, 3]
    r10, r11, r12, ty = poses[pose, 1, 0], poses[pose, 1, 1], poses[pose, 1, 2], poses[pose, 1, 3]
    r20, r21, r22, tz = poses[pose, 2, 0], poses[pose, 2, 1], poses[pose, 2, 2], poses[pose, 2, 3]
    dx, dy, dz = px - tx, py - ty, pz - tz
    x, y, z = dx * r00 + dy * r10 + dz * r20, dx * r01 + dy * r11 + dz * r21, dx * r02 + dy * r12 + dz * r22
    p0, p1, p2 = shapes[index, 1], shapes[index, 2], shapes[index, 3]
    if code == SPHERE:
        return max(math.sqrt(x * x + y * y + z * z) - p0, 0.0)
    if code == CAPSULE:
        zc = min(max(z, -p1), p1)
        return max(math.sqrt(x * x + y * y + (z - zc) ** 2) - p0, 0.0)
    qx, qy, qz = project(code == BOX, p0, p1, p2, x, y, z)  # a box, or a cylinder (radius p0, half-length p1)
    return math.sqrt((x - qx) ** 2 + (y - qy) ** 2 + (z - qz) ** 2)


@kernel
def checked_pair(distance: float, point_a: np.ndarray, point_b: np.ndarray, normal: np.ndarray,
                 shapes_a: np.ndarray, index_a: int, poses_a: np.ndarray, pose_a: int, shapes_b: np.ndarray,
                 index_b: int, poses_b: np.ndarray, pose_b: int, closed: bool, tolerance: float) -> Checked:
    """:func:`~vlink.geometry.narrow_phase.checked` of a Coal result (its distance, nearest points and
    normal) for shape ``shapes_a[index_a]`` at ``poses_a[pose_a]`` against ``shapes_b[index_b]`` at
    ``poses_b[pose_b]``: ``accepted`` False where it answers None; else the distance, the witness
    points and the unit normal from b's side to a's (the engine's ``v``, ``checked``'s normal negated).
    ``closed``: a pair Coal solves in closed form (its points need no check); ``tolerance``: the
    witness points' (:data:`~vlink.geometry.narrow_phase.WITNESS_TOLERANCE`).

    The same operations in the same order as ``checked``, so the same verdicts and numbers; only a
    cylinder's ``math.hypot`` is libm's, which may differ in the last bit of a gap that is only compared
    with the tolerance (tests/test_witness_kernels.py). For a pair whose shapes both have their full 4 x 4
    pose at hand (the compiled engine's robot shapes against its obstacles)."""
    ax, ay, az = point_a[0], point_a[1], point_a[2]
    bx, by, bz = point_b[0], point_b[1], point_b[2]
    gx, gy, gz = bx - ax, by - ay, bz - az
    nx, ny, nz = normal[0], normal[1], normal[2]
    length = math.sqrt(gx * gx + gy * gy + gz * gz)
    rejected = (False, distance, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if not (math.isfinite(distance) and abs(distance) < 1e299
            and math.isfinite(ax + ay + az + gx + gy + gz + nx + ny + nz)
            and abs(length - abs(distance)) <= 1e-6 + 1e-6 * abs(distance)):
        return rejected
    if distance > 0.0 and not closed and (point_gap(shapes_a, index_a, poses_a, pose_a, ax, ay, az) > tolerance
                                          or point_gap(shapes_b, index_b, poses_b, pose_b, bx, by, bz) > tolerance):
        return rejected
    if length > 1e-12:
        sign = 1.0 if distance >= 0.0 else -1.0
        ux, uy, uz = sign * gx / length, sign * gy / length, sign * gz / length
    else:
        norm = math.sqrt(nx * nx + ny * ny + nz * nz)
        if norm < 1e-12:
            return rejected
        ux, uy, uz = nx / norm, ny / norm, nz / norm
    return True, distance, ax, ay, az, bx, by, bz, -ux, -uy, -uz


def read_only(pose: np.ndarray) -> np.ndarray:
    """``pose`` as the kernels take every pose: read-only (numba compiles one version per array type,
    and the engine's poses are read-only views of its placement)."""
    if not pose.flags.writeable:
        return pose
    view = pose.view()
    view.setflags(write=False)
    return view


def warm_up_pairs(codes: np.ndarray, row_capsules: np.ndarray, row_solids: np.ndarray,
                  column_solids: np.ndarray) -> None:
    """Compile (or load from numba's cache) :func:`closed_pairs` with an engine's argument types (its
    tables read-only, the placement's poses read-only, ``found`` writable), on no pair."""
    poses = read_only(np.zeros((0, 4, 4)))
    pairs = np.zeros(0, dtype=np.intp)
    closed_pairs(pairs, pairs, 0, codes, 0, 0, poses, poses, poses, row_capsules, 0.0, np.zeros(0), row_solids,
                 column_solids, REFINE_CONTACT, np.empty((0, 11)))


def warm_up_checks(shapes: np.ndarray, poses: np.ndarray) -> None:
    """Compile (or load from numba's cache) :func:`checked_pair` with the engine's argument types:
    ``shapes`` and ``poses`` read-only, as the engine's (a first compile takes seconds)."""
    point = np.zeros(3)
    checked_pair(1.0, point, point, point, shapes, 0, poses, 0, shapes, 0, poses, 0, False, 1e-6)


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels a distance engine runs, at its construction
    rather than in its first step (a first compile takes seconds)."""
    pose = read_only(np.eye(4))
    capsule_solid(0.1, 0.5, pose, True, 0.2, 0.2, 0.2, pose, True, REFINE_CONTACT)
    capsule_solid(0.1, 0.5, pose, False, 0.2, 0.5, 0.0, pose, False, REFINE_CONTACT)
    capsule_sphere(0.1, 0.5, pose, 0.2, pose, REFINE_CONTACT)
