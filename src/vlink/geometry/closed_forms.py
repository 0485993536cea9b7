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


def read_only(pose: np.ndarray) -> np.ndarray:
    """``pose`` as the kernels take every pose: read-only (numba compiles one version per array type,
    and the engine's poses are read-only views of its placement)."""
    if not pose.flags.writeable:
        return pose
    view = pose.view()
    view.setflags(write=False)
    return view


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels a distance engine runs, at its construction
    rather than in its first step (a first compile takes seconds)."""
    pose = read_only(np.eye(4))
    capsule_solid(0.1, 0.5, pose, True, 0.2, 0.2, 0.2, pose, True, REFINE_CONTACT)
    capsule_solid(0.1, 0.5, pose, False, 0.2, 0.5, 0.0, pose, False, REFINE_CONTACT)
    capsule_sphere(0.1, 0.5, pose, 0.2, pose, REFINE_CONTACT)
