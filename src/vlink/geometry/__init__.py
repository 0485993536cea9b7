"""Obstacles, Coal narrow phase and the distance engine (nearest points, their Jacobians, line of sight)."""

from __future__ import annotations

from .appearing import (
    AppearingDistances,
)
from .distance_query import (
    DistanceQuery,
)
from .engine import (
    DistanceEngine,
)
from .line_of_sight import (
    line_of_sight_clearance,
    is_occluded,
)
from .narrow_phase import (
    WITNESS_TOLERANCE,
    NarrowPair,
    pair_distance,
    skew,
    aabb_gaps,
    bounding_radius,
)
from .obstacles import (
    COMMON_KEYS,
    CONVEXITY_TOLERANCE,
    FLATNESS_TOLERANCE,
    Obstacle,
    Sphere,
    Box,
    Capsule,
    Cylinder,
    ConvexMesh,
    World,
    as_world,
)
from .proximity import (
    Proximity,
)
from .shapes import (
    ShapeInfo,
    describe_shape,
    fit_capsule,
    rotation_z_to,
    robot_geometry,
)
from .tolerances import (
    KINDS,
    DEFAULT_INFLUENCE,
    GJK_TOLERANCE,
    REFINE_CONTACT,
    CULL_MARGIN,
    HUGE_HALF_EXTENT,
    LWA,
    LEVI_CIVITA,
)

__all__ = [
    "aabb_gaps",
    "AppearingDistances",
    "as_world",
    "bounding_radius",
    "Box",
    "Capsule",
    "COMMON_KEYS",
    "CONVEXITY_TOLERANCE",
    "ConvexMesh",
    "CULL_MARGIN",
    "Cylinder",
    "DEFAULT_INFLUENCE",
    "describe_shape",
    "DistanceEngine",
    "DistanceQuery",
    "fit_capsule",
    "FLATNESS_TOLERANCE",
    "GJK_TOLERANCE",
    "HUGE_HALF_EXTENT",
    "is_occluded",
    "KINDS",
    "LEVI_CIVITA",
    "line_of_sight_clearance",
    "LWA",
    "NarrowPair",
    "Obstacle",
    "pair_distance",
    "Proximity",
    "REFINE_CONTACT",
    "robot_geometry",
    "rotation_z_to",
    "ShapeInfo",
    "skew",
    "Sphere",
    "WITNESS_TOLERANCE",
    "World",
]
