r"""Virtual links: pseudo-joints from a camera to the target (paper, Section 2).

A virtual link appends pseudo-joints to the robot's kinematic chain so that the
target becomes the end of an extended chain and the measured features (bearing
angles and range) become joint coordinates:

- ``kind="planar"``: revolute ``theta`` about the camera's z, then prismatic ``r``
  along the new x (eq. 2: :math:`x_t = x_h + r \cos(\phi_1 + \phi_2 + \theta)`);
- ``kind="spatial"``: at a camera frame with optical axis z, x right and y down,
  revolute ``pan`` about y, revolute ``tilt`` about the new x, prismatic ``range``
  along the new z, so that in camera coordinates
  :math:`p = r(\cos t \sin p, -\sin t, \cos t \cos p)`.

The field of view and the depth range are the pseudo-joints' position limits:
``pan`` in :math:`\pm` half the horizontal field of view, ``tilt`` in :math:`\pm`
half the vertical one (tilt is measured after pan, so the limit is that of a
spherical image; close to a rectangular image's for moderate fields of view),
``range`` in the depth range. Pseudo-joints are not actuated; their velocity limits
are infinite.

Pseudo-joints are added after all of the robot's joints, so in ``q`` and ``v``
the robot's coordinates come first and every virtual link's follow, in the order
the links were attached.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from vlink.vocabulary import CHAIN_KINDS as KINDS
from vlink.validation import as_float, as_interval, as_vector, one_of
from vlink.exceptions import FrameNotFound, InvalidInput, NameNotFound, SingularConfiguration
from vlink.model.robot import Robot


# Below this range [m] the bearing of the target is undefined.
MIN_RANGE = 1e-6
# Below this fraction of the range, the target is on the camera's y axis
# (tilt = +-90 deg) and pan is undefined: pan is then taken from ``pan_hint``.
POLE_TOLERANCE = 1e-9
# A planar chain's target must lie in the plane of its camera, to this [m].
PLANE_TOLERANCE = 1e-6

DEFAULT_FOV = (60.0, 45.0)  # [deg] horizontal, vertical
DEFAULT_DEPTH_RANGE = (0.3, 4.0)  # [m]


@dataclass(frozen=True)
class VirtualLink:
    """One virtual link of a :class:`Chain`.

    Attributes:
        name: Name of the link; its target frame has this name, its pseudo-joints
            are ``{name}_pan``, ``{name}_tilt``, ``{name}_range`` (spatial) or
            ``{name}_theta``, ``{name}_r`` (planar).
        kind: ``"spatial"`` or ``"planar"``.
        camera_frame: Name of the frame where the link starts: the robot frame it was
            attached to, or with a ``camera_offset``, the fixed frame
            ``{name}_camera`` added at that offset (a frame of ``chain.model`` only).
        camera_frame_id: Its index in ``chain.model.frames``.
        target_frame_id: Index of the frame at the link's end (the target).
        joint_ids: Pinocchio joint indices of the pseudo-joints, in order.
        q_indices: Indices of the pseudo-joints' coordinates in ``q``.
        v_indices: Indices of the pseudo-joints' coordinates in ``v``.
        coordinate_names: ``("pan", "tilt", "range")`` or ``("theta", "range")``.
        fov: Field of view in [deg]: (horizontal, vertical); planar: (horizontal, horizontal).
        depth_range: (near, far) in [m].
        lower: Lower limits of the pseudo-joints ([rad], [m]).
        upper: Upper limits of the pseudo-joints ([rad], [m]).
        mount_frame: The robot frame the camera is fixed to (``camera_frame`` without an offset).
        camera_offset: The camera frame's pose in ``mount_frame`` (identity without an offset).
    """

    name: str
    kind: str
    camera_frame: str
    camera_frame_id: int
    target_frame_id: int
    joint_ids: tuple[int, ...]
    q_indices: np.ndarray
    v_indices: np.ndarray
    coordinate_names: tuple[str, ...]
    fov: tuple[float, float]
    depth_range: tuple[float, float]
    lower: np.ndarray
    upper: np.ndarray
    mount_frame: str = ""
    camera_offset: pin.SE3 = field(default_factory=pin.SE3.Identity)

    @property
    def dim(self) -> int:
        """Number of pseudo-joints, also the size of the target position (2 planar, 3 spatial)."""
        return len(self.coordinate_names)

    @property
    def range_index(self) -> int:
        """Position of the range coordinate among this link's coordinates."""
        return self.dim - 1


