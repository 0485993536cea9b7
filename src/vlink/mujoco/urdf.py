"""A vlink robot's URDF, rewritten so that MuJoCo's URDF importer builds the same robot.

MuJoCo reads URDF, but not as Pinocchio does, so the text is adapted (the file itself is
never changed):

- a ``<mujoco><compiler/></mujoco>`` extension keeps fixed-joint bodies such as camera
  links (``fusestatic="false"``: their frames are needed for cameras and pose checks),
  keeps visuals (``discardvisual="false"``), keeps mesh paths as given
  (``strippath="false"``) and bounds the masses [kg] and inertias [kg m^2] of massless
  links (``boundmass``, ``boundinertia``), which MuJoCo refuses on moving bodies.
  ``balanceinertia`` is NOT set: a non-physical inertia is an error to fix in the URDF;
- ``package://`` and relative mesh paths become the absolute paths Pinocchio resolved;
- meshes MuJoCo has no decoder for (COLLADA ``.dae`` in example-robot-data) are replaced:
  a visual falls back to its link's collision geometry, an unreadable collision is
  dropped; each fallback is reported (:attr:`MujocoUrdf.fallbacks`, and a warning);
- ``mobile_base="omni"`` robots get the three base joints Pinocchio added (``base_x``,
  ``base_y`` prismatic [m], ``base_yaw`` revolute [rad]) between the root link and the
  rest, the root's geometry and inertia moving with the base (as in Pinocchio's
  ``appendModel``); the moving base body is named ``mobile_base`` like Pinocchio's frame;
- locked joints (``robot.locked_joints``) become fixed joints at their locked values, as
  in Pinocchio's reduced model.
"""

from __future__ import annotations

import copy
import math
import warnings
import xml.etree.ElementTree as ElementTree
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vlink.exceptions import ModelFileError
from vlink.model.robot import Robot

# Mesh formats MuJoCo's compiler decodes without plugins.
SUPPORTED_MESH_EXTENSIONS = (".stl", ".obj", ".msh")
# Floors MuJoCo's compiler puts under massless bodies: [kg], [kg m^2].
BOUND_MASS = 1e-3
BOUND_INERTIA = 1e-6
# Relative tolerance of the triangle inequality A + B >= C on principal moments.
TRIANGLE_TOLERANCE = 1e-12
# Names of the bodies added for mobile_base="omni"; the last one carries the arm.
OMNI_BODIES = ("mobile_base_x", "mobile_base_y", "mobile_base")
OMNI_JOINTS = ("base_x", "base_y", "base_yaw")


@dataclass(frozen=True)
class MujocoUrdf:
    """A URDF text MuJoCo loads, and what had to change.

    Attributes:
        text: The URDF with the MuJoCo extension.
        source: The file it came from.
        fallbacks: One line per replaced or dropped mesh.
        capsules: Collision geoms that vlink reads as capsules: a ``<collision>`` whose name ends
            in ``capsule`` holding a cylinder (urdfdom has no capsule; see ``vlink.load_robot``).
            The scene turns these MuJoCo cylinders into capsules of the same radius and segment.
    """

    text: str
    source: str
    fallbacks: tuple[str, ...]
    capsules: tuple[str, ...] = ()


def prepare_urdf(robot: Robot, *, visuals: bool = True, collisions: bool = True) -> MujocoUrdf:
    """The URDF of ``robot`` as MuJoCo must read it (see the module's docstring).

    Args:
        robot: The vlink robot.
        visuals: Keep the links' visual geometry (``False``: drop it, e.g. for a
            kinematics-only model; no visual then falls back to a collision mesh).
        collisions: Keep the links' collision geometry.

    Raises:
        ModelFileError: the URDF cannot be read or parsed.
    """
    path = Path(robot.urdf_path)
    try:
        root = ElementTree.parse(path).getroot()
    except (OSError, ElementTree.ParseError) as error:
        raise ModelFileError(str(path), f"MuJoCo's copy cannot be read: {error}") from error
    for link in root.findall("link"):
        for kind, keep in (("visual", visuals), ("collision", collisions)):
            for element in [] if keep else link.findall(kind):
                link.remove(element)
    for old in root.findall("mujoco"):
        root.remove(old)
    extension = ElementTree.Element("mujoco")
    ElementTree.SubElement(
        extension,
        "compiler",
        discardvisual="false",
        fusestatic="false",
        strippath="false",
        boundmass=repr(BOUND_MASS),
        boundinertia=repr(BOUND_INERTIA),
    )
    root.insert(0, extension)
    meshes = _resolved_meshes(robot)
    fallbacks: list[str] = []
    capsules = []
    for link in root.findall("link"):
        _fix_link_meshes(link, path.parent, meshes, fallbacks)
        capsules += _name_geometry(link)
    if robot.locked_joints:
        _lock_joints(root, robot.locked_joints)
    if robot.mobile_base == "omni":
        _add_omni_base(root, robot)
    if fallbacks:
        warnings.warn(
            f"MuJoCo cannot decode some meshes of {robot.name!r}: " + "; ".join(fallbacks), stacklevel=3
        )
    return MujocoUrdf(ElementTree.tostring(root, encoding="unicode"), str(path), tuple(fallbacks), tuple(capsules))


