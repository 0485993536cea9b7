r"""The camera's own body: the robot links a line of sight never meets as an occluder.

A line of sight starts at its camera's origin. A robot link that holds that origin
inside (or on) its collision shape in every pose "occludes" the target whatever the
robot does: a UR5's ``tool0`` lies inside ``wrist_2_link``'s bounding capsule, and a
camera reported "occluded" on every step never sees the target, so the robot never
moves. Such links are the camera's own body. The rule, per virtual link, that
:class:`vlink.DistanceQuery` applies (one mask of line-of-sight x robot pairs):

1. the links that carry the camera (their geometry is on the camera frame's joint,
   rigid with the camera) are left out, as they always were;
2. so are the links whose collision shape (in the query's ``collision`` mode)
   **contains or touches the camera's origin** (distance <= the line-of-sight radius
   + :data:`TOUCH_TOLERANCE`) **in every pose**: every joint on the kinematic path
   between the link and the camera leaves the origin where it is relative to the link
   (a revolute joint whose axis passes through the origin, within
   :data:`AXIS_TOLERANCE`). Then the distance from the origin to the link is the same
   in every configuration, so it is checked once, at the chain's neutral configuration.
   A link that touches the camera only in some poses (a Panda's hand folded against its
   elbow) stays a possible occluder: there the robot can and must move;
3. the names given in ``exclude`` (``robot.line_of_sight_exclude`` in a scenario).

The visibility task's :data:`vlink.tasks.visibility_task.CAMERA_END_FRACTION` is the
other end of the same problem for the pairs that remain: a pair whose nearest point is
at the camera end measures how close something is to the camera, not whether it cuts the
line of sight, and the task leaves it to obstacle avoidance. The rule here removes the
pairs that could only ever read "blocked" (the occlusion test included), that one only
the rows the virtual link cannot act on.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from vlink.geometry.narrow_phase import pair_distance
from vlink.geometry.shapes import ShapeInfo, describe_shape
from vlink.geometry.tolerances import LWA

# The camera's origin "touches" a shape within this distance [m] beyond the line of sight's radius.
TOUCH_TOLERANCE = 1e-6
# A joint's axis passes through the camera's origin when the origin's velocity from that
# joint is below this [m/s per rad/s] (the URDFs' printed decimals).
AXIS_TOLERANCE = 1e-6

_POINT = describe_shape("camera origin", coal.Sphere(0.0))


def _path_joints(model: pin.Model, a: int, b: int) -> list[int]:
    """The joints on the tree path between joints ``a`` and ``b`` (each moves one of them relative to the other)."""
    def ancestors(joint: int) -> list[int]:
        chain = [joint]
        while joint != 0:
            joint = int(model.parents[joint])
            chain.append(joint)
        return chain

    up_a, up_b = ancestors(a), ancestors(b)
    common = next(joint for joint in up_a if joint in up_b)
    return [j for j in up_a[: up_a.index(common)] + up_b[: up_b.index(common)] if j != 0]


def _fixes_point(model: pin.Model, data: pin.Data, joint: int, point: np.ndarray) -> bool:
    """True when moving ``joint`` alone leaves ``point`` (on either side of it) in place."""
    jacobian = pin.getJointJacobian(model, data, joint, LWA)
    start, size = model.joints[joint].idx_v, model.joints[joint].nv
    for column in range(start, start + size):
        linear, angular = jacobian[:3, column], jacobian[3:, column]
        velocity = linear + np.cross(angular, point - data.oMi[joint].translation)
        if np.linalg.norm(velocity) > AXIS_TOLERANCE:
            return False
    return True


def camera_body(
    model: pin.Model,
    neutral: np.ndarray,
    camera_frame_id: int,
    bodies: Sequence[tuple[int, ShapeInfo, pin.SE3]],
    radius: float,
) -> list[bool]:
    """Which bodies belong to the camera's own body (rules 1 and 2 of the module docstring).

    Args:
        model: The chain's model.
        neutral: A configuration of it (the chain's neutral one).
        camera_frame_id: The virtual link's camera frame.
        bodies: ``(joint, shape, placement joint -> shape)`` per robot collision body.
        radius: The line of sight's radius [m].

    Returns:
        One flag per body: True when the line of sight never counts it.
    """
    data = model.createData()
    pin.computeJointJacobians(model, data, neutral)
    pin.updateFramePlacements(model, data)
    camera_joint = int(model.frames[camera_frame_id].parentJoint)
    origin = data.oMf[camera_frame_id].translation.copy()
    point_pose = pin.SE3(np.eye(3), origin)
    fixed: dict[int, bool] = {}
    flags = []
    for joint, shape, placement in bodies:
        if joint == camera_joint:
            flags.append(True)
            continue
        if joint not in fixed:
            fixed[joint] = all(_fixes_point(model, data, j, origin) for j in _path_joints(model, joint, camera_joint))
        if not fixed[joint]:
            flags.append(False)
            continue
        distance = pair_distance(shape, data.oMi[joint] * placement, _POINT, point_pose)[0]
        flags.append(bool(distance <= radius + TOUCH_TOLERANCE))
    return flags


def excluded_names(bodies: Sequence[tuple[str, str]], mask_row: Any) -> list[str]:
    """What a line of sight leaves out, for logs and metrics: a link's name when all of its
    geometries are left out, else the names of the geometries left out (``bodies``: (link,
    geometry) per body; ``mask_row``: True where the body is kept)."""
    names: list[str] = []
    for link, geometry in bodies:
        if any(keep for (other, _), keep in zip(bodies, mask_row) if other == link):
            left_out = [g for (other, g), keep in zip(bodies, mask_row) if other == link and not keep]
            names += [g for g in left_out if g not in names]
        elif link not in names:
            names.append(link)
    return names


class SelfOcclusionWarning(UserWarning):
    """The robot's own links hide the target at the start of a run (see :func:`warn_if_self_occluded`)."""


def robot_blockers(engine: Any, q: Any, t: float = 0.0, link: int | str = 0) -> list[str]:
    """The robot links (names, in order) that block a virtual link's line of sight at ``q``.

    Args:
        engine: A distance engine of the chain (:class:`vlink.DistanceQuery` or
            :class:`vlink.AppearingDistances`): its exclusions apply.
        q: Extended configuration.
        t: Time [s] (moving and appearing obstacles).
        link: The virtual link.
    """
    engine.place(q, t)
    if not engine.is_occluded(link):
        return []
    chain = engine.chain
    model = chain.model
    link_of = {str(o.name): str(model.frames[o.parentFrame].name) if o.parentFrame < len(model.frames)
               else str(model.names[o.parentJoint]) for o in chain.collision_model.geometryObjects}
    found: list[str] = []
    for name in engine.blockers(link):
        if name in link_of and link_of[name] not in found:
            found.append(link_of[name])
    return found


def warn_if_self_occluded(engine: Any, q: Any, t: float = 0.0) -> list[str]:
    """Warn (:class:`SelfOcclusionWarning`) when the robot itself hides the target at ``q``, naming the links.

    A target hidden by the robot's own body at the first step is hidden on every step
    when the camera cannot move out of it (a camera inside a link's collision shape that
    the rule of this module does not catch): the run then sees nothing and the robot never
    moves, which a user should hear about before it, not from the metrics. Returns the
    names of the blocking links (empty when none).
    """
    blocking: list[str] = []
    for k, virtual_link in enumerate(engine.chain.links):
        found = robot_blockers(engine, q, t, k)
        if found:
            warnings.warn(
                f"the line of sight of {virtual_link.name!r} (camera {virtual_link.camera_frame!r}) starts blocked "
                f"by the robot's own link(s) {', '.join(found)}: the target is hidden at the first step. Move the "
                "camera (robot.camera, robot.camera_offset), choose robot.collision = \"convex\" or \"urdf\" "
                "(bounding capsules are larger than the links), or leave the links out with "
                "robot.line_of_sight_exclude.",
                SelfOcclusionWarning,
                stacklevel=3,
            )
            blocking += [name for name in found if name not in blocking]
    return blocking
