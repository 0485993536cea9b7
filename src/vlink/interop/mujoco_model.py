"""A MuJoCo model of a vlink robot, and the joint map Pinocchio <-> MuJoCo, checked by name.

A stop-gap until the full MuJoCo scene package (``vlink.mujoco``) lands: enough for
mink's kinematics. The model is compiled from the robot's URDF with MuJoCo's URDF
import, with a ``<mujoco><compiler .../></mujoco>`` extension:

- ``fusestatic="false"``: every URDF link stays a body (the camera frames too);
- ``balanceinertia="true"``: samm.urdf's ``puma_link1`` and ``puma_link3`` inertias
  violate the triangle inequality, which MuJoCo rejects; balancing them changes the
  dynamics (not used by kinematic IK), never the kinematics. To be fixed in samm.urdf;
- ``boundmass``/``boundinertia``: massless links (frames) get a tiny mass, for the
  same reason;
- visual geometry is dropped (``.dae`` meshes do not load in MuJoCo), collision
  meshes are resolved from ``package://`` to absolute paths.

``load_robot(..., mobile_base="omni")`` adds ``base_x``, ``base_y`` (prismatic) and
``base_yaw`` (revolute) in Pinocchio only; they are added here too, as MuJoCo
slide, slide and hinge joints with the same names and limits, under the URDF's root
link (a root link named ``world``, which MuJoCo would weld to its world body, is
renamed ``world_link``). The obstacles of a :class:`vlink.World` can be added as
static geoms (at their position at t = 0).

This module imports MuJoCo (``pip install mujoco``).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin

from vlink import Box, Capsule, Chain, ConvexMesh, Cylinder, InvalidInput, ModelFileError, ModelMismatch, Robot
from vlink import Sphere, World

__all__ = ["JointMap", "build_mujoco_model"]

# What build_mujoco_model adds to the URDF for MuJoCo's import.
COMPILER = {
    "fusestatic": "false",
    "balanceinertia": "true",
    "discardvisual": "true",
    "strippath": "false",
    "boundmass": "1e-4",
    "boundinertia": "1e-8",
}

# The omnidirectional base of load_robot(..., mobile_base="omni"), as URDF joints.
_OMNI_JOINTS = (
    ("base_x", "prismatic", "1 0 0"),
    ("base_y", "prismatic", "0 1 0"),
    ("base_yaw", "revolute", "0 0 1"),
)


def build_mujoco_model(robot: Robot | Chain, world: World | None = None, geometry: str = "collision") -> mujoco.MjModel:
    """Compile a MuJoCo model of a vlink robot from its URDF.

    Args:
        robot: A :class:`vlink.Robot` (or a :class:`vlink.Chain`, for its robot).
        world: Obstacles to add as static geoms named after them (their pose at
            t = 0; moving obstacles do not move in the model), or ``None``.
        geometry: ``"collision"``: the URDF's collision geometry (meshes resolved
            from ``package://``); ``"none"``: no robot geometry (kinematics only).

    Returns:
        The compiled ``mujoco.MjModel``; its joints have the Pinocchio model's names
        (check with :class:`JointMap`).

    Raises:
        InvalidInput: not a Robot, a bad ``geometry``, or an obstacle MuJoCo has no
            geom for.
        ModelFileError: the URDF or a collision mesh cannot be read, or MuJoCo
            rejects the model.
    """
    if isinstance(robot, Chain):
        robot = robot.robot
    if not isinstance(robot, Robot):
        raise InvalidInput("robot", type(robot).__name__, "a vlink Robot (vlink.load_robot) or Chain")
    if geometry not in ("collision", "none"):
        raise InvalidInput("geometry", geometry, "'collision' or 'none'")
    path = Path(robot.urdf_path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as error:
        raise ModelFileError(str(path), f"cannot read the URDF: {error}") from error
    for link in root.findall("link"):
        for element in link.findall("visual"):
            link.remove(element)
        if geometry == "none":
            for element in link.findall("collision"):
                link.remove(element)
    for mesh in root.iter("mesh"):
        mesh.set("filename", _resolve_mesh(mesh.get("filename", ""), path, robot.package_dirs))
    if robot.mobile_base == "omni":
        _add_omni_base(root, robot.model)
    for element in root.findall("mujoco"):
        root.remove(element)
    extension = ET.SubElement(root, "mujoco")
    ET.SubElement(extension, "compiler", COMPILER)
    try:
        spec = mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))
        for obstacle in world if world is not None else ():
            _add_obstacle(spec, obstacle)
        return spec.compile()
    except ValueError as error:  # MuJoCo's compiler errors
        raise ModelFileError(str(path), f"MuJoCo cannot compile it: {error}") from error


def _resolve_mesh(filename: str, urdf: Path, package_dirs: tuple[str, ...]) -> str:
    """An absolute path for a URDF mesh (``package://pkg/rest``, relative or absolute)."""
    if filename.startswith("package://"):
        rest = filename[len("package://"):]
        package, _, inner = rest.partition("/")
        candidates = [Path(d) / rest for d in package_dirs] + [Path(d) / inner for d in package_dirs]
        for parent in urdf.resolve().parents:  # .../share/<package>/... above the URDF
            candidates.append(parent / rest)
            if parent.name == package:
                candidates.append(parent / inner)
    elif filename.startswith("file://"):
        candidates = [Path(filename[len("file://"):])]
    else:
        candidates = [Path(filename) if os.path.isabs(filename) else urdf.parent / filename]
    for candidate in candidates:
        if candidate.is_file():
            return str(candidate.resolve())
    raise ModelFileError(filename, f"mesh of {urdf.name} not found (looked in {len(candidates)} places); "
                         "pass geometry='none' for a kinematics-only model")


def _add_omni_base(root: ET.Element, model: pin.Model) -> None:
    children = {joint.find("child").get("link") for joint in root.findall("joint")}
    roots = [link.get("name") for link in root.findall("link") if link.get("name") not in children]
    if len(roots) != 1:
        raise ModelFileError(root.get("name", "urdf"), f"expected one root link, found {roots}")
    old_root = roots[0]
    if old_root == "world":  # MuJoCo welds a link named "world" to its world body
        old_root = "world_link"
        for link in root.findall("link"):
            if link.get("name") == "world":
                link.set("name", old_root)
        for joint in root.findall("joint"):
            for tag in ("parent", "child"):
                element = joint.find(tag)
                if element is not None and element.get("link") == "world":
                    element.set("link", old_root)
    ET.SubElement(root, "link", name="omni_world")
    parent = "omni_world"
    for name, kind, axis in _OMNI_JOINTS:
        index = model.getJointId(name)
        idx_q, idx_v = model.idx_qs[index], model.idx_vs[index]
        child = old_root if name == "base_yaw" else f"{name}_link"
        if child != old_root:
            ET.SubElement(root, "link", name=child)
        joint = ET.SubElement(root, "joint", name=name, type=kind)
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=child)
        ET.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
        ET.SubElement(joint, "axis", xyz=axis)
        ET.SubElement(joint, "limit", lower=repr(float(model.lowerPositionLimit[idx_q])),
                      upper=repr(float(model.upperPositionLimit[idx_q])), effort="100",
                      velocity=repr(float(model.velocityLimit[idx_v])))
        parent = child


