r"""The narrow phase: Coal distances with checked witness points, and closed-form refinements of the line-of-sight segment against solids."""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from vlink.exceptions import CollisionError
from vlink.geometry.shapes import ShapeInfo
from vlink.geometry.tolerances import GJK_TOLERANCE, REFINE_CONTACT

# -- narrow phase -------------------------------------------------------------------


def _requests() -> list[coal.DistanceRequest]:
    settings = (
        (GJK_TOLERANCE, coal.Default, coal.DefaultGJK),
        (1e-9, coal.Default, coal.NesterovAcceleration),
        (1e-6, coal.Default, coal.DefaultGJK),
    )
    requests = []
    for tolerance, criterion, variant in settings:
        request = coal.DistanceRequest()
        configure(request, tolerance, criterion, variant)
        requests.append(request)
    return requests


def configure(
    request: coal.DistanceRequest, tolerance: float = GJK_TOLERANCE, criterion: Any = coal.Default,
    variant: Any = coal.DefaultGJK,
) -> None:
    """Set a Coal distance request as the narrow phase's first setting (signed, GJK to ``tolerance``).

    The compiled engine sets every pair of its ``pin.GeometryData`` so, which makes its
    ``pin.computeDistance`` the same call as this module's first attempt.
    """
    request.enable_signed_distance = True
    # No warm start: pin.GeometryData's requests start GJK from the last result's
    # direction (the deprecated flag below, which pinocchio sets), which moves where GJK
    # stops: witness points then differ from a cold start by up to 1e-4 m.
    request.gjk_initial_guess = coal.GJKInitialGuess.DefaultGuess
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        request.enable_cached_gjk_guess = False
    request.gjk_tolerance = tolerance
    request.gjk_convergence_criterion = criterion
    request.gjk_variant = variant
    request.gjk_max_iterations = 256
    request.epa_max_iterations = 256


_REQUESTS = _requests()


