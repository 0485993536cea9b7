"""The previous closed forms of vlink.geometry.narrow_phase, in Python, kept as the kernels' reference.

Copied verbatim from narrow_phase.py before the closed forms became kernels
(vlink.geometry.closed_forms), less ``_segment_to_solid``'s wrapper and ``_project`` (which
narrow_phase still has, and this module imports): tests/test_closed_forms.py checks that
the kernels give these functions' numbers. Not part of the package.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from vlink.geometry.narrow_phase import _project
from vlink.geometry.tolerances import REFINE_CONTACT


def _segment_floats(
    ax: float, ay: float, az: float, dx: float, dy: float, dz: float, kind: str, params: tuple[float, ...],
    lateral: bool = True,
) -> tuple[float, tuple[float, float, float], tuple[float, float, float], float] | None:
    """:func:`_segment_to_solid` of the segment ``a + t d``, ``0 <= t <= 1``; a minimiser on a
    cylinder's side in closed form (:func:`_lateral`) unless ``lateral`` is False."""
    box = kind == "box"
    if box:
        hx, hy, hz = params
    else:
        radius, hz = params

    def evaluate(t: float) -> tuple[float, float, tuple[float, float, float], tuple[float, float, float]]:
        """``(h(t), g(t), p(t), pi_S(p(t)))``."""
        px, py, pz = ax + t * dx, ay + t * dy, az + t * dz
        if box:
            qx, qy, qz = min(max(px, -hx), hx), min(max(py, -hy), hy), min(max(pz, -hz), hz)
        else:
            rho = math.hypot(px, py)
            qz = min(max(pz, -hz), hz)
            if rho <= radius:
                qx, qy = px, py
            else:
                scale = radius / rho
                qx, qy = px * scale, py * scale
        wx, wy, wz = px - qx, py - qy, pz - qz
        return wx * dx + wy * dy + wz * dz, math.sqrt(wx * wx + wy * wy + wz * wz), (px, py, pz), (qx, qy, qz)

    h_low, g_low, point, nearest = evaluate(0.0)
    if g_low <= REFINE_CONTACT:
        return None
    if h_low >= 0.0:
        return g_low, point, nearest, 0.0
    h_high, g_high, point, nearest = evaluate(1.0)
    if g_high <= REFINE_CONTACT:
        return None
    if h_high <= 0.0:
        return g_high, point, nearest, 1.0
    if lateral and not box and (side_found := _lateral(ax, ay, az, dx, dy, dz, radius, hz)) is not None:
        best, t = side_found
        px, py, pz = ax + t * dx, ay + t * dy, az + t * dz
        return best, (px, py, pz), _project(kind, params, px, py, pz), t
    low, high, side, t = 0.0, 1.0, 0, 0.0
    for _ in range(200):
        previous = t
        t = (low * h_high - high * h_low) / (h_high - h_low)
        if not low < t < high:  # round-off at the bracket's end
            t = 0.5 * (low + high)
        h_t, best, point, nearest = evaluate(t)
        if best <= REFINE_CONTACT:
            return None
        if h_t == 0.0 or abs(t - previous) <= 4e-16 or high - low <= 4e-16:
            break
        if h_t < 0.0:
            low, h_low = t, h_t
            if side == -1:
                h_high *= 0.5
            side = -1
        else:
            high, h_high = t, h_t
            if side == 1:
                h_low *= 0.5
            side = 1
    # The points at the minimiser: those evaluate() made at the last t.
    return best, point, nearest, t