def _add_obstacle(spec: mujoco.MjSpec, obstacle: Any) -> None:
    pose = obstacle.pose_at(0.0)
    quaternion = pin.Quaternion(pose.rotation)
    geom = spec.worldbody.add_geom()
    geom.name = str(obstacle.name)
    geom.pos = pose.translation
    geom.quat = [quaternion.w, quaternion.x, quaternion.y, quaternion.z]
    geom.rgba = [0.8, 0.3, 0.2, 1.0]
    if isinstance(obstacle, Sphere):
        geom.type, geom.size = mujoco.mjtGeom.mjGEOM_SPHERE, [obstacle.radius, 0.0, 0.0]
    elif isinstance(obstacle, Box):
        geom.type, geom.size = mujoco.mjtGeom.mjGEOM_BOX, 0.5 * np.asarray(obstacle.size, dtype=float)
    elif isinstance(obstacle, Capsule):
        geom.type, geom.size = mujoco.mjtGeom.mjGEOM_CAPSULE, [obstacle.radius, 0.5 * obstacle.length, 0.0]
    elif isinstance(obstacle, Cylinder):
        geom.type, geom.size = mujoco.mjtGeom.mjGEOM_CYLINDER, [obstacle.radius, 0.5 * obstacle.length, 0.0]
    elif isinstance(obstacle, ConvexMesh):
        mesh = spec.add_mesh()
        mesh.name = f"{obstacle.name}_mesh"
        mesh.uservert = np.asarray(obstacle.vertices, dtype=float).ravel()
        geom.type, geom.meshname = mujoco.mjtGeom.mjGEOM_MESH, mesh.name
    else:
        raise InvalidInput("obstacle", type(obstacle).__name__, "a vlink Sphere, Box, Capsule, Cylinder or ConvexMesh")


