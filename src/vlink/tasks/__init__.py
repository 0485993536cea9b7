"""Tasks over the extended coordinates, and the stack that orders them."""

from __future__ import annotations

from typing import Any

from vlink import vocabulary
from vlink.exceptions import NameNotFound
from vlink.model.virtual_link import Chain
from vlink.tasks.closure_task import TargetClosure
from vlink.tasks.joint_limits_task import JointLimits
from vlink.tasks.manipulability_task import Manipulability
from vlink.tasks.posture_task import Posture
from vlink.tasks.relative_pose_task import RelativePose
from vlink.tasks.search_task import Search
from vlink.tasks.stack import TaskStack
from vlink.tasks.task import Equality, Inequality, Task
from vlink.tasks.tracking_task import Tracking, VirtualCoordinateTask
from vlink.tasks.visibility_task import ObstacleAvoidance, ProximityTask, Visibility

# The class of each task type of vlink.vocabulary.TASK_TYPES, in that order.
_CLASSES: tuple[type[Task], ...] = (
    TargetClosure, Tracking, RelativePose, Visibility, ObstacleAvoidance, JointLimits, Posture, Manipulability, Search,
)
TASK_TYPES: dict[str, type[Task]] = dict(zip(vocabulary.TASK_TYPES, _CLASSES, strict=True))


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
        "Search",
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