class Chain:
    """A robot extended with one or more virtual links.

    Attributes:
        robot: The robot the chain was built from.
        model: Pinocchio model: the robot's joints, then the pseudo-joints, and a
            frame per target (``"target"`` for the first link by default).
        collision_model: The robot's collision geometry (valid for ``model``).
        visual_model: The robot's visual geometry (valid for ``model``).
        links: The virtual links, in the order they were attached.
    """

    def __init__(self, robot: Robot, model: pin.Model, links: Sequence[VirtualLink]) -> None:
        self.robot = robot
        self.model = model
        self.collision_model = robot.collision_model
        self.visual_model = robot.visual_model
        self.links: tuple[VirtualLink, ...] = tuple(links)
        self._data = model.createData()
        self._robot_data = robot.model.createData()
        self._frame_ids = {frame.name: index for index, frame in enumerate(model.frames)}

    # -- sizes and indices --------------------------------------------------------
    @property
    def robot_nq(self) -> int:
        """Size of the robot's configuration vector."""
        return int(self.robot.model.nq)

    @property
    def robot_nv(self) -> int:
        """Size of the robot's velocity vector."""
        return int(self.robot.model.nv)

    @property
    def robot_indices(self) -> np.ndarray:
        """Indices of the robot's coordinates in ``v`` (also in ``q`` for Euclidean robots)."""
        return np.arange(self.robot_nv)

    @property
    def virtual_indices(self) -> np.ndarray:
        """Indices of every pseudo-joint's coordinate in ``v``."""
        return np.arange(self.robot_nv, int(self.model.nv))

    @property
    def virtual_q_indices(self) -> np.ndarray:
        """Indices of every pseudo-joint's coordinate in ``q``."""
        return np.arange(self.robot_nq, int(self.model.nq))

    def link(self, key: int | str = 0) -> VirtualLink:
        """A virtual link by index or name."""
        if isinstance(key, str):
            for candidate in self.links:
                if candidate.name == key:
                    return candidate
            raise NameNotFound("virtual link", key, [candidate.name for candidate in self.links])
        if isinstance(key, bool) or not isinstance(key, (int, np.integer)) or not 0 <= key < len(self.links):
            raise InvalidInput("link", key, f"an index in [0, {len(self.links) - 1}] or a link name")
        return self.links[int(key)]

    def frame_id(self, name: str) -> int:
        """Index of a frame of the extended model (robot frames and targets)."""
        if name not in self._frame_ids:
            raise FrameNotFound(name, self._frame_ids)
        return self._frame_ids[name]

    # -- configurations -----------------------------------------------------------
    def check_q(self, q: Any) -> np.ndarray:
        """Return ``q`` as a finite extended configuration, or raise :class:`InvalidInput`."""
        return as_vector("q", q, int(self.model.nq))

    def check_q_robot(self, q_robot: Any) -> np.ndarray:
        """Return ``q_robot`` as a finite robot configuration, or raise :class:`InvalidInput`
        (a wrong length lists the robot's coordinates in order)."""
        if np.ndim(q_robot) == 1 and np.shape(q_robot)[0] != self.robot_nq:
            raise InvalidInput("q_robot", list(np.asarray(q_robot).tolist()),
                               f"a vector of length {self.robot_nq} (got length {np.shape(q_robot)[0]}), in the "
                               "order: " + ", ".join(self.robot.coordinate_names))
        return as_vector("q_robot", q_robot, self.robot_nq)

    def split(self, q: Any) -> tuple[np.ndarray, np.ndarray]:
        """Split an extended configuration into (robot's q, virtual coordinates)."""
        q = self.check_q(q)
        return q[: self.robot_nq].copy(), q[self.robot_nq :].copy()

    def join(self, q_robot: Any, s: Any) -> np.ndarray:
        """Concatenate the robot's q and the virtual coordinates of every link."""
        q_robot = self.check_q_robot(q_robot)
        s = as_vector("s", s, int(self.model.nq) - self.robot_nq)
        return np.concatenate([q_robot, s])

    def configuration(
        self,
        q_robot: Any,
        target_in_world: Any,
        pan_hint: float = 0.0,
    ) -> np.ndarray:
        r"""The extended configuration whose target frames reach the given targets.

        The inverse of eq. (2) (planar) and of the spatial chain: for each virtual
        link, the target expressed in its camera frame gives the pseudo-joints.

        Args:
            q_robot: The robot's configuration (size ``robot.nq``).
            target_in_world: One target position [m] shared by all links, or one per
                link (shape ``(n_links, 3)``). Planar links accept (x, y) or (x, y, z)
                with z in the camera's plane.
            pan_hint: ``pan`` [rad] used where it is undefined (the target on the
                camera's y axis, tilt = +-90 deg).

        Returns:
            ``q`` of size ``model.nq``: ``q_robot`` then each link's coordinates.

        Raises:
            SingularConfiguration: a target within ``MIN_RANGE`` of its camera.
            InvalidInput: bad shapes, NaN/inf, or a planar target off the plane.
        """
        q_robot = self.check_q_robot(q_robot)
        targets = self._targets(target_in_world)
        parts = [q_robot]
        for link, target in zip(self.links, targets):
            parts.append(self._virtual_coordinates(link, q_robot, target, pan_hint))
        return np.concatenate(parts)

    def virtual_coordinates(self, q_robot: Any, target_in_world: Any, link: int | str = 0, pan_hint: float = 0.0) -> np.ndarray:
        """Pseudo-joint values of one link that put its target at ``target_in_world``."""
        virtual_link = self.link(link)
        q_robot = self.check_q_robot(q_robot)
        target = self._target(virtual_link, target_in_world, "target_in_world")
        return self._virtual_coordinates(virtual_link, q_robot, target, pan_hint)

    def _targets(self, target_in_world: Any) -> list[np.ndarray]:
        array = np.asarray(target_in_world, dtype=float) if not isinstance(target_in_world, str) else None
        if array is not None and array.ndim == 2:
            if array.shape[0] != len(self.links):
                raise InvalidInput(
                    "target_in_world", target_in_world, f"one position, or {len(self.links)} positions (one per link)"
                )
            return [self._target(link, row, f"target_in_world[{i}]") for i, (link, row) in enumerate(zip(self.links, array))]
        return [self._target(link, target_in_world, "target_in_world") for link in self.links]

    def _target(self, link: VirtualLink, value: Any, name: str) -> np.ndarray:
        array = as_vector(name, value)
        if link.kind == "planar" and array.shape[0] == 2:
            return array
        if array.shape[0] != 3:
            allowed = "a position (x, y) or (x, y, z) [m]" if link.kind == "planar" else "a position (x, y, z) [m]"
            raise InvalidInput(name, value, allowed)
        return array

    def camera_pose(self, q: Any, link: int | str = 0) -> pin.SE3:
        """Pose of a link's camera frame in the world (``q`` extended or robot-only)."""
        virtual_link = self.link(link)
        q = np.asarray(q, dtype=float)
        if q.shape == (self.robot_nq,):
            q_robot = self.check_q_robot(q)
        else:
            q_robot = self.check_q(q)[: self.robot_nq]
        return self._camera_pose(virtual_link, q_robot)

    def _camera_pose(self, link: VirtualLink, q_robot: np.ndarray) -> pin.SE3:
        frame_id = self.robot.frame_id(link.mount_frame or link.camera_frame)
        pin.framesForwardKinematics(self.robot.model, self._robot_data, q_robot)
        return self._robot_data.oMf[frame_id] * link.camera_offset

    def _virtual_coordinates(self, link: VirtualLink, q_robot: np.ndarray, target: np.ndarray, pan_hint: float) -> np.ndarray:
        camera = self._camera_pose(link, q_robot)
        if link.kind == "planar" and target.shape[0] == 2:
            target = np.array([target[0], target[1], camera.translation[2]])
        p = camera.rotation.T @ (target - camera.translation)  # target in the camera frame
        if link.kind == "planar":
            if abs(p[2]) > PLANE_TOLERANCE:
                raise InvalidInput(
                    "target_in_world", target.tolist(), f"a point in the plane of camera {link.camera_frame!r}",
                    f"it is {p[2]:.3g} m off the plane",
                )
            r = float(np.hypot(p[0], p[1]))
            if r < MIN_RANGE:
                raise SingularConfiguration("range", r, MIN_RANGE, "the target is at the camera")
            return np.array([np.arctan2(p[1], p[0]), r])
        r = float(np.linalg.norm(p))
        if r < MIN_RANGE:
            raise SingularConfiguration("range", r, MIN_RANGE, "the target is at the camera")
        horizontal = float(np.hypot(p[0], p[2]))
        tilt = np.arctan2(-p[1], horizontal)
        pan = np.arctan2(p[0], p[2]) if horizontal > POLE_TOLERANCE * r else float(pan_hint)
        return np.array([pan, tilt, r])

    # -- kinematics of the extended chain -----------------------------------------
    def target_position(self, q: Any, link: int | str = 0) -> np.ndarray:
        """Eq. (2): the target frame's position in the world [m]; shape (2,) planar, (3,) spatial."""
        virtual_link = self.link(link)
        q = self.check_q(q)
        pin.framesForwardKinematics(self.model, self._data, q)
        position = self._data.oMf[virtual_link.target_frame_id].translation.copy()
        return position[:2] if virtual_link.kind == "planar" else position

    def target_jacobian(self, q: Any, link: int | str = 0) -> np.ndarray:
        r"""Eq. (3): :math:`J_t = \partial X_t / \partial \Phi`, shape (2|3, model.nv).

        The linear part of the target frame's Jacobian in LOCAL_WORLD_ALIGNED.
        """
        virtual_link = self.link(link)
        q = self.check_q(q)
        jacobian = pin.computeFrameJacobian(
            self.model, self._data, q, virtual_link.target_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )[:3].copy()
        return jacobian[:2] if virtual_link.kind == "planar" else jacobian

    def neutral(self) -> np.ndarray:
        """Neutral extended configuration (virtual coordinates at mid-range)."""
        q = pin.neutral(self.model)
        for link in self.links:
            q[link.q_indices] = 0.0
            q[link.q_indices[-1]] = 0.5 * (link.depth_range[0] + link.depth_range[1])
        return q

    def __repr__(self) -> str:
        names = ", ".join(f"{link.name}:{link.kind}@{link.camera_frame}" for link in self.links)
        return f"Chain(robot={self.robot.name!r}, nq={self.model.nq}, nv={self.model.nv}, links=[{names}])"


