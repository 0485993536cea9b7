"""A vlink robot as a MuJoCo model: the URDF import shared by the scene and by mink users.

:func:`robot_spec` reads the robot's URDF through :func:`vlink.mujoco.urdf.prepare_urdf`
(fixed-joint bodies kept, masses of massless links bounded, no ``balanceinertia``, the
omni base's joints added) into an ``MjSpec``: URDF mimic equalities removed (the joints
are independent, as in Pinocchio) and vlink's capsules (cylinders named ``*capsule``)
made MuJoCo capsules. :class:`vlink.mujoco.MujocoScene` builds on it; for mink (or any
kinematics-only use), :func:`build_mujoco_model` compiles it with the world's obstacles
as static geoms. Joints keep Pinocchio's names: match them with
:class:`vlink.mujoco.joints.JointMap`.
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np

from vlink.exceptions import InvalidInput
from vlink.geometry.obstacles import Box, Capsule, ConvexMesh, Cylinder, Sphere, World
from vlink.model.robot import Robot
from vlink.model.virtual_link import Chain

from .errors import MujocoModelError
from .urdf import MujocoUrdf, prepare_urdf

# Contact bits (contype, conaffinity): robot <-> obstacles only.
ROBOT_BITS = (2, 1)
OBSTACLE_BITS = (1, 2)
# Geom groups: 1 robot visuals (MuJoCo's URDF importer), 2 scene; 5 hidden obstacles.
SCENE_GROUP = 2
HIDDEN_GROUP = 5
OBSTACLE_RGBA = (0.72, 0.68, 0.6, 1.0)
# What build_mujoco_model's ``geometry`` takes: robot geometry kept.
GEOMETRY = ("collision", "none")


def robot_spec(robot: Robot, *, visuals: bool = True, collisions: bool = True) -> tuple[Any, MujocoUrdf]:
    """The ``MjSpec`` of ``robot`` (see the module's docstring), and the URDF it came from.

    Raises:
        ModelFileError: the URDF cannot be read.
        MujocoModelError: MuJoCo refuses it (names the link when MuJoCo does).
    """
    import mujoco

    urdf = prepare_urdf(robot, visuals=visuals, collisions=collisions)
    try:
        spec = mujoco.MjSpec.from_string(urdf.text)
    except ValueError as error:
        raise model_error(urdf.source, error) from error
    for equality in list(spec.equalities):  # URDF mimic joints: independent in Pinocchio
        spec.delete(equality)
    for geom in spec.geoms:
        if geom.name in urdf.capsules and geom.type == mujoco.mjtGeom.mjGEOM_CYLINDER:
            geom.type = mujoco.mjtGeom.mjGEOM_CAPSULE  # same radius, same half-length of the segment
    return spec, urdf


def compile_spec(spec: Any, source: str) -> Any:
    """``spec.compile()``, MuJoCo's refusal as a :class:`MujocoModelError` naming ``source``."""
    try:
        return spec.compile()
    except ValueError as error:
        raise model_error(source, error) from error


def model_error(source: str, error: Exception) -> MujocoModelError:
    """MuJoCo's compiler error as a :class:`MujocoModelError`, with the link it names."""
    message = str(error)
    match = re.search(r"Element name '([^']*)'", message)
    reason = message.splitlines()[0].removeprefix("Error: ") if message else type(error).__name__
    return MujocoModelError(source, match.group(1) if match else "", reason)


def add_obstacle(spec: Any, obstacle: Any, *, mocap: bool) -> None:
    """Add a vlink obstacle as a geom ``obstacle:{name}``.

    ``mocap=True``: the geom of a mocap body of the same name (the scene moves it, see
    ``MujocoScene.place``), at the obstacle's position; ``False``: a static geom of the
    world body at the obstacle's pose at t = 0.
    """
    import mujoco

    name = f"obstacle:{obstacle.name}"
    common: dict[str, Any] = dict(name=name, rgba=list(OBSTACLE_RGBA), contype=OBSTACLE_BITS[0],
                                  conaffinity=OBSTACLE_BITS[1], group=SCENE_GROUP)
    if mocap:
        body = spec.worldbody.add_body(name=name, mocap=True, pos=obstacle.position.tolist())
    else:
        body = spec.worldbody
        pose = obstacle.pose_at(0.0)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(pose.rotation).reshape(-1))
        common.update(pos=pose.translation.tolist(), quat=quat.tolist())
    if isinstance(obstacle, Sphere):
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[obstacle.radius, 0, 0], **common)
    elif isinstance(obstacle, Box):
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=(np.asarray(obstacle.size) / 2).tolist(), **common)
    elif isinstance(obstacle, Capsule):  # vlink's length: between the cap centres; MuJoCo's size[1]: half of it
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[obstacle.radius, obstacle.length / 2, 0], **common)
    elif isinstance(obstacle, Cylinder):
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[obstacle.radius, obstacle.length / 2, 0], **common)
    elif isinstance(obstacle, ConvexMesh):  # MuJoCo takes the convex hull of the vertices
        spec.add_mesh(name=name, uservert=np.asarray(obstacle.vertices).reshape(-1).tolist())
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name, **common)
    else:
        raise InvalidInput("obstacle", type(obstacle).__name__, "a vlink Sphere, Box, Capsule, Cylinder or ConvexMesh")


def build_mujoco_model(robot: Robot | Chain, world: World | None = None, geometry: str = "collision") -> Any:
    """A compiled ``mujoco.MjModel`` of a vlink robot, for mink or any kinematics-only use.

    No target, cameras, actuators, floor or lights (that is :class:`vlink.mujoco.MujocoScene`).

    Args:
        robot: A :class:`vlink.Robot` (or a :class:`vlink.Chain`, for its robot).
        world: Obstacles to add as static geoms ``obstacle:{name}`` of the world body, at
            their pose at t = 0 (moving obstacles do not move in the model), or ``None``.
        geometry: ``"collision"``: the robot's collision geometry, no visuals;
            ``"none"``: no robot geometry (kinematics only).

    Returns:
        The model; its joints have the Pinocchio model's names (match them with
        ``JointMap(robot.model, model)``).

    Raises:
        InvalidInput: not a Robot or Chain, a bad ``geometry``, world or obstacle.
        ModelFileError: the URDF cannot be read; MujocoModelError: MuJoCo refuses it.
    """
    if isinstance(robot, Chain):
        robot = robot.robot
    if not isinstance(robot, Robot):
        raise InvalidInput("robot", type(robot).__name__, "a vlink Robot (vlink.load_robot) or Chain")
    if geometry not in GEOMETRY:
        raise InvalidInput("geometry", geometry, " or ".join(repr(g) for g in GEOMETRY))
    if world is not None and not isinstance(world, World):
        raise InvalidInput("world", type(world).__name__, "a vlink.World or None")
    spec, urdf = robot_spec(robot, visuals=False, collisions=geometry == "collision")
    for obstacle in world if world is not None else ():
        add_obstacle(spec, obstacle, mocap=False)
    return compile_spec(spec, urdf.source)
