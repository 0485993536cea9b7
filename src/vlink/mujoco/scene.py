"""The MuJoCo scene of a vlink setup: robot, obstacles, target, floor, lights and cameras.

One :class:`MujocoScene` holds the MjModel and MjData that the plant steps and the
rendered camera draws, so the images always show the plant's state.

Conventions:

- the robot comes from its URDF (:func:`vlink.mujoco.urdf.prepare_urdf`); joints are
  matched to Pinocchio's by name (:class:`vlink.mujoco.joints.JointMap`);
- one MuJoCo camera per virtual link, in the body of the camera frame's parent joint at
  the frame's placement. vlink's spatial camera frame looks along +z with x right and
  y down; a MuJoCo camera looks along -z with y up, so the MuJoCo camera is the vlink
  frame turned by pi about x. A planar link's frame looks along x with z normal to the
  plane: its optical frame is (x right = -y, y down = -z, z forward = x). ``fovy`` is
  MuJoCo's vertical field of view: the link's vertical ``fov`` (spatial); a planar
  link's is set by the camera from its horizontal ``fov`` and the image's aspect;
- the target is a matte sphere on a mocap body (moved kinematically, no collisions);
- obstacles are mocap bodies too, so moving ones follow ``obstacle.pose_at(t)``; one
  with an appear time is hidden (not drawn, no contacts) before it;
- robot links collide with obstacles only (no self-collision, no floor contact: the
  URDF links overlap at joints, and the base stands on the floor);
- shadows and multisampling are off: with them a frame costs ~600 ms on a software
  renderer instead of a few ms.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from vlink.exceptions import InvalidInput
from vlink.geometry.obstacles import World
from vlink.model.virtual_link import Chain
from vlink.validation import as_colour, as_float, as_vector

from .errors import MujocoModelError
from .joints import JointMap
from .robot_model import (
    HIDDEN_GROUP,
    OBSTACLE_BITS,
    ROBOT_BITS,
    SCENE_GROUP,
    add_obstacle,
    compile_spec,
    robot_spec,
)

# Rotation from a vlink planar camera frame to its optical frame (columns: the optical
# x right, y down, z forward axes in the planar frame).
OPTICAL_FROM_PLANAR = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
# MuJoCo camera axes in the optical frame: R_x(pi).
MUJOCO_FROM_OPTICAL = np.diag([1.0, -1.0, -1.0])
# Default reflected rotor inertia of a joint when the robot gives none [kg m^2 or kg].
DEFAULT_ARMATURE = 0.01
# Corke's Puma 560 (Robotics Toolbox, models.DH.Puma560): motor inertia Jm [kg m^2] times
# gear ratio G squared, the samm arm's reflected armature [kg m^2].
PUMA560_ARMATURE = {
    f"puma_joint{i + 1}": jm * g * g
    for i, (jm, g) in enumerate(
        zip((200e-6, 200e-6, 200e-6, 33e-6, 33e-6, 33e-6), (62.6111, 107.815, 53.7063, 76.0364, 71.923, 76.686))
    )
}


class MujocoScene:
    """MjModel + MjData of a chain's robot in a world, with a target and one camera per link.

    Args:
        chain: The extended chain (its robot is loaded in MuJoCo; each virtual link gets a camera).
        world: The obstacles (:class:`vlink.World`), or ``None``.
        appear_times: One time [s] (or ``None``: present from the start) per obstacle;
            an obstacle is hidden before its time. ``None``: all present.
        target_radius: Radius of the target sphere [m], > 0.
        target_rgb: Its colour, 3 numbers in [0, 1].
        target_position: Its initial position [m] (default 1 m in front of the first camera's
            parent origin, i.e. anywhere: the plant moves it).
        timestep: Physics time step [s].
        armature: Reflected rotor inertia per joint name [kg m^2 or kg]; default the
            Pinocchio model's ``armature`` where > 0, Corke's values for samm's Puma,
            else :data:`DEFAULT_ARMATURE`.
        floor: Draw a floor (a plane at z = 0 with a coarse grid; no contacts).

    Raises:
        InvalidInput: a bad argument (named).
        MujocoModelError: MuJoCo refuses the robot (names the link, e.g. a non-physical inertia).
        JointNotFound: a joint of the Pinocchio model is missing in MuJoCo.
    """

    def __init__(
        self,
        chain: Chain,
        world: World | None = None,
        *,
        appear_times: Sequence[float | None] | None = None,
        target_radius: float = 0.05,
        target_rgb: Any = (0.9, 0.08, 0.08),
        target_position: Any = (1.0, 0.0, 1.0),
        timestep: float = 0.002,
        armature: dict[str, float] | None = None,
        floor: bool = True,
    ) -> None:
        import mujoco

        if not isinstance(chain, Chain):
            raise InvalidInput("chain", type(chain).__name__, "a vlink.Chain (vlink.attach_virtual_link)")
        world = World() if world is None else world
        if not isinstance(world, World):
            raise InvalidInput("world", type(world).__name__, "a vlink.World or None")
        self.chain, self.world, self.robot = chain, world, chain.robot
        self.target_radius = as_float("target_radius", target_radius, positive=True, unit="m")
        self.target_rgb = as_colour("target_rgb", target_rgb)
        start = as_vector("target_position", target_position, 3)
        self.timestep = as_float("timestep", timestep, positive=True, unit="s")
        self.appear_times = _appear_times(appear_times, len(world))

        spec, urdf = robot_spec(self.robot)
        self.fallbacks = urdf.fallbacks
        spec.option.timestep = self.timestep
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        spec.visual.quality.shadowsize = 0
        spec.visual.quality.offsamples = 0
        spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
        spec.visual.headlight.diffuse = [0.45, 0.45, 0.45]
        spec.visual.headlight.specular = [0.0, 0.0, 0.0]
        for body in spec.bodies:
            if body.name != "world":
                body.gravcomp = 1.0
        for geom in spec.geoms:  # only the robot's exist yet
            if geom.contype or geom.conaffinity:
                geom.contype, geom.conaffinity = ROBOT_BITS
        self._set_armature(spec, armature)
        self.camera_names = self._add_cameras(spec)
        self._add_environment(spec, start, floor)
        for joint in spec.joints:
            position = spec.add_actuator(name=f"{joint.name}_position", target=joint.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            position.set_to_position(kp=1.0)
            velocity = spec.add_actuator(name=f"{joint.name}_velocity", target=joint.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            velocity.set_to_velocity(kv=1.0)
        self.spec = spec
        self.model = compile_spec(spec, urdf.source)
        self.model.actuator_gainprm[:, 0] = 0.0  # passive until a plant sets its gains
        self.model.actuator_biasprm[:, 1:3] = 0.0
        self.data = mujoco.MjData(self.model)
        self.joint_map = JointMap(self.robot.model, self.model)
        self.position_actuators = np.array([self.model.actuator(f"{n}_position").id for n in self.joint_map.names])
        self.velocity_actuators = np.array([self.model.actuator(f"{n}_velocity").id for n in self.joint_map.names])
        self.camera_ids = tuple(self.model.camera(name).id for name in self.camera_names)
        self._target_mocap = int(self.model.body_mocapid[self.model.body("vlink_target").id])
        self._obstacle_mocap = [int(self.model.body_mocapid[self.model.body(f"obstacle:{o.name}").id]) for o in world]
        self._obstacle_geom = [self.model.geom(f"obstacle:{o.name}").id for o in world]
        self._present = [True] * len(world)
        self.target_geom = self.model.geom("vlink_target").id
        self.set_robot(self.robot.neutral())
        self.place(0.0, start)

    # -- building ---------------------------------------------------------------------
    def _set_armature(self, spec, armature: dict[str, float] | None) -> None:
        model = self.robot.model
        given = {} if armature is None else dict(armature)
        for name, value in given.items():
            as_float(f"armature[{name!r}]", value, nonnegative=True, unit="kg m^2 or kg")
        for joint in spec.joints:
            if joint.name in given:
                joint.armature = float(given[joint.name])
                continue
            index = model.joints[model.getJointId(joint.name)].idx_v if model.existJointName(joint.name) else None
            from_model = float(model.armature[index]) if index is not None else 0.0
            if from_model > 0.0:
                joint.armature = from_model
            elif self.robot.name == "samm" and joint.name in PUMA560_ARMATURE:
                joint.armature = PUMA560_ARMATURE[joint.name]
            else:
                joint.armature = DEFAULT_ARMATURE

    def _add_cameras(self, spec) -> tuple[str, ...]:
        import mujoco

        model = self.robot.model
        names = []
        for link in self.chain.links:
            # The chain's camera frame (its camera_offset included): its joint is the
            # robot's joint of the same index, the chain's joints coming after the robot's.
            frame = self.chain.model.frames[link.camera_frame_id]
            parent = int(frame.parentJoint)
            body = spec.worldbody if parent == 0 else spec.body(_joint_body(spec, model.names[parent]))
            optical = OPTICAL_FROM_PLANAR if link.kind == "planar" else np.eye(3)
            rotation = frame.placement.rotation @ optical @ MUJOCO_FROM_OPTICAL
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation).reshape(-1))
            name = f"vlink_camera:{link.name}"
            body.add_camera(name=name, pos=frame.placement.translation.tolist(), quat=quat.tolist(),
                            fovy=float(link.fov[1] if link.kind == "spatial" else link.fov[0]))
            names.append(name)
        return tuple(names)

    def _add_environment(self, spec, start: np.ndarray, floor: bool) -> None:
        import mujoco

        world_body = spec.worldbody
        world_body.add_light(name="vlink_sun", pos=[0.0, 0.0, 5.0], dir=[0.3, 0.2, -1.0], diffuse=[0.55, 0.55, 0.55],
                             specular=[0.0, 0.0, 0.0], castshadow=False, type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
        if floor:
            spec.add_texture(name="vlink_grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                             builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, rgb1=[0.36, 0.38, 0.4],
                             rgb2=[0.44, 0.46, 0.48], width=64, height=64)
            spec.add_material(name="vlink_grid", textures=["", "vlink_grid"], texrepeat=[10.0, 10.0])
            world_body.add_geom(name="vlink_floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[10.0, 10.0, 2.0],
                                material="vlink_grid", contype=0, conaffinity=0, group=SCENE_GROUP)
        spec.add_material(name="vlink_target", rgba=[*self.target_rgb.tolist(), 1.0], specular=0.0, shininess=0.0,
                          reflectance=0.0)
        target = world_body.add_body(name="vlink_target", mocap=True, pos=start.tolist())
        target.add_geom(name="vlink_target", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[self.target_radius, 0, 0],
                        material="vlink_target", contype=0, conaffinity=0, group=SCENE_GROUP)
        for obstacle in self.world:
            add_obstacle(spec, obstacle, mocap=True)

    # -- state ------------------------------------------------------------------------
    def set_robot(self, q_robot: Any) -> None:
        """Put the robot at ``q_robot`` (Pinocchio convention), at rest, and update kinematics."""
        import mujoco

        q = self.chain.check_q_robot(q_robot)
        self.data.qvel[:] = 0.0
        self.data.qacc_warmstart[:] = 0.0
        self.joint_map.write_qpos(self.data.qpos, q)
        mujoco.mj_forward(self.model, self.data)

    def robot_q(self) -> np.ndarray:
        """The robot's configuration now (Pinocchio convention, size ``robot.nq``)."""
        return self.joint_map.q_of(self.data.qpos)

    def place(self, t: float, target_position: Any) -> None:
        """Move the target to ``target_position`` [m] and the obstacles to their poses at ``t`` [s]
        (appearing ones shown from their time on). Kinematics are not recomputed (see :meth:`forward`)."""
        import mujoco

        self.data.mocap_pos[self._target_mocap] = as_vector("target_position", target_position, 3)
        quat = np.zeros(4)
        for index, obstacle in enumerate(self.world):
            mocap = self._obstacle_mocap[index]
            self.data.mocap_pos[mocap] = obstacle.position_at(t)
            mujoco.mju_mat2Quat(quat, np.ascontiguousarray(obstacle.rotation).reshape(-1))
            self.data.mocap_quat[mocap] = quat
            appear = self.appear_times[index]
            self._show(index, appear is None or t >= appear)

    def forward(self) -> None:
        """Recompute kinematics (poses of bodies, cameras, mocap bodies) of the current state."""
        import mujoco

        mujoco.mj_forward(self.model, self.data)

    @property
    def target_position(self) -> np.ndarray:
        """Where the target is now [m] (a copy)."""
        return self.data.mocap_pos[self._target_mocap].copy()

    def obstacle_present(self, name: str) -> bool:
        """Whether the obstacle ``name`` is shown (and collides) now."""
        return self._present[self.world.names.index(name)]

    def _show(self, index: int, present: bool) -> None:
        if present == self._present[index]:
            return
        geom = self._obstacle_geom[index]
        self.model.geom_group[geom] = SCENE_GROUP if present else HIDDEN_GROUP
        bits = OBSTACLE_BITS if present else (0, 0)
        self.model.geom_contype[geom], self.model.geom_conaffinity[geom] = bits
        self._present[index] = present

    def __repr__(self) -> str:
        return (f"MujocoScene(robot={self.robot.name!r}, joints={len(self.joint_map.names)}, "
                f"obstacles={len(self.world)}, cameras={list(self.camera_names)})")


def _joint_body(spec, joint_name: str) -> str:
    for body in spec.bodies:
        for joint in body.joints:
            if joint.name == joint_name:
                return body.name
    raise MujocoModelError("", "", f"no MuJoCo body carries joint {joint_name!r}")


def _appear_times(value: Sequence[float | None] | None, count: int) -> tuple[float | None, ...]:
    if value is None:
        return (None,) * count
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) != count:
        raise InvalidInput("appear_times", value, f"one time [s] or None per obstacle ({count})")
    return tuple(None if t is None else as_float(f"appear_times[{i}]", t, nonnegative=True, unit="s") for i, t in enumerate(value))
