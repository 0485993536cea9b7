r"""Task 2 of the paper: keep the camera at a given pose relative to the target."""

from __future__ import annotations

import numpy as np

from vlink.validation import as_float
from vlink.exceptions import InvalidInput
from vlink.model.state import State
from vlink.model.virtual_link import Chain
from vlink.tasks.task import Equality
from vlink.tasks.tracking_task import VirtualCoordinateTask

WORLD_UP = np.array([0.0, 0.0, 1.0])


class RelativePose(VirtualCoordinateTask):
    r"""Task 2: the target at a given range and bearing from the camera, optionally a roll.

    The bearing and range are the virtual coordinates, so the position part is
    :math:`\dot s = -k (s - s^*)`. The optional roll is the camera's rotation about
    its optical axis, measured as :math:`\rho = \arcsin(x_c \cdot e_z)` (the angle of
    the image's x axis above the world's horizontal plane; 0 is a level image), with
    :math:`\dot\rho = (x_c \times e_z)^T \omega_c / \cos\rho` exactly.

    Args:
        chain: The chain (spatial link for ``roll``).
        range: Goal range [m].
        pan: Goal pan [rad] (planar: theta).
        tilt: Goal tilt [rad] (spatial only).
        gain: Convergence rate in [1/s] (default 1.0).
        roll: Goal roll [rad] in (-pi/2, pi/2), or ``None`` to leave it free.
        link: Index or name of the virtual link (default 0).
        name: Label (default ``"relative_pose"``).
    """

    def __init__(
        self,
        chain: Chain,
        range: float,
        pan: float = 0.0,
        tilt: float = 0.0,
        gain: float = 1.0,
        roll: float | None = None,
        link: int | str = 0,
        name: str = "relative_pose",
    ) -> None:
        virtual_link = chain.link(link)
        names = virtual_link.coordinate_names
        values = {"range": range, "pan": pan, "tilt": tilt}
        goals = {}
        for coordinate in names:
            key = "pan" if coordinate == "theta" else coordinate  # the planar bearing takes the pan argument
            goals[coordinate] = as_float(key, values[key])
        low, high = virtual_link.lower, virtual_link.upper
        for i, coordinate in enumerate(names):
            if not low[i] <= goals[coordinate] <= high[i]:
                raise InvalidInput(coordinate, goals[coordinate], f"a value in the link's limits [{low[i]:.4g}, {high[i]:.4g}]")
        super().__init__(chain, link, goals, gain, None, name)
        self.roll = None
        if roll is not None:
            if virtual_link.kind != "spatial":
                raise InvalidInput("roll", roll, "None for a planar link")
            roll = as_float("roll", roll)
            if not -np.pi / 2 < roll < np.pi / 2:
                raise InvalidInput("roll", roll, "an angle in (-pi/2, pi/2) [rad]")
            self.roll = roll

    def roll_angle(self, state: State) -> float:
        """The camera's roll [rad] at ``state``."""
        x_axis = state.frame_pose(self.link.camera_frame_id).rotation[:, 0]
        return float(np.arcsin(np.clip(x_axis @ WORLD_UP, -1.0, 1.0)))

    def compute_error(self, state: State) -> np.ndarray:
        error = super().compute_error(state)
        if self.roll is None:
            return error
        return np.append(error, self.roll_angle(state) - self.roll)

    def compute_jacobian(self, state: State) -> np.ndarray:
        J = super().compute_jacobian(state)
        if self.roll is None:
            return J
        rotation = state.frame_pose(self.link.camera_frame_id).rotation
        x_axis = rotation[:, 0]
        angular = state.frame_jacobian(self.link.camera_frame_id)[3:]
        # d(x . e_z)/dt = (omega x x) . e_z = omega . (x x e_z); divide by cos(roll).
        cos_roll = max(np.sqrt(max(1.0 - (x_axis @ WORLD_UP) ** 2, 0.0)), 1e-6)
        row = np.cross(x_axis, WORLD_UP) @ angular / cos_roll
        return np.vstack([J, row])

    def compute_equality(self, state: State) -> Equality:
        self.check_state(state)
        return Equality(self.compute_jacobian(state), -self.gain * self.compute_error(state))
