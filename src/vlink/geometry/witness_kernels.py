r"""The checks of a Coal distance result, compiled, for the compiled engine's robot shapes.

:func:`vlink.geometry.narrow_phase.checked` takes a Coal result only if it is finite, its
witness points are as far apart as the distance, they lie on their shapes (GJK can stop on a
wrong simplex: seen box against cylinder, 3 mm instead of 133 mm) and a normal can be made.
On plain floats that is ~20 Python operations and a dozen small conversions, several times
Coal's own call for a box against a cylinder. :func:`checked_pair` is the same checks in one
kernel call, for a pair whose shapes both have their full 4 x 4 pose at hand (a robot shape
against an obstacle or another robot shape: the compiled engine's placement holds those). The
same operations in the same order, so the same verdicts and numbers; only a cylinder's
``math.hypot`` is numba's (libm's), not CPython's, which may differ in the last bit of a gap
that is only compared with the tolerance (tests/test_witness_kernels.py).

A shape is a row of floats ``(code, p0, p1, p2)``: :func:`shape_row` makes it. This module
imports numba: the compiled engine imports it when it is made, ``import vlink`` does not.
"""

from __future__ import annotations

import math

import numpy as np

from vlink.compiled import kernel
from vlink.geometry.shapes import ShapeInfo

# Shape codes: a shape of another kind is not checked (gap 0), as in narrow_phase._gap_to_solid.
OTHER, SPHERE, CAPSULE, BOX, CYLINDER = 0.0, 1.0, 2.0, 3.0, 4.0
_CODES = {"sphere": SPHERE, "capsule": CAPSULE, "box": BOX, "cylinder": CYLINDER}

# (accepted, L, Hx, Hy, Hz, Px, Py, Pz, vx, vy, vz): v from the second shape to the first.
Checked = tuple[bool, float, float, float, float, float, float, float, float, float, float]


def shape_row(shape: ShapeInfo) -> list[float]:
    """``shape`` as :func:`checked_pair` reads it: its code, then its first three parameters (zero-padded)."""
    params = [float(value) for value in shape.params[:3]]
    return [_CODES.get(shape.kind, OTHER), *params, *[0.0] * (3 - len(params))]


@kernel
def _gap(shapes: np.ndarray, index: int, poses: np.ndarray, pose: int, px: float, py: float, pz: float) -> float:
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
    if code == BOX:
        qx, qy, qz = min(max(x, -p0), p0), min(max(y, -p1), p1), min(max(z, -p2), p2)
    else:  # a cylinder: radius p0, half-length p1
        rho = math.hypot(x, y)
        qz = min(max(z, -p1), p1)
        if rho <= p0:
            qx, qy = x, y
        else:
            scale = p0 / rho
            qx, qy = x * scale, y * scale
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
    witness points' (:data:`~vlink.geometry.narrow_phase.WITNESS_TOLERANCE`)."""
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
    if distance > 0.0 and not closed and (_gap(shapes_a, index_a, poses_a, pose_a, ax, ay, az) > tolerance
                                          or _gap(shapes_b, index_b, poses_b, pose_b, bx, by, bz) > tolerance):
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


def warm_up(shapes: np.ndarray, poses: np.ndarray) -> None:
    """Compile (or load from numba's cache) :func:`checked_pair` with the engine's argument types:
    ``shapes`` and ``poses`` read-only, as the engine's (a first compile takes seconds)."""
    point = np.zeros(3)
    checked_pair(1.0, point, point, point, shapes, 0, poses, 0, shapes, 0, poses, 0, False, 1e-6)
