r"""What the loop drives: a :class:`Plant` takes the velocity command and says where the robot is.

:class:`Simulation` reads the robot's configuration from its plant each step, runs
the controller, and hands the command back for one control period. The kinematic
integrator (:class:`KinematicPlant`) is the paper's plant: the robot follows the
command exactly. A physics simulator (``vlink.mujoco.MujocoPlant``) is another:
actuators track the command under dynamics, and the measured ``q`` is what the
controller sees next.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np
import pinocchio as pin


@runtime_checkable
class Plant(Protocol):
    """A robot that takes velocity commands (Pinocchio's ``q``/``v`` conventions)."""

    def reset(self, q_robot: np.ndarray) -> None:
        """Put the robot at ``q_robot``, at rest."""
        ...

    def configuration(self) -> np.ndarray:
        """The robot's configuration now (a new array, ``nq`` of the robot)."""
        ...

    def apply(self, q_dot: np.ndarray, t: float, dt: float) -> dict[str, float]:
        """Hold the velocity command ``q_dot`` (``nv``) from ``t`` to ``t + dt`` [s].

        Returns:
            Extra values for the step's log record (e.g. ``servo_error``), possibly none.
        """
        ...


class KinematicPlant:
    r"""The ideal plant: :math:`q \leftarrow q \oplus \dot q\, dt` (``pinocchio.integrate``).

    Args:
        model: The robot's Pinocchio model.
        q0: Initial configuration.
    """

    def __init__(self, model: pin.Model, q0: Any) -> None:
        self.model = model
        self._q = np.array(q0, dtype=float)

    def reset(self, q_robot: np.ndarray) -> None:
        self._q = np.array(q_robot, dtype=float)

    def configuration(self) -> np.ndarray:
        return self._q.copy()

    def apply(self, q_dot: np.ndarray, t: float, dt: float) -> dict[str, float]:
        self._q = pin.integrate(self.model, self._q, np.asarray(q_dot, dtype=float) * dt)
        return {}

    def __repr__(self) -> str:
        return f"KinematicPlant({self.model.name!r})"
