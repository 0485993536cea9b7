"""Loading robots: bundled URDFs, example-robot-data names or URDF paths.

:func:`load_robot` returns a :class:`Robot`: the Pinocchio model, its collision and
visual geometry models, and lookups by frame name. ``mobile_base="omni"`` mounts
any arm on an omnidirectional base (prismatic x, prismatic y, revolute yaw), so
every configuration coordinate stays Euclidean.
"""

from __future__ import annotations

import math

import xml.etree.ElementTree as ElementTree
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from vlink.vocabulary import MOBILE_BASES
from vlink.exceptions import FrameNotFound, InvalidInput, ModelFileError, NameNotFound, RobotNotFound
from vlink.validation import as_float

URDF_DIR = Path(__file__).resolve().parents[1] / "urdf"


# A locked value may exceed its joint's limit by this much (round-off in hand-written values).
LOCK_TOLERANCE = 1e-9

# URDFs past these are refused before parsing (a 4,000-link chain crashed Pinocchio's parser).
MAX_URDF_LINKS = 1_000
MAX_URDF_BYTES = 16 * 2**20
# Limits of the omnidirectional base added by ``mobile_base="omni"``.
OMNI_BASE_POSITION_LIMIT = 20.0  # [m] on x and y
OMNI_BASE_YAW_LIMIT = 2.0 * np.pi  # [rad]
OMNI_BASE_LINEAR_VELOCITY = 1.0  # [m/s]
OMNI_BASE_YAW_VELOCITY = 1.5  # [rad/s]
# The disc the viewers draw for the omni base, under the arm's root [m].
OMNI_BODY_RADIUS = 0.3
OMNI_BODY_HEIGHT = 0.08


def bundled_robot_names() -> list[str]:
    """Names of the robots shipped with vlink (the files in ``urdf/``)."""
    return sorted(path.stem for path in URDF_DIR.glob("*.urdf"))


def example_robot_data_names() -> list[str]:
    """Names that example-robot-data can load."""
    import example_robot_data

    return sorted(example_robot_data.ROBOTS)


@dataclass(frozen=True, eq=False)
class Robot:
    """A robot model with its geometry.

    Attributes:
        name: The robot's name (bundled name, example-robot-data name or URDF stem).
        model: Pinocchio kinematic model.
        collision_model: Geometry used for distances (Coal shapes).
        visual_model: Geometry used for display.
        urdf_path: The URDF the model came from.
        package_dirs: Folders where ``package://`` mesh paths are looked up.
        mobile_base: ``"none"`` or ``"omni"``.
        locked_joints: Joints held fixed (removed from the model by
            ``pinocchio.buildReducedModel``), name -> value [rad or m].
    """

    name: str
    model: pin.Model
    collision_model: pin.GeometryModel
    visual_model: pin.GeometryModel
    urdf_path: str
    package_dirs: tuple[str, ...] = ()
    mobile_base: str = "none"
    locked_joints: Mapping[str, float] = field(default_factory=dict)
    _frame_ids: dict[str, int] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        ids = {frame.name: index for index, frame in enumerate(self.model.frames)}
        object.__setattr__(self, "_frame_ids", ids)

    @property
    def coordinate_names(self) -> list[str]:
        """One name per coordinate of ``q``, in order (a joint of nq > 1, e.g. a continuous
        joint's cos/sin pair, gets an index: ``wheel[0]``, ``wheel[1]``)."""
        names: list[str] = []
        for joint_id in range(1, self.model.njoints):
            nq, name = self.model.joints[joint_id].nq, str(self.model.names[joint_id])
            names += [name] if nq == 1 else [f"{name}[{i}]" for i in range(nq)]
        return names

    @property
    def frames(self) -> dict[str, int]:
        """Frame names mapped to their indices in ``model.frames`` (a copy)."""
        return dict(self._frame_ids)

    def frame_id(self, name: str) -> int:
        """Index of the frame ``name``.

        Raises:
            FrameNotFound: no such frame; the error lists the frames.
        """
        if name not in self._frame_ids:
            raise FrameNotFound(name, self._frame_ids)
        return self._frame_ids[name]

    @property
    def nq(self) -> int:
        """Size of the configuration vector."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Size of the velocity vector."""
        return int(self.model.nv)

    def neutral(self) -> np.ndarray:
        """The neutral configuration (zeros for Euclidean joints)."""
        return pin.neutral(self.model)