# -- joint map ------------------------------------------------------------------------

_PIN_SLIDES = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")
_PIN_HINGES = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
_PIN_CONTINUOUS = ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned")


class JointMap:
    """Pinocchio <-> MuJoCo coordinates of one robot, joint by joint, by name.

    Every joint of the Pinocchio model must exist in the MuJoCo model under the same
    name and of the matching kind (revolute: hinge, prismatic: slide; Pinocchio's
    continuous joints, stored as ``(cos, sin)``, map to a hinge angle). MuJoCo joints
    that Pinocchio does not have (other objects of a scene) are allowed: they keep
    their ``qpos`` and get zero columns in the mapped Jacobians.

    Args:
        pinocchio_model: The robot's ``pinocchio.Model`` (``chain.robot.model``).
        mujoco_model: A ``mujoco.MjModel`` holding the robot (:func:`build_mujoco_model`).

    Raises:
        ModelMismatch: a joint missing, of another kind, or of an unsupported kind
            (free-flyer, spherical, planar), naming it.
    """

    def __init__(self, pinocchio_model: pin.Model, mujoco_model: mujoco.MjModel) -> None:
        if not isinstance(pinocchio_model, pin.Model):
            raise InvalidInput("pinocchio_model", type(pinocchio_model).__name__, "a pinocchio.Model")
        if not isinstance(mujoco_model, mujoco.MjModel):
            raise InvalidInput("mujoco_model", type(mujoco_model).__name__, "a mujoco.MjModel")
        self.pinocchio_model = pinocchio_model
        self.mujoco_model = mujoco_model
        names, kinds, pin_q, pin_v, mj_q, mj_v = [], [], [], [], [], []
        mujoco_names = [mujoco_model.joint(j).name for j in range(mujoco_model.njnt)]
        for index in range(1, pinocchio_model.njoints):
            name = pinocchio_model.names[index]
            joint = pinocchio_model.joints[index]
            kind = joint.shortname()
            mj_id = mujoco.mj_name2id(mujoco_model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if mj_id < 0:
                raise ModelMismatch(f"joint {name!r} of the Pinocchio model is not in the MuJoCo model; "
                                    f"its joints: {mujoco_names}")
            mj_kind = mujoco_model.jnt_type[mj_id]
            if kind in _PIN_SLIDES:
                expected, mode = mujoco.mjtJoint.mjJNT_SLIDE, "linear"
            elif kind in _PIN_HINGES:
                expected, mode = mujoco.mjtJoint.mjJNT_HINGE, "linear"
            elif kind in _PIN_CONTINUOUS:
                expected, mode = mujoco.mjtJoint.mjJNT_HINGE, "continuous"
            else:
                raise ModelMismatch(f"joint {name!r} is a {kind}; the joint map takes revolute, continuous and "
                                    "prismatic joints")
            if mj_kind != expected:
                raise ModelMismatch(f"joint {name!r} is a {kind} in Pinocchio but a {mujoco.mjtJoint(mj_kind).name} "
                                    f"in MuJoCo (expected {mujoco.mjtJoint(expected).name})")
            names.append(name)
            kinds.append(mode)
            pin_q.append(joint.idx_q)
            pin_v.append(joint.idx_v)
            mj_q.append(int(mujoco_model.jnt_qposadr[mj_id]))
            mj_v.append(int(mujoco_model.jnt_dofadr[mj_id]))
        self.names: tuple[str, ...] = tuple(names)
        self._continuous = np.array([kind == "continuous" for kind in kinds], dtype=bool)
        self._pin_q = np.array(pin_q, dtype=int)
        self._mj_q = np.array(mj_q, dtype=int)
        #: Per Pinocchio velocity index, the MuJoCo dof index (every joint has nv = 1 here).
        self.pinocchio_v = np.array(pin_v, dtype=int)
        self.mujoco_v = np.array(mj_v, dtype=int)
        self._qpos0 = np.array(mujoco_model.qpos0, dtype=float)

    def check_mujoco_model(self, model: Any) -> None:
        """``model`` must be the MuJoCo model of this map: :class:`vlink.ModelMismatch` otherwise."""
        if model is self.mujoco_model:
            return
        if not isinstance(model, mujoco.MjModel):
            raise ModelMismatch(f"configuration.model is a {type(model).__name__}; expected the mujoco.MjModel "
                                "this object was built for")
        same = (model.nq == self.mujoco_model.nq and model.nv == self.mujoco_model.nv
                and all(model.joint(j).name == self.mujoco_model.joint(j).name for j in range(model.njnt)))
        if not same:
            raise ModelMismatch(
                f"configuration.model (nq = {model.nq}, nv = {model.nv}, joints "
                f"{[model.joint(j).name for j in range(model.njnt)]}) is not the MuJoCo model this object was built "
                f"for (nq = {self.mujoco_model.nq}, nv = {self.mujoco_model.nv}, joints "
                f"{[self.mujoco_model.joint(j).name for j in range(self.mujoco_model.njnt)]})"
            )

    def to_pinocchio(self, qpos: Any) -> np.ndarray:
        """The Pinocchio ``q`` of a MuJoCo ``qpos``."""
        qpos = np.asarray(qpos, dtype=float)
        if qpos.shape != (self.mujoco_model.nq,) or not np.all(np.isfinite(qpos)):
            raise InvalidInput("qpos", qpos.tolist() if qpos.size < 50 else qpos.shape,
                               f"{self.mujoco_model.nq} finite numbers (the MuJoCo model's nq)")
        q = pin.neutral(self.pinocchio_model)
        angles = qpos[self._mj_q]
        linear = ~self._continuous
        q[self._pin_q[linear]] = angles[linear]
        q[self._pin_q[self._continuous]] = np.cos(angles[self._continuous])
        q[self._pin_q[self._continuous] + 1] = np.sin(angles[self._continuous])
        return q

    def to_mujoco(self, q: Any, qpos: Any = None) -> np.ndarray:
        """The MuJoCo ``qpos`` of a Pinocchio ``q`` (other joints from ``qpos``, default ``qpos0``)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.pinocchio_model.nq,) or not np.all(np.isfinite(q)):
            raise InvalidInput("q", q.tolist() if q.size < 50 else q.shape,
                               f"{self.pinocchio_model.nq} finite numbers (the Pinocchio model's nq)")
        out = self._qpos0.copy() if qpos is None else np.array(qpos, dtype=float)
        linear = ~self._continuous
        out[self._mj_q[linear]] = q[self._pin_q[linear]]
        cos, sin = q[self._pin_q[self._continuous]], q[self._pin_q[self._continuous] + 1]
        out[self._mj_q[self._continuous]] = np.arctan2(sin, cos)
        return out

    def velocity_to_mujoco(self, v: Any) -> np.ndarray:
        """A Pinocchio velocity (size ``nv``) as a MuJoCo ``qvel`` (zeros for unmapped dofs)."""
        out = np.zeros(self.mujoco_model.nv)
        out[self.mujoco_v] = np.asarray(v, dtype=float)[self.pinocchio_v]
        return out

    def velocity_to_pinocchio(self, qvel: Any) -> np.ndarray:
        """A MuJoCo ``qvel`` as a Pinocchio velocity."""
        out = np.zeros(self.pinocchio_model.nv)
        out[self.pinocchio_v] = np.asarray(qvel, dtype=float)[self.mujoco_v]
        return out

    def jacobian_to_mujoco(self, jacobian: np.ndarray) -> np.ndarray:
        """Columns over Pinocchio's velocities -> columns over MuJoCo's dofs."""
        jacobian = np.asarray(jacobian, dtype=float)
        out = np.zeros((jacobian.shape[0], self.mujoco_model.nv))
        out[:, self.mujoco_v] = jacobian[:, self.pinocchio_v]
        return out

    def __repr__(self) -> str:
        return f"JointMap({len(self.names)} joints: {list(self.names)})"