def attach_virtual_link(
    robot: Robot | Chain,
    camera_frame: str,
    kind: str = "spatial",
    fov: float | Sequence[float] = DEFAULT_FOV,
    depth_range: Sequence[float] = DEFAULT_DEPTH_RANGE,
    name: str | None = None,
    camera_offset: Any = None,
) -> Chain:
    """Append a virtual link from ``camera_frame`` to a target.

    Args:
        robot: A :class:`Robot`, or a :class:`Chain` to add one more virtual link to
            (two cameras to one target, one camera to two targets, ...).
        camera_frame: Frame of the robot where the link starts. Spatial: the
            optical frame (z along the optical axis, x right, y down). Planar: x
            along the viewing direction, z normal to the plane of motion.
        kind: ``"spatial"`` (pan, tilt, range) or ``"planar"`` (theta, range).
        fov: Field of view in [deg]: (horizontal, vertical), horizontal in (0, 360)
            and vertical in (0, 180), or one number for both; planar uses the
            horizontal one.
        depth_range: (near, far) in [m], 0 <= near < far.
        name: The link's name, also its target frame's; default ``"target"`` for
            the first link, ``"target_1"``, ``"target_2"``, ... for the next.
        camera_offset: The camera's pose in ``camera_frame``: 6 numbers, xyz [m] then
            roll, pitch, yaw [rad] (``pin.rpy.rpyToMatrix``), or a ``pin.SE3``; default
            none. A camera is rarely at a URDF frame's origin (a wrist camera sits beside
            the flange, an optical frame a few cm off the link): the offset becomes a fixed
            frame ``{name}_camera`` of ``chain.model``, the link's ``camera_frame``, so the
            chain, the distance engine, the MuJoCo scene and the viewers all start the line
            of sight there.

    Returns:
        A new :class:`Chain`; the input is not modified.

    Raises:
        FrameNotFound: ``camera_frame`` is not a frame of the robot (lists them).
        InvalidInput: bad ``kind``, ``fov``, ``depth_range`` or ``name``.
    """
    kind = one_of("kind", kind, KINDS)
    horizontal, vertical = _fov_pair(fov)
    near, far = as_interval("depth_range", depth_range, positive=True)
    if isinstance(robot, Chain):
        base_robot, base_model, links = robot.robot, robot.model, list(robot.links)
    elif isinstance(robot, Robot):
        base_robot, base_model, links = robot, robot.model, []
    else:
        raise InvalidInput("robot", type(robot).__name__, "a vlink Robot (vlink.load_robot) or Chain")
    if camera_frame not in base_robot.frames:
        raise FrameNotFound(camera_frame, base_robot.frames)
    if name is None:
        name = "target" if not links else f"target_{len(links)}"
    existing = {frame.name for frame in base_model.frames}
    if not isinstance(name, str) or not name or name in existing:
        raise InvalidInput("name", name, "a new frame name, not one of the model's frames")
    offset = camera_offset_of(camera_offset)

    model = pin.Model(base_model)
    mount_frame, camera_frame_id = camera_frame, base_robot.frame_id(camera_frame)
    if offset is not None:
        camera_frame = f"{name}_camera"
        if camera_frame in existing:
            raise InvalidInput("name", name, f"a name whose camera frame {camera_frame!r} is not a frame of the model")
        mount = model.frames[camera_frame_id]
        camera_frame_id = int(model.addFrame(pin.Frame(camera_frame, mount.parentJoint, camera_frame_id,
                                                       mount.placement * offset, pin.FrameType.OP_FRAME)))
    frame = model.frames[camera_frame_id]
    if kind == "spatial":
        joints: tuple[tuple[str, Any, float, float], ...]
        half_h, half_v = np.deg2rad(horizontal) / 2.0, np.deg2rad(vertical) / 2.0
        joints = (
            ("pan", pin.JointModelRY(), -half_h, half_h),
            ("tilt", pin.JointModelRX(), -half_v, half_v),
            ("range", pin.JointModelPZ(), near, far),
        )
    else:
        half_h = np.deg2rad(horizontal) / 2.0
        joints = (
            ("theta", pin.JointModelRZ(), -half_h, half_h),
            ("range", pin.JointModelPX(), near, far),
        )
    parent = frame.parentJoint
    placement = frame.placement
    joint_ids = []
    parent_frame = camera_frame_id
    for coordinate, joint_model, low, high in joints:
        joint_id = model.addJoint(
            parent,
            joint_model,
            placement,
            f"{name}_{coordinate}",
            np.zeros(1),
            np.array([np.inf]),
            np.array([low]),
            np.array([high]),
        )
        model.appendBodyToJoint(joint_id, pin.Inertia.Zero(), pin.SE3.Identity())
        parent_frame = model.addJointFrame(joint_id, parent_frame)
        joint_ids.append(joint_id)
        parent, placement = joint_id, pin.SE3.Identity()
    target_frame_id = model.addFrame(
        pin.Frame(name, joint_ids[-1], parent_frame, pin.SE3.Identity(), pin.FrameType.OP_FRAME)
    )
    # Frame indices of earlier links stay valid: frames are only appended.
    q_indices = np.array([model.joints[j].idx_q for j in joint_ids])
    v_indices = np.array([model.joints[j].idx_v for j in joint_ids])
    link = VirtualLink(
        name=name,
        kind=kind,
        camera_frame=camera_frame,
        camera_frame_id=camera_frame_id,
        target_frame_id=int(target_frame_id),
        joint_ids=tuple(int(j) for j in joint_ids),
        q_indices=q_indices,
        v_indices=v_indices,
        coordinate_names=tuple(coordinate for coordinate, *_ in joints),
        fov=(horizontal, vertical if kind == "spatial" else horizontal),
        depth_range=(near, far),
        lower=np.array([low for _, _, low, _ in joints]),
        upper=np.array([high for _, _, _, high in joints]),
        mount_frame=mount_frame,
        camera_offset=pin.SE3.Identity() if offset is None else offset,
    )
    return Chain(base_robot, model, [*links, link])


