r"""Distances between an extended chain and a world of obstacles (Task 3, eqs. 6-9).

:class:`DistanceQuery` holds the Coal shapes of a chain's robot links, one
line-of-sight capsule per virtual link, and a :class:`~vlink.World`. Once per
control step, :meth:`DistanceQuery.update` places them at ``q`` (and the obstacles
at time ``t``) and returns a :class:`Proximity` for every pair closer than the
influence distance:

- ``kind="robot"``: a robot geometry against a world obstacle;
- ``kind="line_of_sight"``: the line of sight of a virtual link against a world
  obstacle, or against one of the robot's own links (self-occlusion;
  ``obstacle_on_robot=True``). The links that carry the camera (every geometry on
  the camera frame's parent joint) are left out, and so is every name in
  ``exclude``.

For each pair, with :math:`H` the point of the chain's body and :math:`P` the
obstacle's point, :math:`L` the signed distance, :math:`v = (H - P)/L` (from the
obstacle to the body) and :math:`J_H` the linear Jacobian of the material point
:math:`H` on its body (eq. 7, LOCAL_WORLD_ALIGNED, over the extended coordinates):

.. math:: \dot L = v^T (J_H - J_P)\,\dot\Phi - v^T \dot P_{obstacle}

``distance_rate_row`` is :math:`v^T (J_H - J_P)` (:math:`J_P = 0` for world
obstacles) and ``obstacle_rate`` is :math:`-v^T \dot P_{obstacle}` (the obstacle's
constant velocity; 0 for robot links, whose motion is in :math:`J_P`).

**Line of sight.** A capsule of radius ``line_of_sight_radius`` around the segment
from the camera to the target, rebuilt at every update with the current range (the
segment starts ``min(radius, range/2)`` in front of the camera, so that the cap
does not reach behind the camera into the links there). Its
material point is fixed on the link after pan and tilt (planar: after theta): the
point at the same distance from the camera. So the range joint's column of
:math:`J_H` is 0: the controller cannot clear the line of sight by "moving the
target" along the ray. (Where :math:`H` is on the cap at the target's end, the
true distance does depend on the range; that column is dropped there on purpose.)

**Penetration.** When two shapes overlap, :math:`L < 0` is Coal's signed distance
(the penetration depth, EPA), :math:`H` and :math:`P` are the deepest points and
:math:`v` still points from the obstacle's side to the body's, so that increasing
:math:`L` separates them. At exact contact (:math:`L = 0`) :math:`v` is Coal's
contact normal.

**Accuracy.** Sphere-sphere, sphere-capsule, sphere-box and capsule-capsule are
closed forms in Coal. A capsule (the line of sight, planar3's links, capsule
obstacles) against a box or a cylinder is refined in vlink: the distance from the
capsule's segment to the convex shape is convex along the segment, so its
stationary point is found by a bracketed root search on its exact derivative,
which gives witness points to round-off. Other pairs come from Coal's GJK/EPA
with a tight tolerance (:data:`GJK_TOLERANCE`); if Coal fails, looser settings
are tried before :class:`~vlink.CollisionError` is raised.

**Cost.** Pairs are culled with axis-aligned boxes: an AABB gap (a lower bound
of the distance) beyond the influence distance skips the narrow phase, so far
obstacles cost a few vectorised numpy operations per step.

**Geometry modes** (``collision=``): ``"capsules"`` fits a bounding capsule to
every mesh (principal axis of the vertices, smallest radius and segment that
contain them all); ``"convex"`` uses Coal's convex hull of every mesh; ``"urdf"``
uses the shapes as they are (meshes as triangle soups: slow). Primitive shapes
(the bundled robots) are kept as they are in every mode.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from ._checks import as_float, one_of
from .exceptions import CollisionError, InvalidInput, ModelMismatch, NameNotFound
from .obstacles import World, as_world
from .virtual_link import Chain

COLLISION_MODES = ("capsules", "convex", "urdf")
KINDS = ("robot", "line_of_sight")
DEFAULT_INFLUENCE = 0.5  # [m]
# Coal's GJK tolerance for pairs without a closed form [m].
GJK_TOLERANCE = 1e-12
# Below this distance [m] from the segment, the analytic refinement hands over to Coal (EPA).
REFINE_CONTACT = 1e-12
# The bounding-sphere cull keeps pairs whose lower bound is within this [m] beyond
# the influence distance (round-off of the bound never drops a reported pair).
_CULL_MARGIN = 1e-9
# An AABB that is not finite (planes, half-spaces) gets this half-extent [m] (never culled).
_HUGE = 1e300
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
# eps_ijk: (w x a)_i = eps_ijk w_j a_k, for the point Jacobians of a whole stack at once.
_LEVI_CIVITA = np.zeros((3, 3, 3))
_LEVI_CIVITA[0, 1, 2] = _LEVI_CIVITA[1, 2, 0] = _LEVI_CIVITA[2, 0, 1] = 1.0
_LEVI_CIVITA[0, 2, 1] = _LEVI_CIVITA[2, 1, 0] = _LEVI_CIVITA[1, 0, 2] = -1.0


@dataclass(frozen=True, eq=False, slots=True)
class Proximity:
    r"""One close pair of a :class:`DistanceQuery` at one update.

    Attributes:
        kind: ``"robot"`` (a robot geometry) or ``"line_of_sight"`` (a virtual link's
            line-of-sight capsule).
        body: The robot geometry's name, or the virtual link's name.
        obstacle: The world obstacle's name, or the robot geometry's name when
            ``obstacle_on_robot``.
        link: Index of the virtual link for the line of sight, ``None`` for robot pairs.
        distance: :math:`L` [m], signed: negative when the shapes overlap.
        point_body: :math:`H` in the world [m], on the body.
        point_obstacle: :math:`P` in the world [m], on the obstacle.
        normal: :math:`v = (H - P) / L`, unit, pointing from the obstacle to the body.
        jacobian: :math:`J_H` (eq. 7), 3 x nv: linear velocity of the material point
            :math:`H` of the body, LOCAL_WORLD_ALIGNED. For the line of sight the
            range column is 0.
        jacobian_obstacle: :math:`J_P`, 3 x nv, of the material point :math:`P` when
            the obstacle is a robot link; zeros for world obstacles.
        distance_rate_row: :math:`v^T (J_H - J_P)`, shape (nv,).
        obstacle_rate: :math:`-v^T \dot P` [m/s] from the obstacle's own velocity;
            :math:`\dot L = ` ``distance_rate_row @ Phi_dot + obstacle_rate``.
        obstacle_on_robot: True when the obstacle is one of the robot's links.
        fraction: Line of sight only: where :math:`H` lies between the camera (0)
            and the target (1), by projection on the segment; ``None`` otherwise.
    """

    kind: str
    body: str
    obstacle: str
    link: int | None
    distance: float
    point_body: np.ndarray
    point_obstacle: np.ndarray
    normal: np.ndarray
    jacobian: np.ndarray
    jacobian_obstacle: np.ndarray
    distance_rate_row: np.ndarray
    obstacle_rate: float
    obstacle_on_robot: bool = False
    fraction: float | None = None


# -- shapes -------------------------------------------------------------------------


@dataclass
class _Shape:
    """A Coal shape with what the narrow phase and the cull need."""

    name: str
    geometry: coal.CollisionGeometry
    kind: str  # "sphere", "box", "capsule", "cylinder" or "other"
    params: tuple[float, ...]
    aabb_center: np.ndarray  # in the shape's frame
    aabb_half: np.ndarray


def _describe(name: str, geometry: coal.CollisionGeometry) -> _Shape:
    if isinstance(geometry, coal.Sphere):
        kind, params = "sphere", (float(geometry.radius),)
    elif isinstance(geometry, coal.Box):
        kind, params = "box", tuple(float(h) for h in geometry.halfSide)
    elif isinstance(geometry, coal.Capsule):
        kind, params = "capsule", (float(geometry.radius), float(geometry.halfLength))
    elif isinstance(geometry, coal.Cylinder):
        kind, params = "cylinder", (float(geometry.radius), float(geometry.halfLength))
    else:
        kind, params = "other", ()
    geometry.computeLocalAABB()
    low = np.array(geometry.aabb_local.min_, dtype=float)
    high = np.array(geometry.aabb_local.max_, dtype=float)
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
        center, half = np.zeros(3), np.full(3, _HUGE)
    else:
        center, half = 0.5 * (low + high), 0.5 * (high - low)
    return _Shape(name, geometry, kind, params, center, half)


def fit_capsule(vertices: np.ndarray) -> tuple[float, float, pin.SE3]:
    r"""The capsule along the principal axis of ``vertices`` that contains them all.

    The axis is the vertices' first principal direction through their centroid;
    the radius is the largest distance of a vertex to that axis; the segment is the
    shortest one along the axis such that every vertex is within the radius of it.

    Returns:
        ``(radius, length, placement)``: radius and segment length [m], and the
        capsule's frame (centre, z along the axis) in the vertices' frame.
    """
    points = np.asarray(vertices, dtype=float).reshape(-1, 3)
    if points.shape[0] == 0:
        raise InvalidInput("vertices", "no vertices", "a mesh with vertices")
    centroid = points.mean(axis=0)
    centred = points - centroid
    if points.shape[0] > 1 and np.any(centred):
        axis = np.linalg.svd(centred, full_matrices=False)[2][0]
    else:
        axis = np.array([0.0, 0.0, 1.0])
    along = centred @ axis
    radial = np.linalg.norm(centred - np.outer(along, axis), axis=1)
    radius = float(radial.max())
    slack = np.sqrt(np.maximum(radius * radius - radial * radial, 0.0))
    top = float(np.max(along - slack))  # the segment must reach this far up ...
    bottom = float(np.min(along + slack))  # ... and this far down
    if top < bottom:  # a ball of the radius holds every vertex
        top = bottom = 0.5 * (top + bottom)
    center = centroid + 0.5 * (top + bottom) * axis
    rotation = _rotation_z_to(axis)
    return radius, float(top - bottom), pin.SE3(rotation, center)


def _rotation_z_to(axis: np.ndarray) -> np.ndarray:
    """A rotation whose z column is ``axis`` (unit)."""
    z = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _robot_geometry(geometry: coal.CollisionGeometry, mode: str) -> tuple[coal.CollisionGeometry, pin.SE3]:
    """The shape used for one robot geometry in a collision mode, and its extra placement."""
    if not isinstance(geometry, coal.BVHModelBase) or mode == "urdf":
        return geometry, pin.SE3.Identity()
    if mode == "capsules":
        radius, length, placement = fit_capsule(np.asarray(geometry.vertices()))
        return coal.Capsule(radius, length), placement
    geometry = geometry.clone()
    geometry.buildConvexHull(True, "Qt")
    return geometry.convex, pin.SE3.Identity()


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
        request.enable_signed_distance = True
        request.gjk_tolerance = tolerance
        request.gjk_convergence_criterion = criterion
        request.gjk_variant = variant
        request.gjk_max_iterations = 256
        request.epa_max_iterations = 256
        requests.append(request)
    return requests


_REQUESTS = _requests()


def _coal_distance(
    a: _Shape, pose_a: coal.Transform3s, b: _Shape, pose_b: coal.Transform3s
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """Signed distance, witness points on a and b, and the unit normal from a's side to b's."""
    for request in _REQUESTS:
        result = coal.DistanceResult()
        try:
            distance = coal.distance(a.geometry, pose_a, b.geometry, pose_b, request, result)
        except Exception:  # noqa: BLE001 - Coal raises its own types; try looser settings
            continue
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
            continue
        if distance > 0.0 and (a.kind, b.kind) not in _CLOSED_FORMS and (
            _gap_to_solid(a, pose_a, point_a) > WITNESS_TOLERANCE or _gap_to_solid(b, pose_b, point_b) > WITNESS_TOLERANCE
        ):
            # GJK can stop on a wrong simplex and report points that are not on the
            # shapes (seen: box vs cylinder, 3 mm instead of 133 mm); try the next setting.
            continue
        if length > 1e-12:
            sign = 1.0 if distance >= 0.0 else -1.0
            normal = np.array([sign * gx / length, sign * gy / length, sign * gz / length])
        else:
            norm = math.sqrt(nx * nx + ny * ny + nz * nz)
            if norm < 1e-12:
                continue
            normal = np.array([nx / norm, ny / norm, nz / norm])
        return float(distance), point_a, point_b, normal
    raise CollisionError(a.name, b.name, "Coal's GJK/EPA did not converge with any setting")


# Pairs Coal solves in closed form (no GJK): their witness points need no check.
_CLOSED_FORMS = frozenset(
    {("sphere", "sphere"), ("sphere", "capsule"), ("capsule", "sphere"), ("capsule", "capsule"),
     ("sphere", "box"), ("box", "sphere")}
)
# A witness point farther than this [m] from its own shape is a GJK failure.
WITNESS_TOLERANCE = 1e-6


def _gap_to_solid(shape: _Shape, pose: coal.Transform3s, point: np.ndarray) -> float:
    """Distance [m] from ``point`` (world) to the solid ``shape`` at ``pose``; 0 inside or on it.

    Only primitives can be checked this way; other shapes return 0.
    """
    x, y, z = ((point - pose.getTranslation()) @ pose.getRotation()).tolist()  # R^T (p - t)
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
    on :math:`h` finds it to round-off. Plain floats throughout: numpy's per-call
    overhead on 3-vectors is larger than this whole search.

    Returns:
        ``(g, point_on_segment, point_on_solid, t)`` (points as float triples), or
        ``None`` when the segment touches or enters the solid (the caller then asks
        Coal for the signed depth).
    """
    ax, ay, az = (float(c) for c in start)
    dx, dy, dz = (float(e) - float(s) for s, e in zip(start, end))

    def evaluate(t: float) -> tuple[float, float, tuple[float, float, float], tuple[float, float, float]]:
        px, py, pz = ax + t * dx, ay + t * dy, az + t * dz
        qx, qy, qz = _project(kind, params, px, py, pz)
        wx, wy, wz = px - qx, py - qy, pz - qz
        return wx * dx + wy * dy + wz * dz, math.sqrt(wx * wx + wy * wy + wz * wz), (px, py, pz), (qx, qy, qz)

    h_low, g_low, p_low, q_low = evaluate(0.0)
    if g_low <= REFINE_CONTACT:
        return None
    if h_low >= 0.0:
        best = (g_low, p_low, q_low, 0.0)
    else:
        h_high, g_high, p_high, q_high = evaluate(1.0)
        if g_high <= REFINE_CONTACT:
            return None
        if h_high <= 0.0:
            best = (g_high, p_high, q_high, 1.0)
        else:
            low, high, side, t = 0.0, 1.0, 0, 0.0
            best = (g_low, p_low, q_low, 0.0)
            for _ in range(200):
                previous = t
                t = (low * h_high - high * h_low) / (h_high - h_low)
                if not low < t < high:  # round-off at the bracket's end
                    t = 0.5 * (low + high)
                h_t, g_t, p_t, q_t = evaluate(t)
                if g_t <= REFINE_CONTACT:
                    return None
                best = (g_t, p_t, q_t, t)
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
    return best


