r"""Robot collision shapes as the distance engine uses them: capsules fitted to meshes, URDF shapes, their bounds."""

from __future__ import annotations

from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from vlink.exceptions import InvalidInput
from vlink.geometry.tolerances import HUGE_HALF_EXTENT


@dataclass
class ShapeInfo:
    """A Coal shape with what the narrow phase and the cull need."""

    name: str
    geometry: coal.CollisionGeometry
    kind: str  # "sphere", "box", "capsule", "cylinder" or "other"
    params: tuple[float, ...]
    aabb_center: np.ndarray  # in the shape's frame
    aabb_half: np.ndarray


def describe_shape(name: str, geometry: coal.CollisionGeometry) -> ShapeInfo:
    params: tuple[float, ...]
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
        center, half = np.zeros(3), np.full(3, HUGE_HALF_EXTENT)
    else:
        center, half = 0.5 * (low + high), 0.5 * (high - low)
    return ShapeInfo(name, geometry, kind, params, center, half)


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
    rotation = rotation_z_to(axis)
    return radius, float(top - bottom), pin.SE3(rotation, center)


def rotation_z_to(axis: np.ndarray) -> np.ndarray:
    """A rotation whose z column is ``axis`` (unit)."""
    z = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def robot_geometry(geometry: coal.CollisionGeometry, mode: str) -> tuple[coal.CollisionGeometry, pin.SE3]:
    """The shape used for one robot geometry in a collision mode, and its extra placement."""
    if not isinstance(geometry, coal.BVHModelBase) or mode == "urdf":
        return geometry, pin.SE3.Identity()
    if mode == "capsules":
        radius, length, placement = fit_capsule(np.asarray(geometry.vertices()))
        return coal.Capsule(radius, length), placement
    geometry = geometry.clone()
    geometry.buildConvexHull(True, "Qt")
    return geometry.convex, pin.SE3.Identity()


