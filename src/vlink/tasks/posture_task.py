r"""A low-priority posture task: the robot toward a reference configuration."""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from vlink.validation import as_float
from vlink.model.state import State
from vlink.model.virtual_link import Chain
from vlink.tasks.task import Equality, Task, rows_overridden


class Posture(Task):
    r"""Rows :math:`\dot q = k\,(q_{ref} \ominus q)` over the robot's joints.

    Uses ``pinocchio.difference`` so non-Euclidean joints (continuous wheels) work.
    Meant as the lowest level: it only uses freedom nothing else needs.

    Args:
        chain: The chain.
        q_ref: Reference robot configuration (size ``robot.nq``; default the neutral one).
        gain: :math:`k` in [1/s] (default 0.5).
        name: Label (default ``"posture"``).
    """

    def __init__(self, chain: Chain, q_ref: Any = None, gain: float = 0.5, name: str = "posture") -> None:
        super().__init__(chain, name)
        self.q_ref = chain.robot.neutral() if q_ref is None else chain.check_q_robot(q_ref)
        self.gain = as_float("gain", gain, nonnegative=True)
        self._jacobian: np.ndarray | None = None  # constant: made once (compute_jacobian)

    def compute_error(self, state: State) -> np.ndarray:
        """:math:`q \\ominus q_{ref}` over the robot's velocity coordinates."""
        q_robot = np.array(state.q[: self.chain.robot_nq])
        return pin.difference(self.chain.robot.model, self.q_ref, q_robot)

    def compute_jacobian(self, state: State) -> np.ndarray:
        """Rows of the identity at the robot's joints (a fresh copy of one made at the first call)."""
        if self._jacobian is None or self._jacobian.shape[1] != state.nv:
            J = np.zeros((self.chain.robot_nv, state.nv))
            J[:, : self.chain.robot_nv] = np.eye(self.chain.robot_nv)
            self._jacobian = J
        return self._jacobian.copy()

    def compute_equality(self, state: State) -> Equality:
        self.check_state(state)
        return Equality(self.compute_jacobian(state), -self.gain * self.compute_error(state))

    def joint_space_motion(self, state: State) -> np.ndarray:
        r""":math:`J^T \dot x` (eq. 12's term): the posture's rates over the robot's joints, zeros elsewhere."""
        if rows_overridden(self, Posture):
            return Task.joint_space_motion(self, state)
        self.check_state(state)
        motion = np.zeros(state.nv)
        motion[: self.chain.robot_nv] = -self.gain * self.compute_error(state)
        return motion