def _capsule_to_solid(
    capsule: _Shape, pose_capsule: pin.SE3, solid: _Shape, pose_solid: pin.SE3
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray] | None:
    """Signed distance, witness points (world) on the capsule and on the box/cylinder, and the
    unit normal from the solid to the capsule; None if in contact.

    Scalar arithmetic on the poses' entries: a handful of numpy calls on 3-vectors
    cost more than the refinement itself.
    """
    radius, half = capsule.params
    (_, _, ax), (_, _, ay), (_, _, az) = pose_capsule.rotation.tolist()
    cx, cy, cz = pose_capsule.translation.tolist()
    (s00, s01, s02), (s10, s11, s12), (s20, s21, s22) = pose_solid.rotation.tolist()
    ox, oy, oz = pose_solid.translation.tolist()
    # The segment's ends in the solid's frame: S^T (c -/+ half axis - o).
    ux, uy, uz = cx - half * ax - ox, cy - half * ay - oy, cz - half * az - oz
    vx, vy, vz = cx + half * ax - ox, cy + half * ay - oy, cz + half * az - oz
    start = (s00 * ux + s10 * uy + s20 * uz, s01 * ux + s11 * uy + s21 * uz, s02 * ux + s12 * uy + s22 * uz)
    end = (s00 * vx + s10 * vy + s20 * vz, s01 * vx + s11 * vy + s21 * vz, s02 * vx + s12 * vy + s22 * vz)
    found = _segment_to_solid(start, end, solid.kind, solid.params)
    if found is None:
        return None
    g, (px, py, pz), (qx, qy, qz), _ = found
    # Back to the world: S p + o.
    px, py, pz = s00 * px + s01 * py + s02 * pz + ox, s10 * px + s11 * py + s12 * pz + oy, s20 * px + s21 * py + s22 * pz + oz
    qx, qy, qz = s00 * qx + s01 * qy + s02 * qz + ox, s10 * qx + s11 * qy + s12 * qz + oy, s20 * qx + s21 * qy + s22 * qz + oz
    nx, ny, nz = (px - qx) / g, (py - qy) / g, (pz - qz) / g  # from the solid to the segment
    return (
        g - radius,
        np.array((px - radius * nx, py - radius * ny, pz - radius * nz)),
        np.array((qx, qy, qz)),
        np.array((nx, ny, nz)),
    )


