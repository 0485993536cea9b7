"""The robot model, the extended chain of virtual links (eqs. 1-3) and the per-step kinematic state."""

from __future__ import annotations

from .robot import Robot, bundled_robot_names, example_robot_data_names, load_robot, lock_joints
from .state import State
from .virtual_link import MIN_RANGE, Chain, VirtualLink, attach_virtual_link

__all__ = [
    "attach_virtual_link",
    "bundled_robot_names",
    "Chain",
    "example_robot_data_names",
    "load_robot",
    "lock_joints",
    "MIN_RANGE",
    "Robot",
    "State",
    "VirtualLink",
]