def load_robot(spec: str | Path, mobile_base: str | None = None,
               locked_joints: Sequence[str] | Mapping[str, float | None] | None = None) -> Robot:
    """Load a robot by name or path.

    Args:
        spec: A bundled name (``"planar3"``, ``"samm"``: files in ``urdf/``), an
            example-robot-data name (``"ur5"``, ``"panda"``, ``"tiago_no_hand"``, ...)
            or the path of a URDF file.
        mobile_base: ``None`` or ``"none"`` keeps the model as it is; ``"omni"``
            puts joints ``base_x``, ``base_y`` (prismatic, [m]) and ``base_yaw``
            (revolute, [rad]) under the root, so the arm becomes a mobile manipulator.
        locked_joints: Joints to hold fixed (a gripper's fingers, a torso lift, a head):
            names, each locked at its neutral value moved inside its limits, or a
            mapping name -> value [rad or m]. They leave the model (Pinocchio's reduced
            model): no task, solver or limit sees them, and frames and geometry below
            them stay where the locked value puts them.

    Returns:
        The loaded :class:`Robot`.

    Raises:
        RobotNotFound: ``spec`` is neither a known name nor an existing file.
        ModelFileError: the URDF does not parse, or a mesh it names is missing.
        InvalidInput: ``mobile_base`` is not one of ``"none"``, ``"omni"``, or the
            robot already has a floating root joint; a locked value outside the joint's
            limits, or a joint of more than one coordinate.
        NameNotFound: a locked joint the robot does not have (the error lists its joints).
    """
    base = "none" if mobile_base is None else mobile_base
    if base not in MOBILE_BASES:
        raise InvalidInput("mobile_base", mobile_base, "None, " + ", ".join(repr(b) for b in MOBILE_BASES))
    robot = _load_fixed(spec)
    if base == "omni":
        robot = _add_omni_base(robot)
    if locked_joints:
        robot = lock_joints(robot, locked_joints)
    return robot


def lock_joints(robot: Robot, locked: Sequence[str] | Mapping[str, float | None]) -> Robot:
    """A copy of ``robot`` without the ``locked`` joints, each held at its value (see :func:`load_robot`)."""
    model = robot.model
    names = [str(model.names[i]) for i in range(1, model.njoints)]
    if isinstance(locked, str) or not isinstance(locked, (Mapping, Sequence)):
        raise InvalidInput("locked_joints", locked, "a list of joint names or a mapping name -> value")
    values: dict[str, Any] = dict(locked) if isinstance(locked, Mapping) else {str(name): None for name in locked}
    q_reference = pin.neutral(model)
    lower, upper = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
    joint_ids = []
    for name, value in values.items():
        if name not in names:
            raise NameNotFound("joint", name, names, hint=f"joints of {robot.name!r}, in order: {', '.join(names)}")
        joint_id = int(model.getJointId(name))
        joint = model.joints[joint_id]
        if joint.nq != 1:
            raise InvalidInput(f"locked_joints[{name!r}]", joint.shortname(), "a joint of one coordinate")
        index = joint.idx_q
        low, high = float(lower[index]), float(upper[index])
        if value is None:  # the neutral value, moved inside the limits (a finger's 0 may be outside)
            number = float(np.clip(q_reference[index], low, high)) if low <= high else float(q_reference[index])
        else:
            number = as_float(f"locked_joints[{name!r}]", value, unit="rad or m")
            if not low - LOCK_TOLERANCE <= number <= high + LOCK_TOLERANCE:
                raise InvalidInput(f"locked_joints[{name!r}]", number, f"a value in the joint's limits [{low:.6g}, {high:.6g}]")
        q_reference[index] = number
        values[name] = number
        joint_ids.append(joint_id)
    reduced, (collision, visual) = pin.buildReducedModel(
        model, [robot.collision_model, robot.visual_model], sorted(joint_ids), q_reference)
    # buildReducedModel can leave a geometry's parent frame out of range (seen for an
    # OP_FRAME parent): point it at the frame of the same name, which the reduced model keeps.
    for original, geometry_model in ((robot.collision_model, collision), (robot.visual_model, visual)):
        for index, geometry in enumerate(geometry_model.geometryObjects):
            if geometry.parentFrame >= reduced.nframes:
                name = model.frames[original.geometryObjects[index].parentFrame].name
                geometry.parentFrame = reduced.getFrameId(name)
    reduced.name = model.name
    all_locked = {**robot.locked_joints, **{name: float(v) for name, v in values.items() if v is not None}}
    return Robot(robot.name, reduced, collision, visual, robot.urdf_path, robot.package_dirs, robot.mobile_base,
                 all_locked)


