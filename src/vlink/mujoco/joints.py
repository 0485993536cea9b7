"""The joint correspondence between a Pinocchio model and a MuJoCo model, by name.

MuJoCo orders joints as its URDF importer meets them, which need not be Pinocchio's
order, so nothing is assumed: each Pinocchio joint is looked up by name, and the map
checks that the kinds agree (revolute <-> hinge, prismatic <-> slide) and that no joint
is missing on either side (``other_joints=True`` lets MuJoCo hold joints of other objects,
as a mink scene may). Continuous joints are stored by Pinocchio as (cos, sin)
(``nq = 2``, ``nv = 1``) and by MuJoCo as an angle; the map converts both ways.
Velocities and Jacobian columns map dof by dof (every joint here has ``nv = 1``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from vlink.exceptions import InvalidInput, ModelMismatch

from .errors import JointKindMismatch, JointNotFound


@dataclass(frozen=True)
class JointPair:
    """One joint in both models.

    Attributes:
        name: The joint's name (the same in both).
        kind: ``"revolute"``, ``"continuous"`` or ``"prismatic"``.
        q_index: First index of the joint in Pinocchio's ``q``.
        v_index: Its index in Pinocchio's ``v``.
        qpos_address: Its address in MuJoCo's ``qpos``.
        dof_address: Its address in MuJoCo's ``qvel`` (and ``qfrc_*``).
        mujoco_id: Its MuJoCo joint id.
    """

    name: str
    kind: str
    q_index: int
    v_index: int
    qpos_address: int
    dof_address: int
    mujoco_id: int


class JointMap:
    """Pinocchio ``q``/``v`` indices <-> MuJoCo ``qpos``/``qvel`` addresses, by joint name.

    Args:
        pin_model: The robot's Pinocchio model (every joint 1-DOF: revolute,
            continuous or prismatic).
        mj_model: The MuJoCo model (it may have more bodies).
        other_joints: Allow MuJoCo joints that the Pinocchio model lacks (other objects
            of a scene): they keep their ``qpos`` in :meth:`full_qpos` and get zero
            velocities and Jacobian columns. Default ``False``: such a joint is an error.

    Attributes:
        pin_model, mj_model: The two models.
        nq, nv: Pinocchio's sizes; ``mujoco_nq``, ``mujoco_nv``: MuJoCo's.

    Raises:
        JointNotFound: a Pinocchio joint has no MuJoCo joint of its name, or (without
            ``other_joints``) a MuJoCo joint has no Pinocchio joint (names the joint).
        JointKindMismatch: a joint of a kind the map does not handle (free flyer,
            spherical, ...) or whose kinds differ between the models.
        Both are :class:`vlink.ModelMismatch` errors.
    """

    def __init__(self, pin_model: pin.Model, mj_model: Any, *, other_joints: bool = False) -> None:
        import mujoco

        if not isinstance(pin_model, pin.Model):
            raise InvalidInput("pin_model", type(pin_model).__name__, "a pinocchio.Model")
        if not isinstance(mj_model, mujoco.MjModel):
            raise InvalidInput("mj_model", type(mj_model).__name__, "a mujoco.MjModel")
        self.pin_model, self.mj_model = pin_model, mj_model
        self.nq = int(pin_model.nq)
        self.nv = int(pin_model.nv)
        self.mujoco_nq, self.mujoco_nv = int(mj_model.nq), int(mj_model.nv)
        self.other_joints = bool(other_joints)
        mj_names = [mj_model.joint(i).name for i in range(mj_model.njnt)]
        pairs = []
        for joint_id in range(1, pin_model.njoints):
            name = pin_model.names[joint_id]
            joint = pin_model.joints[joint_id]
            kind = _pin_kind(name, joint)
            if name not in mj_names:
                raise JointNotFound(name, mj_names)
            mj_id = mj_names.index(name)
            mj_type = int(mj_model.jnt_type[mj_id])
            expected = mujoco.mjtJoint.mjJNT_SLIDE if kind == "prismatic" else mujoco.mjtJoint.mjJNT_HINGE
            if mj_type != int(expected):
                raise JointKindMismatch(
                    f"joint {name!r}", f"MuJoCo type {mujoco.mjtJoint(mj_type).name}", f"{expected.name} (Pinocchio {kind})"
                )
            pairs.append(
                JointPair(
                    name, kind, int(joint.idx_q), int(joint.idx_v),
                    int(mj_model.jnt_qposadr[mj_id]), int(mj_model.jnt_dofadr[mj_id]), mj_id,
                )
            )
        pin_names = {pair.name for pair in pairs}
        for name in mj_names if not self.other_joints else ():
            if name not in pin_names:
                raise JointNotFound(name, sorted(pin_names), side="Pinocchio model")
        self.pairs: tuple[JointPair, ...] = tuple(sorted(pairs, key=lambda pair: pair.v_index))
        self.names = tuple(pair.name for pair in self.pairs)
        self.qpos_addresses = np.array([pair.qpos_address for pair in self.pairs], dtype=int)
        self.dof_addresses = np.array([pair.dof_address for pair in self.pairs], dtype=int)
        self._continuous = [pair for pair in self.pairs if pair.kind == "continuous"]
        self._plain_q = np.array([pair.q_index for pair in self.pairs if pair.kind != "continuous"], dtype=int)
        self._plain_qpos = np.array([pair.qpos_address for pair in self.pairs if pair.kind != "continuous"], dtype=int)
        self.v_indices = np.array([pair.v_index for pair in self.pairs], dtype=int)
        self._qpos0 = np.array(mj_model.qpos0, dtype=float)
        self._joint_names = tuple(mj_names)

    def qpos_of(self, q: np.ndarray) -> np.ndarray:
        """MuJoCo joint coordinates (one per DOF, in Pinocchio's ``v`` order) of a Pinocchio ``q``."""
        out = np.empty(self.nv)
        for pair in self.pairs:
            if pair.kind == "continuous":
                out[pair.v_index] = np.arctan2(q[pair.q_index + 1], q[pair.q_index])
            else:
                out[pair.v_index] = q[pair.q_index]
        return out

    def write_qpos(self, qpos: np.ndarray, q: np.ndarray) -> None:
        """Write a Pinocchio ``q`` into MuJoCo's full ``qpos`` (in place)."""
        qpos[self._plain_qpos] = q[self._plain_q]
        for pair in self._continuous:
            qpos[pair.qpos_address] = np.arctan2(q[pair.q_index + 1], q[pair.q_index])

    def q_of(self, qpos: np.ndarray) -> np.ndarray:
        """Pinocchio ``q`` (size ``nq``) from MuJoCo's full ``qpos``."""
        q = np.empty(self.nq)
        q[self._plain_q] = qpos[self._plain_qpos]
        for pair in self._continuous:
            angle = qpos[pair.qpos_address]
            q[pair.q_index], q[pair.q_index + 1] = np.cos(angle), np.sin(angle)
        return q

    def full_qpos(self, q: np.ndarray, qpos: np.ndarray | None = None) -> np.ndarray:
        """A whole MuJoCo ``qpos`` (size ``mujoco_nq``) of a Pinocchio ``q``: a copy of ``qpos``
        (default the model's ``qpos0``) with the robot's joints written."""
        out = self._qpos0.copy() if qpos is None else np.array(qpos, dtype=float)
        self.write_qpos(out, np.asarray(q, dtype=float))
        return out

    def qvel_of(self, v: np.ndarray) -> np.ndarray:
        """A MuJoCo ``qvel`` (size ``mujoco_nv``) of a Pinocchio velocity (zeros for other joints' dofs)."""
        out = np.zeros(self.mujoco_nv)
        out[self.dof_addresses] = np.asarray(v, dtype=float)[self.v_indices]
        return out

    def v_of(self, qvel: np.ndarray) -> np.ndarray:
        """The Pinocchio velocity (size ``nv``) of a MuJoCo ``qvel``."""
        out = np.zeros(self.nv)
        out[self.v_indices] = np.asarray(qvel, dtype=float)[self.dof_addresses]
        return out

    def mujoco_columns(self, jacobian: np.ndarray) -> np.ndarray:
        """A Jacobian over Pinocchio's ``v`` (``m x nv``) as one over MuJoCo's dofs
        (``m x mujoco_nv``; zero columns for other joints' dofs)."""
        jacobian = np.asarray(jacobian, dtype=float)
        out = np.zeros((jacobian.shape[0], self.mujoco_nv))
        out[:, self.dof_addresses] = jacobian[:, self.v_indices]
        return out

    def check_model(self, model: Any) -> None:
        """``model`` must be this map's MuJoCo model, or one with the same joints (names, nq, nv).

        Raises:
            ModelMismatch: another model, naming both models' sizes and joints.
        """
        if model is self.mj_model:
            return
        import mujoco

        if not isinstance(model, mujoco.MjModel):
            raise ModelMismatch(f"configuration.model is a {type(model).__name__}; expected the mujoco.MjModel "
                                "this object was built for")
        names = tuple(model.joint(j).name for j in range(model.njnt))
        if (int(model.nq), int(model.nv), names) != (self.mujoco_nq, self.mujoco_nv, self._joint_names):
            raise ModelMismatch(
                f"configuration.model (nq = {model.nq}, nv = {model.nv}, joints {list(names)}) is not the MuJoCo "
                f"model this object was built for (nq = {self.mujoco_nq}, nv = {self.mujoco_nv}, joints "
                f"{list(self._joint_names)})"
            )

    def __repr__(self) -> str:
        return f"JointMap({len(self.pairs)} joints: {', '.join(self.names)})"


def _pin_kind(name: str, joint) -> str:
    short = joint.shortname()
    if joint.nv != 1 or joint.nq not in (1, 2) or "Mimic" in short or "Composite" in short:
        raise JointKindMismatch(f"joint {name!r}", short, "a 1-DOF revolute, continuous or prismatic joint")
    if joint.nq == 2:
        return "continuous"
    return "prismatic" if short.startswith("JointModelP") else "revolute"
