"""The robot model, the extended chain of virtual links (eqs. 1-3) and the per-step kinematic state."""

from __future__ import annotations

from .robot import (
    URDF_DIR,
    MOBILE_BASES,
    OMNI_BASE_POSITION_LIMIT,
    OMNI_BASE_YAW_LIMIT,
    OMNI_BASE_LINEAR_VELOCITY,
    OMNI_BASE_YAW_VELOCITY,
    bundled_robot_names,
    example_robot_data_names,
    Robot,
    load_robot,
)
from .state import (
    LWA,
    State,
)
from .virtual_link import (
    KINDS,
    MIN_RANGE,
    POLE_TOLERANCE,
    PLANE_TOLERANCE,
    DEFAULT_FOV,
    DEFAULT_DEPTH_RANGE,
    VirtualLink,
    Chain,
    attach_virtual_link,
)

__all__ = [
    "attach_virtual_link",
    "bundled_robot_names",
    "Chain",
    "DEFAULT_DEPTH_RANGE",
    "DEFAULT_FOV",
    "example_robot_data_names",
    "KINDS",
    "load_robot",
    "LWA",
    "MIN_RANGE",
    "MOBILE_BASES",
    "OMNI_BASE_LINEAR_VELOCITY",
    "OMNI_BASE_POSITION_LIMIT",
    "OMNI_BASE_YAW_LIMIT",
    "OMNI_BASE_YAW_VELOCITY",
    "PLANE_TOLERANCE",
    "POLE_TOLERANCE",
    "Robot",
    "State",
    "URDF_DIR",
    "VirtualLink",
]