def _load_fixed(spec: str | Path) -> Robot:
    text = str(spec)
    if not text:
        raise RobotNotFound(text, bundled_robot_names() + example_robot_data_names())
    if text in bundled_robot_names():
        return _load_urdf(URDF_DIR / f"{text}.urdf", name=text, package_dirs=(str(URDF_DIR),))
    path = Path(text).expanduser()
    looks_like_path = path.suffix.lower() in (".urdf", ".xml") or "/" in text or "\\" in text
    if looks_like_path:
        if not path.is_file():
            raise ModelFileError(str(path), "no such file")
        return _load_urdf(path, name=path.stem, package_dirs=(str(path.parent),))
    if text in example_robot_data_names():
        return _load_example_robot_data(text)
    raise RobotNotFound(text, bundled_robot_names() + example_robot_data_names())


def _load_urdf(path: Path, name: str, package_dirs: tuple[str, ...]) -> Robot:
    if not path.is_file() or path.stat().st_size > MAX_URDF_BYTES:
        raise ModelFileError(str(path), f"a regular URDF file of at most {MAX_URDF_BYTES} bytes")
    try:
        tree = ElementTree.parse(path)
    except ElementTree.ParseError as error:
        raise ModelFileError(str(path), f"not well-formed XML: {error}") from error
    check_urdf(tree.getroot(), str(path))  # before Pinocchio: a 4,000-link chain crashed its parser
    try:
        model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as error:
        raise ModelFileError(str(path), f"Pinocchio cannot parse it: {error}") from error
    geometry = []
    for kind in (pin.GeometryType.COLLISION, pin.GeometryType.VISUAL):
        try:
            geometry.append(pin.buildGeomFromUrdf(model, str(path), kind, package_dirs=list(package_dirs)))
        except (RuntimeError, ValueError) as error:
            raise ModelFileError(str(path), f"its {kind.name.lower()} geometry cannot be built: {error}") from error
    collision_model, visual_model = geometry
    if model.nv == 0:  # nothing could move: refused here, not as an IndexError in the plots after a run
        raise ModelFileError(str(path), "a model with at least one movable joint (every joint is fixed)")
    _read_capsules(path, collision_model)
    return Robot(name, model, collision_model, visual_model, str(path), package_dirs)


