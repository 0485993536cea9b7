"""What the controller, the tasks and the camera need of a distance engine.

:class:`vlink.DistanceQuery` is the engine; :class:`vlink.AppearingDistances` wraps
one per set of present obstacles. Anything else that meets :class:`DistanceEngine`
(say, a faster engine) can stand in for them in :class:`vlink.State`,
:class:`vlink.Controller` and :class:`vlink.Simulation`.

An engine may also offer ``refresh(q, t, data)``: :meth:`DistanceEngine.update` but for
the records, answering a :class:`vlink.geometry.close_pairs.ClosePairs` (the close pairs'
rate rows and values as arrays, their :class:`~vlink.Proximity` records made when first
read). :class:`vlink.State` calls it where it exists (issue 15: a step whose caller reads
no record makes none); it is not part of the protocol, so an engine without it still is one.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import pinocchio as pin

from vlink.geometry.proximity import Proximity


@runtime_checkable
class DistanceEngine(Protocol):
    """Nearest points between the robot, the lines of sight and the obstacles."""

    @property
    def proximities(self) -> tuple[Proximity, ...]:
        """The close pairs of the last :meth:`update`."""
        ...

    def place(self, q: Any, t: float = 0.0, data: pin.Data | None = None, jacobians: bool = False) -> None:
        """Place every shape at extended configuration ``q`` and time ``t`` [s] (no pairs computed)."""
        ...

    def update(self, q: Any, t: float = 0.0, data: pin.Data | None = None) -> tuple[Proximity, ...]:
        """Place the shapes and compute the close pairs with their Jacobians."""
        ...

    def line_of_sight_clearance(self, link: int | str = 0, obstacles: bool = True, robot: bool = True) -> float:
        """Signed distance [m] of a line of sight to the obstacles and/or the robot (last placement)."""
        ...

    def robot_clearance(self) -> float:
        """Signed distance [m] of the robot's links to the obstacles (last placement)."""
        ...

    def is_occluded(self, link: int | str | None = None) -> bool:
        """Whether a line of sight (or any, with ``None``) is blocked (last placement)."""
        ...