def _lock_joints(root: ElementTree.Element, locked: Mapping[str, float]) -> None:
    """Make each locked joint a fixed one at its locked value, as Pinocchio's reduced model has it.

    The joint's motion at the value goes into its ``<origin>``: a rotation about the axis
    (revolute, continuous) or a translation along it (prismatic), after the origin's own
    transform (URDF: child frame = origin * motion(q)).
    """
    import pinocchio as pin  # the rpy conversions, as Pinocchio's URDF parser reads them

    joints = {joint.get("name"): joint for joint in root.findall("joint")}
    for name, value in locked.items():
        joint = joints.get(name)
        if joint is None:  # the Robot checked the names against its URDF: a bug if missing
            raise ModelFileError(name, "a locked joint MuJoCo's copy of the URDF does not have")
        kind = joint.get("type", "")
        origin = joint.find("origin")
        if origin is None:
            origin = ElementTree.SubElement(joint, "origin")
        xyz = np.array([float(v) for v in (origin.get("xyz") or "0 0 0").split()])
        rpy = np.array([float(v) for v in (origin.get("rpy") or "0 0 0").split()])
        axis_element = joint.find("axis")
        axis = np.array([float(v) for v in ((axis_element.get("xyz") if axis_element is not None else None)
                                           or "1 0 0").split()])
        axis = axis / np.linalg.norm(axis)
        rotation = pin.rpy.rpyToMatrix(*rpy)
        if kind in ("revolute", "continuous"):
            rotation = rotation @ pin.AngleAxis(float(value), axis).matrix()
        elif kind == "prismatic":
            xyz = xyz + rotation @ (float(value) * axis)
        origin.set("xyz", " ".join(repr(float(v)) for v in xyz))
        origin.set("rpy", " ".join(repr(float(v)) for v in pin.rpy.matrixToRpy(rotation)))
        joint.set("type", "fixed")
        for element in [joint.find(tag) for tag in ("axis", "limit", "dynamics", "mimic", "safety_controller")]:
            if element is not None:
                joint.remove(element)


def _name_geometry(link: ElementTree.Element) -> list[str]:
    """Name collision elements ``{link}_{i}`` as Pinocchio does (MuJoCo wants unique names),
    drop visual names, and return the names of vlink's capsules (see below)."""
    capsules = []
    for index, collision in enumerate(link.findall("collision")):
        name = f"{link.get('name')}_{index}"
        is_capsule = collision.get("name", "").endswith("capsule") and collision.find("geometry/cylinder") is not None
        collision.set("name", name)
        if is_capsule:
            capsules.append(name)
    for visual in link.findall("visual"):
        visual.attrib.pop("name", None)
    return capsules


def _resolved_meshes(robot: Robot) -> list[str]:
    """Absolute mesh paths Pinocchio resolved for the robot's geometry."""
    paths = []
    for model in (robot.visual_model, robot.collision_model):
        for geometry in model.geometryObjects:
            if geometry.meshPath and Path(geometry.meshPath).is_file():
                paths.append(str(Path(geometry.meshPath).resolve()))
    return paths


def _resolve(filename: str, urdf_dir: Path, meshes: list[str]) -> str | None:
    if filename.startswith("package://"):
        rest = filename[len("package://") :].split("/", 1)[-1]
        for candidate in meshes:
            if candidate.endswith("/" + rest):
                return candidate
        for folder in (urdf_dir, *urdf_dir.parents):
            path = folder / rest
            if path.is_file():
                return str(path)
        return None
    path = Path(filename) if Path(filename).is_absolute() else urdf_dir / filename
    return str(path) if path.is_file() else None


def _fix_link_meshes(link: ElementTree.Element, urdf_dir: Path, meshes: list[str], fallbacks: list[str]) -> None:
    name = link.get("name", "")
    unusable_visuals = []
    for kind in ("collision", "visual"):
        for element in link.findall(kind):
            mesh = element.find("geometry/mesh")
            if mesh is None:
                continue
            filename = mesh.get("filename", "")
            resolved = _resolve(filename, urdf_dir, meshes)
            if resolved is not None and Path(resolved).suffix.lower() in SUPPORTED_MESH_EXTENSIONS:
                mesh.set("filename", resolved)
                continue
            why = "not found" if resolved is None else f"no MuJoCo decoder for {Path(resolved).suffix}"
            link.remove(element)
            if kind == "visual":
                unusable_visuals.append(element)
                fallbacks.append(f"link {name!r}: visual {Path(filename).name} ({why})")
            else:
                fallbacks.append(f"link {name!r}: collision {Path(filename).name} ({why}) dropped")
    if unusable_visuals:
        collisions = link.findall("collision")
        if collisions:
            material = unusable_visuals[0].find("material")
            for collision in collisions:
                visual = copy.deepcopy(collision)
                visual.tag = "visual"
                visual.attrib.pop("name", None)
                if material is not None:
                    visual.append(copy.deepcopy(material))
                link.append(visual)
            fallbacks[-1] += " -> its collision geometry"
        else:
            fallbacks[-1] += " -> not shown (no collision geometry either)"