def check_urdf(root: ElementTree.Element, source: str) -> None:
    """Refuse what Pinocchio would accept silently or crash on: too many links, crossed
    limits, a zero axis, negative or NaN sizes, a zero or negative mesh scale.

    Raises:
        ModelFileError: naming the file, the element and what is allowed.
    """
    links = root.findall("link")
    if len(links) > MAX_URDF_LINKS:
        raise ModelFileError(source, f"at most {MAX_URDF_LINKS} links (it has {len(links)})")
    for joint in root.iter("joint"):
        where = f"joint {joint.get('name')!r}"
        axis = joint.find("axis")
        if axis is not None and joint.get("type") in ("revolute", "continuous", "prismatic"):
            values = _numbers(axis.get("xyz", "1 0 0"), source, f"{where} axis xyz", 3)
            if not math.isfinite(math.fsum(abs(v) for v in values)) or max(abs(v) for v in values) == 0.0:
                raise ModelFileError(source, f"{where}: axis xyz must be a finite non-zero vector, not {axis.get('xyz')!r}")
        limit = joint.find("limit")
        if limit is not None:
            lower = _numbers(limit.get("lower", "0"), source, f"{where} limit lower", 1)[0]
            upper = _numbers(limit.get("upper", "0"), source, f"{where} limit upper", 1)[0]
            if joint.get("type") in ("revolute", "prismatic") and not lower <= upper:
                raise ModelFileError(source, f"{where}: limit lower ({lower:g}) must be <= upper ({upper:g})")
            for key in ("velocity", "effort"):
                value = _numbers(limit.get(key, "0"), source, f"{where} limit {key}", 1)[0]
                if not value >= 0.0:
                    raise ModelFileError(source, f"{where}: limit {key} must be a number >= 0, not {value!r}")
            # A written zero velocity limit is a limit (the joint must not move), never
            # "unlimited": vlink cannot honour it as a bound of a moving joint, so it says so.
            if limit.get("velocity") is not None and joint.get("type") != "fixed" and \
                    _numbers(limit.get("velocity", ""), source, f"{where} limit velocity", 1)[0] == 0.0:
                raise ModelFileError(source, f"{where}: limit velocity=\"0\" would stop the joint; give its "
                                     "velocity limit [rad/s or m/s] > 0, or make it a fixed joint")
    for tag, keys in (("sphere", ("radius",)), ("cylinder", ("radius", "length")), ("capsule", ("radius", "length"))):
        for element in root.iter(tag):
            for key in keys:
                value = _numbers(element.get(key, "1"), source, f"{tag} {key}", 1)[0]
                if not value > 0.0:
                    raise ModelFileError(source, f"a {tag}'s {key} must be a number > 0, not {element.get(key)!r}")
    for element in root.iter("box"):
        if not all(v > 0.0 for v in _numbers(element.get("size", "1 1 1"), source, "box size", 3)):
            raise ModelFileError(source, f"a box's size must be 3 numbers > 0, not {element.get('size')!r}")
    for element in root.iter("mesh"):
        if element.get("scale") is not None and not all(
                v > 0.0 for v in _numbers(element.get("scale", ""), source, "mesh scale", 3)):
            raise ModelFileError(source, f"a mesh scale must be 3 numbers > 0, not {element.get('scale')!r}")


def _numbers(text: str, source: str, what: str, count: int) -> list[float]:
    try:
        values = [float(part) for part in text.split()]
    except ValueError:
        values = []
    if len(values) != count or any(math.isnan(v) for v in values):
        raise ModelFileError(source, f"{what} must be {count} number(s), not {text!r}")
    return values


def _read_capsules(path: Path, collision_model: pin.GeometryModel) -> None:
    r"""Read ``<collision name="capsule">`` cylinders as capsules.

    urdfdom has no capsule tag. vlink's bundled URDFs mark a link's collision
    cylinder with ``name="capsule"`` (or a name ending in ``capsule``): it is read
    as a :class:`coal.Capsule` of the same radius whose segment is the cylinder's
    axis (same length), i.e. the cylinder with hemispherical caps. Pinocchio names
    the i-th collision element of link ``L`` ``"L_i"``, which is how they are matched.
    """
    root = ElementTree.parse(path).getroot()
    for link in root.iter("link"):
        for index, collision in enumerate(link.findall("collision")):
            if not collision.get("name", "").endswith("capsule"):
                continue
            geometry_name = f"{link.get('name')}_{index}"
            if not collision_model.existGeometryName(geometry_name):
                continue
            geometry_object = collision_model.geometryObjects[collision_model.getGeometryId(geometry_name)]
            shape = geometry_object.geometry
            if isinstance(shape, coal.Cylinder):
                geometry_object.geometry = coal.Capsule(shape.radius, 2.0 * shape.halfLength)


