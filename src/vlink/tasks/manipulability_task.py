r"""Optional manipulability gradient of a frame: :math:`w = \sqrt{\det(J J^T)}`."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from vlink.validation import as_float
from vlink.model.state import State
from vlink.model.virtual_link import Chain
from vlink.tasks.task import Equality, Task

# Central-difference step [rad or m] of the manipulability gradient.
GRADIENT_STEP = 1e-6


class Manipulability(Task):
    r"""Climb the manipulability :math:`w(q) = \sqrt{\det(J J^T)}` of a robot frame.

    ``J`` is the frame's 6 x nv Jacobian over the robot's joints (LOCAL). The rows are
    :math:`\dot q = k \nabla_q w`, computed by central differences; meant as a low
    priority.

    Args:
        chain: The chain.
        frame: A robot frame name (e.g. ``"flange"``).
        gain: :math:`k` (default 1.0), in [1/s] per unit of :math:`w`.
        name: Label (default ``"manipulability"``).
    """

    def __init__(self, chain: Chain, frame: str, gain: float = 1.0, name: str = "manipulability") -> None:
        super().__init__(chain, name)
        self.frame = frame
        self.frame_id = chain.robot.frame_id(frame)
        self.gain = as_float("gain", gain, nonnegative=True)
        self._data = chain.robot.model.createData()

    def manipulability(self, q_robot: np.ndarray) -> float:
        """:math:`w` at a robot configuration."""
        model = self.chain.robot.model
        J = pin.computeFrameJacobian(model, self._data, q_robot, self.frame_id, pin.ReferenceFrame.LOCAL)
        rows = J if J.shape[0] <= J.shape[1] else J.T
        return float(np.sqrt(max(np.linalg.det(rows @ rows.T), 0.0)))

    def gradient(self, q_robot: np.ndarray) -> np.ndarray:
        """:math:`\\nabla_q w` by central differences through ``pinocchio.integrate``."""
        model = self.chain.robot.model
        gradient = np.zeros(model.nv)
        for i in range(model.nv):
            step = np.zeros(model.nv)
            step[i] = GRADIENT_STEP
            plus = self.manipulability(pin.integrate(model, q_robot, step))
            minus = self.manipulability(pin.integrate(model, q_robot, -step))
            gradient[i] = (plus - minus) / (2.0 * GRADIENT_STEP)
        return gradient

    def compute_equality(self, state: State) -> Equality:
        self.check_state(state)
        q_robot = np.array(state.q[: self.chain.robot_nq])
        J = np.zeros((self.chain.robot_nv, state.nv))
        J[:, : self.chain.robot_nv] = np.eye(self.chain.robot_nv)
        return Equality(J, self.gain * self.gradient(q_robot))