def _pair_distance(
    a: _Shape, pose_a: pin.SE3, b: _Shape, pose_b: pin.SE3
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


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _aabb_gaps(centers_a: np.ndarray, halves_a: np.ndarray, centers_b: np.ndarray, halves_b: np.ndarray) -> np.ndarray:
    """Euclidean gaps between every pair of AABBs (0 when they overlap): lower bounds of distances."""
    gap = np.abs(centers_a[:, None, :] - centers_b[None, :, :]) - halves_a[:, None, :] - halves_b[None, :, :]
    np.maximum(gap, 0.0, out=gap)
    return np.sqrt(np.einsum("ijk,ijk->ij", gap, gap))


def _bounding_radius(shape: _Shape) -> float:
    """Radius [m] of a sphere about the shape's AABB centre that holds the shape."""
    if shape.kind == "sphere":
        return shape.params[0]
    if shape.kind == "capsule":
        return shape.params[0] + shape.params[1]
    if shape.kind == "cylinder":
        return math.hypot(shape.params[0], shape.params[1])
    return float(np.linalg.norm(shape.aabb_half))  # box: its half-diagonal; others: the AABB's


# -- the query ----------------------------------------------------------------------

# What DistanceQuery.place sets: one placement (its q, t and radius with it).
_PLACEMENT = (
    "t", "_q", "_placed_radius", "_body_poses", "_body_centers", "_body_halves", "_los_shapes", "_los_poses",
    "_los_ranges", "_los_starts", "_los_centers", "_los_halves", "_obstacle_centers", "_obstacle_positions_t",
    "_gap_robot", "_gap_los", "_gap_self", "_los_axes", "_los_params",
)


@dataclass
class _Body:
    shape: _Shape
    joint: int
    link: str
    placement: pin.SE3  # joint frame -> shape frame


class DistanceQuery:
    r"""Distances of a chain's robot links and lines of sight to a world, once per step.

    Args:
        chain: The extended chain (:func:`vlink.attach_virtual_link`).
        world: A :class:`~vlink.World`, a sequence of obstacles, or ``None`` (only
            self-occlusion pairs then).
        collision: Robot geometry: ``"capsules"`` (default; a bounding capsule per
            mesh), ``"convex"`` (Coal convex hulls of meshes) or ``"urdf"`` (as is).
            Primitives are kept as they are in every mode.
        line_of_sight_radius: Radius [m] of every line-of-sight capsule (e.g. the
            target's size); 0 for the bare segment. Default 0.
        influence: Influence distance :math:`L_i` [m]: :meth:`update` reports the
            pairs closer than this. Default :data:`DEFAULT_INFLUENCE` (0.5 m);
            ``math.inf`` reports every pair.
        exclude: Names of robot links or collision geometries that never occlude a
            line of sight (added to the links that carry each camera).
        robot_pairs: Report robot-link x obstacle pairs (default True).
        line_of_sight_pairs: Report line-of-sight pairs (default True).

    Raises:
        InvalidInput: bad ``collision``, radius or influence, or ``chain`` not a Chain.
        NameNotFound: a name in ``exclude`` that is neither a link nor a geometry.
    """

    def __init__(
        self,
        chain: Chain,
        world: World | Sequence[Any] | None = None,
        collision: str = "capsules",
        line_of_sight_radius: float = 0.0,
        influence: float = DEFAULT_INFLUENCE,
        exclude: Iterable[str] = (),
        robot_pairs: bool = True,
        line_of_sight_pairs: bool = True,
    ) -> None:
        if not isinstance(chain, Chain):
            raise InvalidInput("chain", type(chain).__name__, "a vlink Chain (vlink.attach_virtual_link)")
        self.chain = chain
        self.model = chain.model
        self.world = as_world(world)
        self.collision = one_of("collision", collision, COLLISION_MODES)
        self.line_of_sight_radius = as_float("line_of_sight_radius", line_of_sight_radius, nonnegative=True)
        if isinstance(influence, bool) or not isinstance(influence, (int, float, np.floating, np.integer)) or not (
            influence > 0.0
        ):
            raise InvalidInput("influence", influence, "a distance > 0 [m] (math.inf for every pair)")
        self.influence = float(influence)
        self.robot_pairs = bool(robot_pairs)
        self.line_of_sight_pairs = bool(line_of_sight_pairs)
        self._data = self.model.createData()

        # Robot bodies.
        self._bodies: list[_Body] = []
        for geometry_object in chain.collision_model.geometryObjects:
            geometry, extra = _robot_geometry(geometry_object.geometry, self.collision)
            frame = self.model.frames[geometry_object.parentFrame] if geometry_object.parentFrame < len(
                self.model.frames
            ) else None
            link = frame.name if frame is not None else self.model.names[geometry_object.parentJoint]
            self._bodies.append(
                _Body(
                    _describe(geometry_object.name, geometry),
                    int(geometry_object.parentJoint),
                    link,
                    geometry_object.placement * extra,
                )
            )
        names = {body.shape.name for body in self._bodies} | {body.link for body in self._bodies}
        excluded_names = []
        for name in exclude if not isinstance(exclude, str) else [exclude]:
            if name not in names:
                raise NameNotFound("robot link or geometry", name, names, hint="exclude takes link or geometry names")
            excluded_names.append(name)
        self.exclude = tuple(excluded_names)

        # Per virtual link: the joint after pan/tilt (theta), and the robot bodies it may meet.
        self._los_mask = np.ones((len(chain.links), len(self._bodies)), dtype=bool)
        self._los_joint = []
        for k, link in enumerate(chain.links):
            camera_joint = self.model.frames[link.camera_frame_id].parentJoint
            for i, body in enumerate(self._bodies):
                if body.joint == camera_joint or body.shape.name in self.exclude or body.link in self.exclude:
                    self._los_mask[k, i] = False
            self._los_joint.append(int(link.joint_ids[-2]))
        self._los_names = [link.name for link in chain.links]

        # World obstacles, with AABBs at t = 0.
        self._obstacles = [_describe(str(obstacle.name), obstacle.make_shape()) for obstacle in self.world]
        count = len(self._obstacles)
        self._obstacle_rotations = np.array([obstacle.rotation for obstacle in self.world]).reshape(count, 3, 3)
        self._obstacle_positions = np.array([obstacle.position for obstacle in self.world]).reshape(count, 3)
        self._obstacle_velocities = np.array([obstacle.velocity for obstacle in self.world]).reshape(count, 3)
        centers = np.zeros((count, 3))
        halves = np.zeros((count, 3))
        for j, shape in enumerate(self._obstacles):
            rotation = self._obstacle_rotations[j]
            centers[j] = rotation @ shape.aabb_center + self._obstacle_positions[j]
            halves[j] = np.abs(rotation) @ shape.aabb_half
        self._obstacle_centers0, self._obstacle_halves = centers, halves

        # Per shape: a bounding sphere (centre = the AABB's, in the shape's frame) for
        # the second cull of update(); AABB centres and half-extents, stacked.
        self._body_aabb_centers = np.array([body.shape.aabb_center for body in self._bodies]).reshape(-1, 3)
        self._body_aabb_halves = np.array([body.shape.aabb_half for body in self._bodies]).reshape(-1, 3)
        self._body_radii = np.array([_bounding_radius(body.shape) for body in self._bodies])
        self._obstacle_radii = np.array([_bounding_radius(shape) for shape in self._obstacles])

        self.proximities: tuple[Proximity, ...] = ()
        self.t = 0.0
        self._placed = False
        self._placed_radius = self.line_of_sight_radius
        self._q: np.ndarray | None = None
        self._data_step: pin.Data | None = None
        self._previous: dict[str, Any] | None = None

    # -- descriptions ---------------------------------------------------------------
    @property
    def body_names(self) -> list[str]:
        """Names of the robot's collision geometries, in order."""
        return [body.shape.name for body in self._bodies]

    def occluders(self, link: int | str = 0) -> list[str]:
        """Robot geometries that can occlude a virtual link's line of sight."""
        k = self._link_index(link)
        return [body.shape.name for i, body in enumerate(self._bodies) if self._los_mask[k, i]]

    def _link_index(self, link: int | str | None) -> int:
        virtual_link = self.chain.link(link if link is not None else 0)
        return self.chain.links.index(virtual_link)

    # -- per step -------------------------------------------------------------------
    def place(self, q: Any, t: float = 0.0, data: pin.Data | None = None, jacobians: bool = False) -> None:
        """Place every shape for ``q`` at time ``t`` [s] and cull pairs by AABB (no narrow phase).

        Args:
            q: Extended configuration (size ``chain.model.nq``).
            t: Time [s] for moving obstacles.
            data: Pinocchio data of ``chain.model`` on which ``forwardKinematics`` (and,
                for Jacobians, ``computeJointJacobians``) already ran for ``q``; ``None``
                computes them on the query's own data.
            jacobians: Compute joint Jacobians too (only when ``data`` is None).
        """
        q = self.chain.check_q(q)
        t = as_float("t", t)
        if data is not None and (not isinstance(data, pin.Data) or len(data.oMi) != self.model.njoints):
            raise ModelMismatch(f"data does not belong to chain.model ({self.model.njoints} joints)")
        # The shapes' placement depends on q, t and the radius alone: placed again at
        # the same ones (the simulator's occlusion test, then its log, at the true q),
        # only the kinematics the Jacobians come from are brought up to date.
        same = (
            self._placed
            and t == self.t
            and self.line_of_sight_radius == self._placed_radius
            and np.array_equal(q, self._q)
        )
        if not same and self._placed:
            # One placement before the last is kept too: a query shared by the
            # simulator's camera and log (at the true q) and the controller (at the
            # measured q, which differs when there is noise) then never places the
            # same (q, t) twice in a step.
            previous = self._previous
            current = {name: getattr(self, name) for name in _PLACEMENT}
            if (
                previous is not None
                and t == previous["t"]
                and self.line_of_sight_radius == previous["_placed_radius"]
                and np.array_equal(q, previous["_q"])
            ):
                for name, value in previous.items():
                    setattr(self, name, value)
                same = True
                # The kinematics at hand are of the other q: none for this placement
                # (only update() reads them, and it always passes or computes them).
                self._data_step = None
            self._previous = current
        self.t = t
        if data is None:
            if jacobians:
                data = self._data
                pin.computeJointJacobians(self.model, data, q)
            elif not same:
                data = self._data
                pin.forwardKinematics(self.model, data, q)
            else:
                data = self._data_step  # kinematics of this q already; no Jacobian is read
        self._data_step = data
        self._q = q
        self._jacobian_cache: dict[int, np.ndarray] = {}
        if same:
            return
        self._placed_radius = self.line_of_sight_radius

        self._body_poses = [data.oMi[body.joint] * body.placement for body in self._bodies]
        if self._bodies:
            # Every body's world AABB at once: R c + p and |R| h (c, h in the shape's frame).
            rotations = np.array([pose.rotation for pose in self._body_poses])
            translations = np.array([pose.translation for pose in self._body_poses])
            body_centers = np.einsum("bij,bj->bi", rotations, self._body_aabb_centers) + translations
            body_halves = np.einsum("bij,bj->bi", np.abs(rotations), self._body_aabb_halves)
        else:
            body_centers = body_halves = np.zeros((0, 3))
        self._body_centers, self._body_halves = body_centers, body_halves

        # Line-of-sight capsules, resized to the current range.
        radius = self.line_of_sight_radius
        self._los_shapes, self._los_poses, self._los_ranges, self._los_starts = [], [], [], []
        los_centers = np.zeros((len(self.chain.links), 3))
        los_halves = np.zeros((len(self.chain.links), 3))
        for k, link in enumerate(self.chain.links):
            r = max(float(q[link.q_indices[-1]]), 0.0)
            joint_pose = data.oMi[self._los_joint[k]]
            # The segment starts `radius` in front of the camera so that its cap does
            # not reach behind the camera (into the links right behind it).
            near = min(radius, 0.5 * r)
            middle, half = 0.5 * (near + r), 0.5 * (r - near)
            if link.kind == "spatial":
                local = pin.SE3(np.eye(3), np.array([0.0, 0.0, middle]))
            else:  # theta about z, r along x: turn the capsule's z onto x
                local = pin.SE3(np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]), np.array([middle, 0.0, 0.0]))
            pose = joint_pose * local
            shape = _Shape(link.name, coal.Capsule(radius, 2.0 * half), "capsule", (radius, half), np.zeros(3), np.zeros(3))
            start = joint_pose.translation.copy()
            axis = pose.rotation[:, 2]
            los_centers[k] = pose.translation
            los_halves[k] = half * np.abs(axis) + radius
            self._los_shapes.append(shape)
            self._los_poses.append(pose)
            self._los_ranges.append(r)
            self._los_starts.append(start)
        self._los_centers, self._los_halves = los_centers, los_halves
        # Stacked for the culls and the fractions: axes, half-lengths, radii.
        self._los_axes = np.array([pose.rotation[:, 2] for pose in self._los_poses]).reshape(-1, 3)
        self._los_params = np.array([shape.params for shape in self._los_shapes]).reshape(-1, 2)

        # World obstacles at time t, and the AABB lower bounds of every pair.
        self._obstacle_centers = self._obstacle_centers0 + self._obstacle_velocities * self.t
        self._obstacle_positions_t = self._obstacle_positions + self._obstacle_velocities * self.t
        self._gap_robot = _aabb_gaps(body_centers, body_halves, self._obstacle_centers, self._obstacle_halves)
        self._gap_los = _aabb_gaps(los_centers, los_halves, self._obstacle_centers, self._obstacle_halves)
        self._gap_self = _aabb_gaps(los_centers, los_halves, body_centers, body_halves)
        self._gap_self[~self._los_mask] = np.inf
        self._placed = True

    def update(self, q: Any, t: float = 0.0, data: pin.Data | None = None) -> tuple[Proximity, ...]:
        """Every pair closer than the influence distance, at ``q`` and time ``t`` [s].

        Args:
            q: Extended configuration.
            t: Time [s] (moving obstacles are at ``position + velocity * t``).
            data: Pinocchio data of ``chain.model`` on which ``computeJointJacobians``
                (which runs forward kinematics) already ran for ``q`` (e.g.
                :class:`vlink.State`'s); ``None`` computes it here.

        Returns:
            The :class:`Proximity` of every active pair (also kept in ``proximities``),
            robot pairs first, then line-of-sight pairs, each sorted by distance.
        """
        self.place(q, t, data, jacobians=True)
        limit = self.influence
        # Narrow phase first, then every close pair's Jacobians at once (_proximities):
        # one getJointJacobian per distinct joint and stacked products, instead of
        # small numpy calls per pair.
        # A close pair: (link or None, body index, other index, on_robot, narrow result).
        close: list[tuple[int | None, int, int, bool, tuple[float, np.ndarray, np.ndarray, np.ndarray]]] = []
        if self.robot_pairs:
            bodies, obstacles = np.nonzero(self._gap_robot < limit)
            if bodies.size:
                # Second cull, by bounding spheres: |c_a - c_b| - r_a - r_b is a lower
                # bound of the distance too, much tighter than the AABB gap for slanted
                # links; a pair it puts beyond the influence distance cannot be reported.
                gaps = self._body_centers[bodies] - self._obstacle_centers[obstacles]
                bounds = np.sqrt(np.einsum("ij,ij->i", gaps, gaps)) - self._body_radii[bodies] - self._obstacle_radii[obstacles]
                keep = bounds < limit + _CULL_MARGIN
                for i, j in zip(bodies[keep].tolist(), obstacles[keep].tolist()):
                    found = self._narrow_robot(i, j)
                    if found[0] < limit:
                        close.append((None, i, j, False, found))
        robot_count = len(close)
        if self.line_of_sight_pairs:
            for k, j in zip(*self._los_candidates(self._gap_los, self._obstacle_centers, self._obstacle_radii, limit)):
                found = self._narrow_los(k, j, on_robot=False)
                if found[0] < limit:
                    close.append((k, k, j, False, found))
            for k, i in zip(*self._los_candidates(self._gap_self, self._body_centers, self._body_radii, limit)):
                found = self._narrow_los(k, i, on_robot=True)
                if found[0] < limit:
                    close.append((k, k, i, True, found))
        found_all = self._proximities(close)
        found_robot = sorted(found_all[:robot_count], key=lambda p: p.distance)
        found_los = sorted(found_all[robot_count:], key=lambda p: p.distance)
        self.proximities = tuple(found_robot + found_los)
        return self.proximities

    def _stacked_point_jacobians(self, joints: list[int], points: np.ndarray) -> np.ndarray:
        r"""Linear Jacobians (LOCAL_WORLD_ALIGNED) of points fixed on joints' bodies, stacked (n x 3 x nv).

        The same as :meth:`_point_jacobian` per point, :math:`J_H = J_{lin} - [H - p_j]_\times J_{ang}`
        (eq. 7), with one ``getJointJacobian`` per distinct joint and the cross
        products of the whole stack in one ``einsum`` (joint 0, the universe, gives zeros).
        """
        count = len(joints)
        stacked = np.zeros((count, 6, self.model.nv))
        origins = np.zeros((count, 3))
        data, cache = self._data_step, self._jacobian_cache
        for n, joint in enumerate(joints):
            if joint != 0:
                jacobian = cache.get(joint)
                if jacobian is None:
                    jacobian = cache[joint] = pin.getJointJacobian(self.model, data, joint, LWA)
                stacked[n] = jacobian
                origins[n] = data.oMi[joint].translation
        # [w]_x J_ang = w x (each column of J_ang): eps_ijk w_j a_kc.
        return stacked[:, :3] - np.einsum("ijk,pj,pkc->pic", _LEVI_CIVITA, points - origins, stacked[:, 3:])

    def _proximities(
        self, close: list[tuple[int | None, int, int, bool, tuple[float, np.ndarray, np.ndarray, np.ndarray]]]
    ) -> list[Proximity]:
        """The :class:`Proximity` of every close pair, Jacobians computed for all of them at once."""
        if not close:
            return []
        count = len(close)
        joints = [self._bodies[i].joint if k is None else self._los_joint[k] for k, i, _, _, _ in close]
        points = [found[1] for *_, found in close]
        # The robot-side points of self-occlusion pairs go in the same stack.
        on_robot = [n for n, entry in enumerate(close) if entry[3]]
        joints += [self._bodies[close[n][2]].joint for n in on_robot]
        points += [close[n][4][2] for n in on_robot]
        stacked = self._stacked_point_jacobians(joints, np.array(points))
        jacobians = stacked[:count]
        jacobians_obstacle = np.zeros_like(jacobians)
        if on_robot:
            jacobians_obstacle[on_robot] = stacked[count:]
        normals = np.array([found[3] for *_, found in close])
        rate_rows = np.einsum("pi,pij->pj", normals, jacobians - jacobians_obstacle)
        proximities = []
        for n, (k, i, j, robot, (distance, point_body, point_obstacle, normal)) in enumerate(close):
            rate = 0.0 if robot else -float(normal @ self._obstacle_velocities[j])
            if k is None:
                body, obstacle, fraction = self._bodies[i].shape.name, self._obstacles[j].name, None
            else:
                body = self._los_names[k]
                obstacle = self._bodies[j].shape.name if robot else self._obstacles[j].name
                r = self._los_ranges[k]
                along = float((point_body - self._los_starts[k]) @ self._los_axes[k])
                fraction = min(max(along / r, 0.0), 1.0) if r > 0.0 else 0.0
            proximities.append(
                Proximity(
                    "robot" if k is None else "line_of_sight", body, obstacle, k, distance, point_body,
                    point_obstacle, normal, jacobians[n], jacobians_obstacle[n], rate_rows[n], rate, robot, fraction,
                )
            )
        return proximities

    def _los_candidates(
        self, gap: np.ndarray, centers: np.ndarray, radii: np.ndarray, limit: float
    ) -> tuple[list[int], list[int]]:
        """Pairs (link, other) that pass the AABB cull and the bounding-sphere cull:
        the distance from the sphere's centre to the line of sight's segment, minus
        both radii, is a lower bound of the pair's distance."""
        links, others = np.nonzero(gap < limit)
        if not links.size:
            return [], []
        axes = self._los_axes[links]
        middles = self._los_centers[links]
        halves = self._los_params[links, 1]
        radius = self._los_params[links, 0]
        offsets = centers[others] - middles
        along = np.clip(np.einsum("ij,ij->i", offsets, axes), -halves, halves)
        off_axis = offsets - along[:, None] * axes
        bounds = np.sqrt(np.einsum("ij,ij->i", off_axis, off_axis)) - radius - radii[others]
        keep = bounds < limit + _CULL_MARGIN
        return links[keep].tolist(), others[keep].tolist()

    def closest(self, kind: str | None = None) -> Proximity | None:
        """The closest pair of the last update (of one ``kind`` if given), or None."""
        if kind is not None:
            one_of("kind", kind, KINDS)
        candidates = [p for p in self.proximities if kind is None or p.kind == kind]
        return min(candidates, key=lambda p: p.distance) if candidates else None

    # -- clearances (exact minima, not limited to the influence distance) -------------
    def line_of_sight_clearance(self, link: int | str = 0, obstacles: bool = True, robot: bool = True) -> float:
        """Signed distance [m] from a line of sight to the nearest obstacle or robot link.

        Uses the placement of the last :meth:`place` or :meth:`update`. ``<= 0`` when
        the line of sight is blocked; ``math.inf`` when there is nothing to meet.

        Args:
            link: The virtual link.
            obstacles: Count the world's obstacles (default True).
            robot: Count the robot's own links (default True). Links right behind the
                camera (a wrist) set this clearance to their constant distance to the
                camera; ``robot=False`` gives the clearance to the world alone.
        """
        self._require_placed()
        k = self._link_index(link)
        gaps_los = self._gap_los[k] if obstacles else np.full_like(self._gap_los[k], np.inf)
        gaps_self = self._gap_self[k] if robot else np.full_like(self._gap_self[k], np.inf)
        bounds = np.concatenate([gaps_los, gaps_self])
        count = len(self._obstacles)

        def distance(index: int) -> float:
            if index < count:
                return self._narrow_los(k, index, on_robot=False)[0]
            return self._narrow_los(k, index - count, on_robot=True)[0]

        return _branch_and_bound(bounds, distance)

    def robot_clearance(self) -> float:
        """Signed distance [m] from the robot's links to the nearest world obstacle (``math.inf`` if none)."""
        self._require_placed()
        bounds = self._gap_robot.ravel()
        count = max(len(self._obstacles), 1)
        return _branch_and_bound(bounds, lambda index: self._narrow_robot(index // count, index % count)[0])

    def is_occluded(self, link: int | str | None = None) -> bool:
        """True when a line of sight (any, or the given link's) touches or enters an obstacle or robot link.

        Uses the placement of the last :meth:`place` or :meth:`update`.
        """
        self._require_placed()
        links = range(len(self.chain.links)) if link is None else [self._link_index(link)]
        for k in links:
            for j in np.nonzero(self._gap_los[k] <= 0.0)[0]:
                if self._narrow_los(k, int(j), on_robot=False)[0] <= 0.0:
                    return True
            for i in np.nonzero(self._gap_self[k] <= 0.0)[0]:
                if self._narrow_los(k, int(i), on_robot=True)[0] <= 0.0:
                    return True
        return False

    def _require_placed(self) -> None:
        if not self._placed:
            raise InvalidInput("query state", "not placed", "a call to update(q) or place(q) first")

    # -- pairs ----------------------------------------------------------------------
    def _obstacle_pose(self, j: int) -> pin.SE3:
        return pin.SE3(self._obstacle_rotations[j], self._obstacle_positions_t[j])

    def _narrow_robot(self, i: int, j: int) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        return _pair_distance(self._bodies[i].shape, self._body_poses[i], self._obstacles[j], self._obstacle_pose(j))

    def _narrow_los(self, k: int, index: int, on_robot: bool) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        if on_robot:
            other, pose = self._bodies[index].shape, self._body_poses[index]
        else:
            other, pose = self._obstacles[index], self._obstacle_pose(index)
        return _pair_distance(self._los_shapes[k], self._los_poses[k], other, pose)

    def _point_jacobian(self, joint: int, point: np.ndarray) -> np.ndarray:
        """Linear Jacobian (LOCAL_WORLD_ALIGNED) of the point ``point`` fixed on joint ``joint``'s body.

        One point at a time: the reference that :meth:`_stacked_point_jacobians` is tested against.
        """
        if joint == 0:
            return np.zeros((3, self.model.nv))
        if joint not in self._jacobian_cache:
            self._jacobian_cache[joint] = pin.getJointJacobian(self.model, self._data_step, joint, LWA)
        jacobian = self._jacobian_cache[joint]
        offset = point - self._data_step.oMi[joint].translation
        return jacobian[:3] - _skew(offset) @ jacobian[3:]

    def __repr__(self) -> str:
        return (
            f"DistanceQuery({self.chain.robot.name!r}, {len(self._bodies)} robot shapes, "
            f"{len(self.chain.links)} lines of sight, {len(self.world)} obstacles, collision={self.collision!r}, "
            f"influence={self.influence})"
        )


def _branch_and_bound(bounds: np.ndarray, distance: Any) -> float:
    """Smallest ``distance(i)`` over the pairs, visiting them by increasing lower bound."""
    best = math.inf
    for index in np.argsort(bounds, kind="stable"):
        if not bounds[index] < best:
            break
        best = min(best, distance(int(index)))
    return best


# -- helpers ------------------------------------------------------------------------

_CACHE_SIZE = 8


def _cached_query(chain: Chain, world: Any, radius: float) -> DistanceQuery:
    """A query for (chain, world, radius), reused across calls when ``world`` is a World."""
    if not isinstance(world, World):
        return DistanceQuery(chain, world, line_of_sight_radius=radius, robot_pairs=False)
    cache = world._query_cache
    for entry in cache:
        if entry[0] is chain and entry[1] == radius:
            return entry[2]
    query = DistanceQuery(chain, world, line_of_sight_radius=radius, robot_pairs=False)
    cache.append((chain, radius, query))
    del cache[:-_CACHE_SIZE]
    return query


def line_of_sight_clearance(
    chain: Chain, world: World | Sequence[Any] | None, q: Any, radius: float = 0.0, link: int | str = 0, t: float = 0.0
) -> float:
    """Signed distance [m] from a virtual link's line of sight to the nearest obstacle or robot link.

    The line of sight is the capsule of ``radius`` [m] from the camera to the target
    (the robot links that carry the camera excluded). ``<= 0`` when it is blocked;
    ``math.inf`` when there is nothing it could meet.

    Args:
        chain: The extended chain.
        world: The obstacles (a :class:`~vlink.World`, a sequence, or None).
        q: Extended configuration.
        radius: Radius of the line-of-sight capsule [m], default 0 (the segment).
        link: Index or name of the virtual link.
        t: Time [s] for moving obstacles.
    """
    query = _cached_query(chain, world, as_float("radius", radius, nonnegative=True))
    query.place(q, t)
    return query.line_of_sight_clearance(link)


def is_occluded(
    chain: Chain,
    world: World | Sequence[Any] | None,
    q: Any,
    link: int | str | None = None,
    radius: float = 0.0,
    t: float = 0.0,
) -> bool:
    """True when a line of sight (every link's, or the given one's) is blocked.

    Blocked: the capsule of ``radius`` [m] from the camera to the target touches or
    enters a world obstacle, or one of the robot's own links other than those that
    carry the camera. Usable as :class:`vlink.SimulatedCamera`'s occlusion test:
    ``lambda q, link: vlink.is_occluded(chain, world, q, link=link)``.
    """
    query = _cached_query(chain, world, as_float("radius", radius, nonnegative=True))
    query.place(q, t)
    return query.is_occluded(link)