def _load_example_robot_data(name: str) -> Robot:
    import example_robot_data

    try:
        wrapper = example_robot_data.load(name)
    except Exception as error:  # the loaders raise a variety of types
        raise ModelFileError(name, f"example-robot-data could not load it: {error}") from error
    urdf = getattr(wrapper, "urdf", "") or name
    return Robot(name, wrapper.model, wrapper.collision_model, wrapper.visual_model, str(urdf))


OMNI_AXES = (("base_x",), ("base_y",), ("base_yaw",))


def _add_omni_base(robot: Robot) -> Robot:
    root_joint = robot.model.joints[1] if robot.model.njoints > 1 else None
    if root_joint is not None and robot.model.parents[1] == 0 and root_joint.shortname() in (
        "JointModelFreeFlyer",
        "JointModelPlanar",
        "JointModelSpherical",
    ):
        raise InvalidInput(
            "mobile_base",
            "omni",
            "a fixed-base robot",
            f"{robot.name!r} already has a {root_joint.shortname()} root joint",
        )
    clash = sorted({name for name, *_ in OMNI_AXES} & set(robot.model.names))
    if clash:
        raise InvalidInput("mobile_base", "omni", "a robot without joints named base_x, base_y, base_yaw",
                           f"{robot.name!r} already has joint(s) {', '.join(clash)}: it has a mobile base")
    base = pin.Model()
    base.name = f"omni_{robot.model.name}"
    identity = pin.SE3.Identity()
    parent = 0
    axes = (
        ("base_x", pin.JointModelPX(), OMNI_BASE_POSITION_LIMIT, OMNI_BASE_LINEAR_VELOCITY),
        ("base_y", pin.JointModelPY(), OMNI_BASE_POSITION_LIMIT, OMNI_BASE_LINEAR_VELOCITY),
        ("base_yaw", pin.JointModelRZ(), OMNI_BASE_YAW_LIMIT, OMNI_BASE_YAW_VELOCITY),
    )
    for joint_name, joint_model, position_limit, velocity_limit in axes:
        parent = base.addJoint(
            parent,
            joint_model,
            identity,
            joint_name,
            np.array([100.0]),
            np.array([velocity_limit]),
            np.array([-position_limit]),
            np.array([position_limit]),
        )
        base.appendBodyToJoint(parent, pin.Inertia.Zero(), identity)
        base.addJointFrame(parent, -1)
    frame = base.addFrame(pin.Frame("mobile_base", parent, identity, pin.FrameType.OP_FRAME))
    model, collision_model = pin.appendModel(
        base, robot.model, pin.GeometryModel(), robot.collision_model, frame, identity
    )
    _, visual_model = pin.appendModel(base, robot.model, pin.GeometryModel(), robot.visual_model, frame, identity)
    model.name = robot.model.name
    # A body for the viewers to show (visual only: the distance engine reads collision_model,
    # and the base's footprint is not the user's geometry to invent).
    yaw = model.getJointId("base_yaw")
    body = pin.GeometryObject("mobile_base_body", yaw, model.getFrameId("mobile_base"),
                              pin.SE3(np.eye(3), np.array([0.0, 0.0, -OMNI_BODY_HEIGHT / 2.0])),
                              coal.Cylinder(OMNI_BODY_RADIUS, OMNI_BODY_HEIGHT))
    body.meshColor = np.array([0.35, 0.35, 0.4, 1.0])
    visual_model.addGeometryObject(body)
    return Robot(robot.name, model, collision_model, visual_model, robot.urdf_path, robot.package_dirs, "omni",
                 dict(robot.locked_joints))