def capsule_solid(
    radius: float, half: float, capsule: Sequence[Sequence[float]], kind: str, params: tuple[float, ...],
    solid: Sequence[Sequence[float]], lateral: bool = True,
) -> tuple[float, float, float, float, float, float, float, float, float, float] | None:
    """:func:`_capsule_to_solid` on plain floats: the poses as homogeneous matrices (4 x 4 nested
    lists, e.g. ``pose.homogeneous.tolist()``); ``(distance, H, P, v)`` flattened, or None in contact.

    The compiled engine calls this with its placement's poses read once per step, and takes
    a minimiser on a cylinder's side in closed form (``lateral``; the same points to ~1e-14);
    the reference (:func:`pair_distance`) keeps the search alone.
    """
    (_, _, ax, cx), (_, _, ay, cy), (_, _, az, cz) = capsule[0], capsule[1], capsule[2]
    (s00, s01, s02, ox), (s10, s11, s12, oy), (s20, s21, s22, oz) = solid[0], solid[1], solid[2]
    # The segment's ends in the solid's frame: S^T (c -/+ half axis - o).
    ux, uy, uz = cx - half * ax - ox, cy - half * ay - oy, cz - half * az - oz
    vx, vy, vz = cx + half * ax - ox, cy + half * ay - oy, cz + half * az - oz
    sx, sy, sz = s00 * ux + s10 * uy + s20 * uz, s01 * ux + s11 * uy + s21 * uz, s02 * ux + s12 * uy + s22 * uz
    ex, ey, ez = s00 * vx + s10 * vy + s20 * vz, s01 * vx + s11 * vy + s21 * vz, s02 * vx + s12 * vy + s22 * vz
    found = _segment_floats(sx, sy, sz, ex - sx, ey - sy, ez - sz, kind, params, lateral)
    if found is None:
        return None
    g, (px, py, pz), (qx, qy, qz), _ = found
    # Back to the world: S p + o.
    px, py, pz = s00 * px + s01 * py + s02 * pz + ox, s10 * px + s11 * py + s12 * pz + oy, s20 * px + s21 * py + s22 * pz + oz
    qx, qy, qz = s00 * qx + s01 * qy + s02 * qz + ox, s10 * qx + s11 * qy + s12 * qz + oy, s20 * qx + s21 * qy + s22 * qz + oz
    nx, ny, nz = (px - qx) / g, (py - qy) / g, (pz - qz) / g  # from the solid to the segment
    return g - radius, px - radius * nx, py - radius * ny, pz - radius * nz, qx, qy, qz, nx, ny, nz


def _lateral(ax: float, ay: float, az: float, dx: float, dy: float, dz: float, radius: float,
             half: float) -> tuple[float, float] | None:
    """``(g, t)`` of a segment's nearest point to a cylinder's side, or None when it is not on the side.

    When the segment's point nearest to the axis line, ``t*`` (inside the segment), is
    beside the side (``|z| < half``) and outside the radius, ``g >= rho - radius >= rho(t*) -
    radius = g(t*)`` everywhere: ``t*`` is the minimiser the search would find, in closed
    form. A segment within ~0.6 deg of the axis (the minimiser ill-defined) is left to the search.
    """
    across = dx * dx + dy * dy
    if not across > 1e-4 * (across + dz * dz):
        return None
    t = -(ax * dx + ay * dy) / across
    if not 0.0 < t < 1.0:
        return None
    px, py, pz = ax + t * dx, ay + t * dy, az + t * dz
    rho = math.hypot(px, py)
    if not (-half < pz < half and rho - radius > REFINE_CONTACT):
        return None
    scale = radius / rho
    wx, wy = px - px * scale, py - py * scale
    return math.sqrt(wx * wx + wy * wy), t


def capsule_sphere(
    radius: float, half: float, capsule: Sequence[Sequence[float]], sphere_radius: float,
    sphere: Sequence[Sequence[float]],
) -> tuple[float, float, float, float, float, float, float, float, float, float] | None:
    """A capsule against a sphere in closed form, as :func:`capsule_solid` returns it (the poses as
    4 x 4 nested lists; the normal from the sphere to the capsule), or None when they touch.

    Coal solves this pair in closed form too (no GJK): the segment's point nearest the centre.
    """
    (_, _, ax, cx), (_, _, ay, cy), (_, _, az, cz) = capsule[0], capsule[1], capsule[2]
    ox, oy, oz = sphere[0][3], sphere[1][3], sphere[2][3]
    along = min(max((ox - cx) * ax + (oy - cy) * ay + (oz - cz) * az, -half), half)
    px, py, pz = cx + along * ax, cy + along * ay, cz + along * az
    gx, gy, gz = px - ox, py - oy, pz - oz
    gap = math.sqrt(gx * gx + gy * gy + gz * gz)
    if gap - radius - sphere_radius <= REFINE_CONTACT:
        return None
    nx, ny, nz = gx / gap, gy / gap, gz / gap  # from the sphere to the segment
    return (gap - radius - sphere_radius, px - radius * nx, py - radius * ny, pz - radius * nz,
            ox + sphere_radius * nx, oy + sphere_radius * ny, oz + sphere_radius * nz, nx, ny, nz)


