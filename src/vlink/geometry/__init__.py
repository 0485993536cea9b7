"""Obstacles, Coal narrow phase and the distance engine (nearest points, their Jacobians, line of sight).

The names here are the ones a user of the geometry needs; the pieces of the engine
(shapes, narrow phase, tolerances, the camera's own body) are in their modules.
"""

from __future__ import annotations

from .appearing import AppearingDistances
from .camera_body import SelfOcclusionWarning, warn_if_self_occluded
from .contacts import ContactAtStartWarning, warn_if_in_contact
from .distance_query import DistanceQuery
from .engine import DistanceEngine
from .geometry_model_engine import GeometryModelQuery
from .line_of_sight import is_occluded, line_of_sight_clearance
from .narrow_phase import NarrowPair
from .obstacles import Box, Capsule, ConvexMesh, Cylinder, Obstacle, Sphere, World, as_world
from .proximity import Proximity
from .shapes import fit_capsule

__all__ = [
    "AppearingDistances",
    "as_world",
    "Box",
    "Capsule",
    "ContactAtStartWarning",
    "ConvexMesh",
    "Cylinder",
    "DistanceEngine",
    "DistanceQuery",
    "fit_capsule",
    "GeometryModelQuery",
    "is_occluded",
    "line_of_sight_clearance",
    "NarrowPair",
    "Obstacle",
    "Proximity",
    "SelfOcclusionWarning",
    "Sphere",
    "warn_if_in_contact",
    "warn_if_self_occluded",
    "World",
]
