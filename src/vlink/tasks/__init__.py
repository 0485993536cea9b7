"""Tasks over the extended coordinates, and the stack that orders them."""

from __future__ import annotations

from typing import Any

from ..exceptions import NameNotFound
from ..virtual_link import Chain
from .closure_task import TargetClosure
from .joint_limits_task import JointLimits
from .manipulability_task import Manipulability
from .posture_task import Posture
from .relative_pose_task import RelativePose
from .stack import TaskStack
from .task import Equality, Inequality, Task
from .tracking_task import Tracking, VirtualCoordinateTask
from .visibility_task import ObstacleAvoidance, ProximityTask, Visibility

TASK_TYPES: dict[str, type[Task]] = {
    "closure": TargetClosure,
    "joint_limits": JointLimits,
    "manipulability": Manipulability,
    "obstacle_avoidance": ObstacleAvoidance,
    "posture": Posture,
    "relative_pose": RelativePose,
    "tracking": Tracking,
    "visibility": Visibility,
}


def make_task(chain: Chain, type: str, **parameters: Any) -> Task:
    """Build a task by its type name (the ``type`` of a scenario's ``[[tasks]]``).

    Raises:
        NameNotFound: unknown type; the error lists the known ones.
    """
    if type not in TASK_TYPES:
        raise NameNotFound("task type", type, TASK_TYPES)
    return TASK_TYPES[type](chain, **parameters)


__all__ = sorted(
    [
        "Equality",
        "Inequality",
        "JointLimits",
        "Manipulability",
        "ObstacleAvoidance",
        "Posture",
        "ProximityTask",
        "RelativePose",
        "TASK_TYPES",
        "TargetClosure",
        "Task",
        "TaskStack",
        "Tracking",
        "VirtualCoordinateTask",
        "Visibility",
        "make_task",
    ]
)