def _coal_distance(
    a: ShapeInfo, pose_a: coal.Transform3s, b: ShapeInfo, pose_b: coal.Transform3s
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """Signed distance, witness points on a and b, and the unit normal from a's side to b's."""
    for request in _REQUESTS:
        result = coal.DistanceResult()
        try:
            distance = coal.distance(a.geometry, pose_a, b.geometry, pose_b, request, result)
        except Exception:  # noqa: BLE001 - Coal raises its own types; try looser settings
            continue
        found = checked(a, pose_a.getRotation(), pose_a.getTranslation(), b, pose_b.getRotation(),
                        pose_b.getTranslation(), distance, result)
        if found is not None:
            return found
    raise CollisionError(a.name, b.name, "Coal's GJK/EPA did not converge with any setting")


def checked(
    a: ShapeInfo, rotation_a: np.ndarray, translation_a: np.ndarray, b: ShapeInfo, rotation_b: np.ndarray,
    translation_b: np.ndarray, distance: float, result: coal.DistanceResult,
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray] | None:
    """A Coal result as (distance, point on a, point on b, unit normal from a to b), or None
    when it fails the checks (not finite, witness points off their shapes, no normal): the
    caller then tries another setting (:func:`pair_distance` does)."""
    point_a = result.getNearestPoint1()
    point_b = result.getNearestPoint2()
    # Scalar checks (a few numpy calls on 3-vectors cost more than the Coal call).
    ax, ay, az = point_a.tolist()
    gx, gy, gz = (point_b - point_a).tolist()
    nx, ny, nz = result.normal.tolist()
    length = math.sqrt(gx * gx + gy * gy + gz * gz)
    if not (
        math.isfinite(distance)
        and abs(distance) < 1e299
        and math.isfinite(ax + ay + az + gx + gy + gz + nx + ny + nz)
        and abs(length - abs(distance)) <= 1e-6 + 1e-6 * abs(distance)
    ):
        return None
    if distance > 0.0 and (a.kind, b.kind) not in _CLOSED_FORMS and (
        _gap_to_solid(a, rotation_a, translation_a, point_a) > WITNESS_TOLERANCE
        or _gap_to_solid(b, rotation_b, translation_b, point_b) > WITNESS_TOLERANCE
    ):
        # GJK can stop on a wrong simplex and report points that are not on the
        # shapes (seen: box vs cylinder, 3 mm instead of 133 mm); try the next setting.
        return None
    if length > 1e-12:
        sign = 1.0 if distance >= 0.0 else -1.0
        normal = np.array([sign * gx / length, sign * gy / length, sign * gz / length])
    else:
        norm = math.sqrt(nx * nx + ny * ny + nz * nz)
        if norm < 1e-12:
            return None
        normal = np.array([nx / norm, ny / norm, nz / norm])
    return float(distance), point_a, point_b, normal


# Pairs Coal solves in closed form (no GJK): their witness points need no check.
_CLOSED_FORMS = frozenset(
    {("sphere", "sphere"), ("sphere", "capsule"), ("capsule", "sphere"), ("capsule", "capsule"),
     ("sphere", "box"), ("box", "sphere")}
)
# A witness point farther than this [m] from its own shape is a GJK failure.
WITNESS_TOLERANCE = 1e-6


def _gap_to_solid(shape: ShapeInfo, rotation: np.ndarray, translation: np.ndarray, point: np.ndarray) -> float:
    """Distance [m] from ``point`` (world) to the solid ``shape`` at ``(rotation, translation)``; 0 inside or on it.

    Only primitives can be checked this way; other shapes return 0.
    """
    if shape.kind not in ("sphere", "capsule", "box", "cylinder"):
        return 0.0
    # R^T (p - t) on floats (numpy's per-call overhead on 3-vectors is most of the cost; this
    # feeds only the check against WITNESS_TOLERANCE, never a result).
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rotation.tolist()
    px, py, pz = point.tolist()
    tx, ty, tz = translation.tolist()
    dx, dy, dz = px - tx, py - ty, pz - tz
    x, y, z = dx * r00 + dy * r10 + dz * r20, dx * r01 + dy * r11 + dz * r21, dx * r02 + dy * r12 + dz * r22
    if shape.kind == "sphere":
        return max(math.sqrt(x * x + y * y + z * z) - shape.params[0], 0.0)
    if shape.kind == "capsule":
        radius, half = shape.params
        zc = min(max(z, -half), half)
        return max(math.sqrt(x * x + y * y + (z - zc) ** 2) - radius, 0.0)
    if shape.kind in ("box", "cylinder"):
        px, py, pz = _project(shape.kind, shape.params, x, y, z)
        return math.sqrt((x - px) ** 2 + (y - py) ** 2 + (z - pz) ** 2)
    return 0.0


def _project(kind: str, params: tuple[float, ...], x: float, y: float, z: float) -> tuple[float, float, float]:
    """Closest point of a solid box or cylinder (local frame) to the point (x, y, z)."""
    if kind == "box":
        hx, hy, hz = params
        return (min(max(x, -hx), hx), min(max(y, -hy), hy), min(max(z, -hz), hz))
    radius, half = params
    rho = math.hypot(x, y)
    qz = min(max(z, -half), half)
    if rho <= radius:
        return (x, y, qz)
    scale = radius / rho
    return (x * scale, y * scale, qz)


def _segment_to_solid(
    start: Sequence[float], end: Sequence[float], kind: str, params: tuple[float, ...]
) -> tuple[float, tuple[float, float, float], tuple[float, float, float], float] | None:
    r"""Closest points of a segment and a solid box/cylinder, both in the solid's frame.

    :math:`g(t) = d(p(t), S)` is convex along the segment and :math:`C^1` where
    positive, with :math:`g'(t) = (p - \pi_S(p))^T d / g`. The sign of
    :math:`h(t) = (p - \pi_S(p))^T d` brackets the minimiser; Illinois' regula falsi
    on :math:`h` finds it to round-off. Plain floats throughout, the projection inlined
    and the points those of the last evaluation (the minimiser's): numpy's per-call
    overhead on 3-vectors (and Python's on small tuples) is larger than the search itself.

    Returns:
        ``(g, point_on_segment, point_on_solid, t)`` (points as float triples), or
        ``None`` when the segment touches or enters the solid (the caller then asks
        Coal for the signed depth).
    """
    ax, ay, az = (float(c) for c in start)
    dx, dy, dz = (float(e) - float(s) for s, e in zip(start, end))
    return _segment_floats(ax, ay, az, dx, dy, dz, kind, params, lateral=False)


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


def _capsule_to_solid(
    capsule: ShapeInfo, pose_capsule: pin.SE3, solid: ShapeInfo, pose_solid: pin.SE3
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray] | None:
    """Signed distance, witness points (world) on the capsule and on the box/cylinder, and the
    unit normal from the solid to the capsule; None if in contact (:func:`capsule_solid`)."""
    radius, half = capsule.params
    found = capsule_solid(radius, half, pose_capsule.homogeneous.tolist(), solid.kind, solid.params,
                          pose_solid.homogeneous.tolist(), lateral=False)
    if found is None:
        return None
    return found[0], np.array(found[1:4]), np.array(found[4:7]), np.array(found[7:10])


@dataclass(frozen=True)
class NarrowPair:
    """One narrow-phase evaluation: the two Coal shapes and where they were.

    What :class:`vlink.DistanceQuery` records (``record_pairs``) so that a benchmark
    can replay a step's distances as bare ``coal.distance`` calls (the compiled
    floor of the step) without wrapping vlink's functions. A line-of-sight capsule
    against a box or cylinder is refined in Python, not by Coal; it is recorded all
    the same, as the one Coal call that could answer it.

    Attributes:
        name_a, name_b: The shapes' names (robot geometry, line of sight, obstacle).
        geometry_a, geometry_b: The Coal geometries.
        pose_a, pose_b: Their placements in the world (``coal.Transform3s``).
    """

    name_a: str
    geometry_a: coal.CollisionGeometry
    pose_a: coal.Transform3s
    name_b: str
    geometry_b: coal.CollisionGeometry
    pose_b: coal.Transform3s

    @classmethod
    def of(cls, a: ShapeInfo, pose_a: pin.SE3, b: ShapeInfo, pose_b: pin.SE3) -> NarrowPair:
        """The record of ``pair_distance(a, pose_a, b, pose_b)`` (the poses copied)."""
        return cls(a.name, a.geometry, coal.Transform3s(pose_a.rotation, pose_a.translation),
                   b.name, b.geometry, coal.Transform3s(pose_b.rotation, pose_b.translation))


def pair_distance(
    a: ShapeInfo, pose_a: pin.SE3, b: ShapeInfo, pose_b: pin.SE3
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """Signed distance L, witness points H (on a) and P (on b), and v = (H - P)/L (from b to a)."""
    if a.kind == "capsule" and b.kind in ("box", "cylinder"):
        found = _capsule_to_solid(a, pose_a, b, pose_b)
        if found is not None:
            return found
    elif b.kind == "capsule" and a.kind in ("box", "cylinder"):
        found = _capsule_to_solid(b, pose_b, a, pose_a)
        if found is not None:
            distance, point_b, point_a, normal = found
            return distance, point_a, point_b, -normal
    distance, point_a, point_b, normal = _coal_distance(
        a, coal.Transform3s(pose_a.rotation, pose_a.translation), b, coal.Transform3s(pose_b.rotation, pose_b.translation)
    )
    return distance, point_a, point_b, -normal


def skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def aabb_gaps(centers_a: np.ndarray, halves_a: np.ndarray, centers_b: np.ndarray, halves_b: np.ndarray) -> np.ndarray:
    """Euclidean gaps between every pair of AABBs (0 when they overlap): lower bounds of distances."""
    gap = np.abs(centers_a[:, None, :] - centers_b[None, :, :]) - halves_a[:, None, :] - halves_b[None, :, :]
    np.maximum(gap, 0.0, out=gap)
    return np.sqrt(np.einsum("ijk,ijk->ij", gap, gap))


def bounding_radius(shape: ShapeInfo) -> float:
    """Radius [m] of a sphere about the shape's AABB centre that holds the shape."""
    if shape.kind == "sphere":
        return shape.params[0]
    if shape.kind == "capsule":
        return shape.params[0] + shape.params[1]
    if shape.kind == "cylinder":
        return math.hypot(shape.params[0], shape.params[1])
    return float(np.linalg.norm(shape.aabb_half))  # box: its half-diagonal; others: the AABB's


def branch_and_bound(bounds: np.ndarray, distance: Any) -> float:
    """Smallest ``distance(i)`` over the pairs, visiting them by increasing lower bound."""
    best = math.inf
    for index in np.argsort(bounds, kind="stable"):
        if not bounds[index] < best:
            break
        best = min(best, distance(int(index)))
    return best

