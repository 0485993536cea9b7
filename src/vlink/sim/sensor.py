r"""What the loop senses: a :class:`Sensor` returns one :class:`~vlink.Measurement` per virtual link.

:class:`Simulation` asks its sensor for the target's pseudo-joints (bearing and
range) each step and passes the measurements through the same faults, estimator,
hold and log whatever the sensor is. :class:`GeometricSensor` is vlink's own camera:
the true geometry, Gaussian noise, the field of view and depth range, occlusion by
the distance engine. A rendered camera with a detector on the pixels
(``vlink.mujoco.RenderedCamera``) is another.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from vlink.sim.camera import Measurement, SimulatedCamera


@runtime_checkable
class Sensor(Protocol):
    """Measures every virtual link's coordinates of a chain."""

    def measure(self, q_robot: np.ndarray, target_in_world: np.ndarray, t: float) -> list[Measurement]:
        """One measurement per virtual link, in the chain's order, at time ``t`` [s]."""
        ...

    def extras(self) -> dict[str, float]:
        """Extra values of the last :meth:`measure` for the step's log record (e.g. ``render_time``)."""
        ...


class GeometricSensor:
    """One :class:`~vlink.SimulatedCamera` per virtual link, measured in turn.

    Args:
        cameras: The cameras, one per virtual link of the chain, in order.
    """

    def __init__(self, cameras: Sequence[SimulatedCamera]) -> None:
        self.cameras = list(cameras)

    def measure(self, q_robot: np.ndarray, target_in_world: np.ndarray, t: float) -> list[Measurement]:
        return [camera.measure(q_robot, target_in_world) for camera in self.cameras]

    def extras(self) -> dict[str, float]:
        return {}

    def __repr__(self) -> str:
        return f"GeometricSensor({len(self.cameras)} cameras)"
