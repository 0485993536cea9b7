r"""The narrow phase: Coal distances with checked witness points, and closed-form refinements of the line-of-sight segment against solids."""

from __future__ import annotations

import math
import warnings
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
    if distance > 0.0 and (a.kind, b.kind) not in COAL_CLOSED_FORMS and (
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
COAL_CLOSED_FORMS = frozenset(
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


def capsule_solid(
    radius: float, half: float, capsule: np.ndarray, kind: str, params: tuple[float, ...], solid: np.ndarray,
    lateral: bool = True,
) -> tuple[float, float, float, float, float, float, float, float, float, float] | None:
    """A capsule against a box or cylinder in closed form (:func:`vlink.geometry.closed_forms.capsule_solid`):
    the poses as 4 x 4 homogeneous arrays (e.g. ``pose.homogeneous``); ``(distance, H, P, v)``
    flattened, v from the solid to the capsule, or None in contact.

    ``lateral``: a minimiser on a cylinder's side in closed form (the compiled engine's
    choice; the same points to ~1e-14); the reference (:func:`pair_distance`) keeps the
    search alone.
    """
    # Imported here: the kernels' module imports numba, which `import vlink` does not pay for.
    from vlink.geometry import closed_forms

    found = closed_forms.capsule_solid(radius, half, closed_forms.read_only(capsule), *closed_forms.solid(kind, params),
                                       closed_forms.read_only(solid), lateral, REFINE_CONTACT)
    return found[1:] if found[0] else None


def capsule_sphere(
    radius: float, half: float, capsule: np.ndarray, sphere_radius: float, sphere: np.ndarray,
) -> tuple[float, float, float, float, float, float, float, float, float, float] | None:
    """A capsule against a sphere in closed form (:func:`vlink.geometry.closed_forms.capsule_sphere`),
    as :func:`capsule_solid` returns it (v from the sphere to the capsule), or None when they touch."""
    from vlink.geometry import closed_forms

    found = closed_forms.capsule_sphere(radius, half, closed_forms.read_only(capsule), sphere_radius,
                                        closed_forms.read_only(sphere), REFINE_CONTACT)
    return found[1:] if found[0] else None


def _capsule_to_solid(
    capsule: ShapeInfo, pose_capsule: pin.SE3, solid: ShapeInfo, pose_solid: pin.SE3
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray] | None:
    """Signed distance, witness points (world) on the capsule and on the box/cylinder, and the
    unit normal from the solid to the capsule; None if in contact (:func:`capsule_solid`)."""
    radius, half = capsule.params
    found = capsule_solid(radius, half, pose_capsule.homogeneous, solid.kind, solid.params, pose_solid.homogeneous,
                          lateral=False)
    if found is None:
        return None
    return found[0], np.array(found[1:4]), np.array(found[4:7]), np.array(found[7:10])


@dataclass(frozen=True)
class NarrowPair:
    """One narrow-phase evaluation: the two Coal shapes and where they were.

    What :class:`vlink.DistanceQuery` records (``record_pairs``) so that a benchmark
    can replay a step's distances as bare ``coal.distance`` calls (the compiled
    floor of the step) without wrapping vlink's functions. A line-of-sight capsule
    against a box or cylinder is refined in closed form (:mod:`vlink.geometry.closed_forms`),
    not by Coal; it is recorded all the same, as the one Coal call that could answer it.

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