def _add_omni_base(root: ElementTree.Element, robot: Robot) -> None:
    child_elements = [joint.find("child") for joint in root.findall("joint")]
    children = {child.get("link") for child in child_elements if child is not None}
    roots = [link for link in root.findall("link") if link.get("name") not in children]
    if len(roots) != 1:
        raise ModelFileError(robot.urdf_path, f"expected one root link for the omni base, found {len(roots)}")
    base_root = roots[0]
    root_name = base_root.get("name", "")
    model = robot.model
    if root_name != "world":
        # MuJoCo makes a root link other than "world" a static body: the whole robot,
        # root included, must ride on the base, as in Pinocchio. A new root "world" (merged
        # into MuJoCo's world body) carries the base; the old root is fixed to it.
        ElementTree.SubElement(root, "link", name="world")
        mount = ElementTree.SubElement(root, "joint", name="mobile_base_mount", type="fixed")
        ElementTree.SubElement(mount, "parent", link=OMNI_BODIES[-1])
        ElementTree.SubElement(mount, "child", link=root_name)
        ElementTree.SubElement(mount, "origin", xyz="0 0 0", rpy="0 0 0")
        parent = "world"
    else:
        parent = root_name
    for joint_name, body_name in zip(OMNI_JOINTS, OMNI_BODIES):
        joint_id = model.getJointId(joint_name)
        index = model.joints[joint_id].idx_v
        kind, axis = ("revolute", "0 0 1") if joint_name == "base_yaw" else (
            "prismatic", "1 0 0" if joint_name == "base_x" else "0 1 0")
        ElementTree.SubElement(root, "link", name=body_name)
        joint = ElementTree.SubElement(root, "joint", name=joint_name, type=kind)
        ElementTree.SubElement(joint, "parent", link=parent)
        ElementTree.SubElement(joint, "child", link=body_name)
        ElementTree.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
        ElementTree.SubElement(joint, "axis", xyz=axis)
        ElementTree.SubElement(
            joint,
            "limit",
            lower=repr(float(model.lowerPositionLimit[index])),
            upper=repr(float(model.upperPositionLimit[index])),
            effort=repr(float(model.effortLimit[index])),
            velocity=repr(float(model.velocityLimit[index])),
        )
        parent = body_name
    if root_name != "world":
        return
    carrier = root.find(f"link[@name='{OMNI_BODIES[-1]}']")
    if carrier is None:
        raise ModelFileError(robot.urdf_path, f"the omni base's link {OMNI_BODIES[-1]!r} was not added")
    for element in list(base_root):
        if element.tag in ("visual", "collision", "inertial"):
            base_root.remove(element)
            carrier.append(element)
    for joint in root.findall("joint"):
        if joint.get("name") in OMNI_JOINTS:
            continue
        link = joint.find("parent")
        if link is not None and link.get("link") == root_name:
            link.set("link", OMNI_BODIES[-1])


def inertia_problems(urdf_path: str | Path) -> list[tuple[str, str]]:
    """Links of a URDF whose inertial data are not physical: (link name, why).

    Checked: mass > 0, inertia matrix symmetric positive definite, and its principal
    moments (eigenvalues) satisfy the triangle inequality A + B >= C (to a relative
    :data:`TRIANGLE_TOLERANCE`), without which no mass distribution has them.

    Raises:
        ModelFileError: the file cannot be read or parsed.
    """
    try:
        root = ElementTree.parse(urdf_path).getroot()
    except (OSError, ElementTree.ParseError) as error:
        raise ModelFileError(str(urdf_path), f"cannot be read: {error}") from error
    problems = []
    for link in root.findall("link"):
        name = link.get("name", "")
        inertial = link.find("inertial")
        if inertial is None:
            continue
        mass_element, inertia = inertial.find("mass"), inertial.find("inertia")
        mass = float(mass_element.get("value", "0")) if mass_element is not None else 0.0
        if inertia is None:
            problems.append((name, "no <inertia>"))
            continue
        value = {key: float(inertia.get(key, "0")) for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        if mass == 0.0 and not any(value.values()):
            continue  # a massless frame link, bounded by MuJoCo's boundmass
        matrix = np.array(
            [
                [value["ixx"], value["ixy"], value["ixz"]],
                [value["ixy"], value["iyy"], value["iyz"]],
                [value["ixz"], value["iyz"], value["izz"]],
            ]
        )
        if not mass > 0.0 or not math.isfinite(mass):
            problems.append((name, f"mass {mass} kg is not > 0"))
            continue
        moments = np.linalg.eigvalsh(matrix)
        if moments[0] <= 0.0:
            problems.append((name, f"inertia not positive definite: principal moments {moments.tolist()} kg m^2"))
            continue
        a, b, c = moments
        if a + b < c * (1.0 - TRIANGLE_TOLERANCE):
            problems.append((name, f"principal moments {moments.tolist()} kg m^2 violate A + B >= C"))
    return problems