def camera_offset_of(value: Any) -> pin.SE3 | None:
    """A camera offset as a ``pin.SE3``: ``None`` stays None, a ``pin.SE3`` is copied, 6
    numbers are xyz [m] then roll, pitch, yaw [rad].

    Raises:
        InvalidInput: anything else (the error names what is allowed).
    """
    if value is None:
        return None
    if isinstance(value, pin.SE3):
        return value.copy()
    allowed = "None, a pin.SE3, or 6 numbers: x, y, z [m] then roll, pitch, yaw [rad]"
    if isinstance(value, str) or np.ndim(value) != 1 or len(value) != 6:
        raise InvalidInput("camera_offset", value, allowed)
    numbers = as_vector("camera_offset", value, 6)
    return pin.SE3(pin.rpy.rpyToMatrix(*numbers[3:]), numbers[:3].copy())


def _fov_pair(fov: Any) -> tuple[float, float]:
    if np.ndim(fov) == 0:
        value = as_float("fov", fov)
        pair = (value, value)
    else:
        vector = as_vector("fov", fov)
        if vector.shape[0] != 2:
            raise InvalidInput("fov", fov, "one angle or (horizontal, vertical) in [deg]")
        pair = (float(vector[0]), float(vector[1]))
    if not 0.0 < pair[0] < 360.0 or not 0.0 < pair[1] < 180.0:
        raise InvalidInput("fov", fov, "a horizontal angle in (0, 360) and a vertical one in (0, 180) [deg]")
    return pair
