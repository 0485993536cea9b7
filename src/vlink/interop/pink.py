"""vlink's virtual link as Pink barriers and a Pink task.

Add the line of sight to an existing Pink controller::

    from vlink.interop.pink import LineOfSightBarrier, FieldOfViewBarrier

    line_of_sight = LineOfSightBarrier(chain, world, target, safety=0.1)
    field_of_view = FieldOfViewBarrier(chain, target)
    ...
    line_of_sight.set_target(target); field_of_view.set_target(target)   # every step
    velocity = pink.solve_ik(configuration, tasks, dt, solver="proxqp",
                             barriers=[*barriers, line_of_sight, field_of_view])

The objects take a vlink :class:`~vlink.Chain` (the robot with its virtual link), a
:class:`~vlink.World` and the target's position, and work on any
``pink.Configuration`` of the chain's robot model (``chain.robot.model``, or an equal
copy): each call checks it and raises :class:`vlink.ModelMismatch` for another model.
The target is held fixed in the world for the step: the barriers constrain how the
robot's motion changes the line of sight to where the target is now.

Pink's barrier convention: ``h(q) >= 0`` is safe and the QP keeps
``dh/dq v >= -gain h(q)``, ``gain`` in [1/s] (vlink's velocity damper, with ``L_s``
the ``safety`` distance). This module imports Pink (``pip install pin-pink``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pink
from pink.barriers import Barrier
from pink.tasks import Task

from vlink.geometry.obstacles import World
from vlink.model.virtual_link import Chain

from .line_of_sight_rows import (
    LineOfSightHolder,
    MovingTargetHolder,
    TargetHolder,
    VirtualLinkKinematics,
    check_costs,
    check_number,
    check_pinocchio_model,
    field_of_view_rows,
    tracking_goal,
)

__all__ = ["FieldOfViewBarrier", "LineOfSightBarrier", "TargetTrackingTask"]


class _PinkAdapter(TargetHolder):
    """The robot's q of a Pink configuration, after checking its model."""

    def _init_adapter(self, chain: Any, target: Any, link: int | str) -> None:
        self._init_target(chain, target, link)
        self._checked_models: list[Any] = []

    def _robot_q(self, configuration: pink.Configuration) -> np.ndarray:
        check_pinocchio_model(self.chain, getattr(configuration, "model", configuration), self._checked_models)
        return np.asarray(configuration.q, dtype=float)


class LineOfSightBarrier(LineOfSightHolder, _PinkAdapter, Barrier):
    r"""Keep the segment camera -> target ``safety`` [m] away from every obstacle.

    One row per obstacle of ``world``: ``h_j(q) = L_j(q) - safety``, ``L_j`` the
    distance [m] from the segment between the camera (``chain``'s virtual link
    ``link``) and the target to obstacle ``j``; its Jacobian over the robot's ``q``
    (Pink's tangent space) holds the target fixed. With
    ``gain`` [1/s], Pink keeps ``dL_j/dt >= -gain (L_j - safety)`` (a moving obstacle's
    own velocity is accounted for, see :meth:`set_time`).

    A world without obstacles gives a barrier of dimension 0, which constrains nothing.
    Robot links that hide the target are not rows of this barrier (vlink's own
    ``Visibility`` task covers them); ``safety`` plays the part of the line of
    sight's radius (the target's size).

    Args:
        chain: The robot with its virtual link (:func:`vlink.attach_virtual_link`).
        world: A :class:`vlink.World` (or a list of obstacles, or ``None``).
        target: The target's position (x, y, z) [m] in the world; update it each step
            with :meth:`set_target`.
        safety: ``L_s`` [m] >= 0, the clearance kept.
        gain: [1/s] > 0, how fast the line of sight may approach an obstacle.
        link: The virtual link (index or name) when the chain has several.

    Raises:
        InvalidInput: a bad chain, world, target, safety or gain.
    """

    def __init__(self, chain: Chain, world: World | None, target: Any, safety: float = 0.1, gain: float = 1.0,
                 link: int | str = 0) -> None:
        self._init_adapter(chain, target, link)
        gain = check_number("gain", gain, low=0.0, low_open=True, unit="[1/s]")
        self._init_line_of_sight(world, safety)
        Barrier.__init__(self, dim=len(self.obstacle_names), gain=gain)

    def _evaluate(self, configuration: pink.Configuration) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.line_of_sight_rows(self._robot_q(configuration))

    def compute_barrier(self, configuration: pink.Configuration) -> np.ndarray:
        """``h(q) = L(q) - safety`` [m], one per obstacle."""
        return self._evaluate(configuration)[0] - self.safety

    def compute_jacobian(self, configuration: pink.Configuration) -> np.ndarray:
        """``dh/dq``, shape ``(len(world), model.nv)``, the target fixed."""
        return self._evaluate(configuration)[1].copy()

    def clearance(self, configuration: pink.Configuration) -> float:
        """The line of sight's distance [m] to the nearest obstacle (``math.inf`` without obstacles)."""
        return self.clearance_at(self._robot_q(configuration))

    def compute_qp_inequalities(self, configuration: pink.Configuration, dt: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
        """``G dq <= h``: ``-J dq / dt <= gain h(q) + obstacle rate`` (computed afresh for the current
        target: Pink's own cache keys on ``q`` alone)."""
        distances, jacobian, rates = self._evaluate(configuration)
        values = distances - self.safety
        h = np.array([self.gain[i] * self.gain_function(values[i]) for i in range(self.dim)]) + rates
        return -jacobian / dt, h

    def compute_qp_objective(self, configuration: pink.Configuration) -> tuple[np.ndarray, np.ndarray]:
        """No cost term (no safe displacement)."""
        nv = configuration.model.nv
        return np.zeros((nv, nv)), np.zeros(nv)

    def __repr__(self) -> str:
        return (f"LineOfSightBarrier(link={self.chain.links[self.link_index].name!r}, "
                f"obstacles={list(self.obstacle_names)}, safety={self.safety}, gain={float(self.gain[0]) if self.dim else None})")


class FieldOfViewBarrier(MovingTargetHolder, _PinkAdapter, Barrier):
    r"""Keep the target inside the camera's field of view (and depth range).

    Rows ``s_i - (lower_i + margin)`` and ``(upper_i - margin) - s_i`` for the virtual
    link's angles (pan, tilt; planar: theta) and, with ``include_range``, its range
    (no margin): the limits are the chain's (``attach_virtual_link(fov=...,
    depth_range=...)``). Order: every lower row, then every upper row, coordinates in
    the link's order. The Jacobian is ``ds/dq`` with the target fixed in the world.

    Args:
        chain: The robot with its virtual link.
        target: The target's position [m] in the world (:meth:`set_target` each step).
        margin: [rad] >= 0 kept inside the field of view on each side.
        include_range: Also keep the range within the depth range.
        gain: [1/s] > 0.
        link: The virtual link.
    """

    def __init__(self, chain: Chain, target: Any, margin: float = 0.0, include_range: bool = True,
                 gain: float = 1.0, link: int | str = 0) -> None:
        self._init_adapter(chain, target, link)
        self.margin = check_number("margin", margin, low=0.0, unit="[rad]")
        gain = check_number("gain", gain, low=0.0, low_open=True, unit="[1/s]")
        self._indices, self.lower, self.upper = field_of_view_rows(self.chain, self.link_index, self.margin,
                                                                  bool(include_range))
        self._kinematics = VirtualLinkKinematics(self.chain, self.link_index)
        Barrier.__init__(self, dim=2 * len(self._indices), gain=gain)

    def compute_barrier(self, configuration: pink.Configuration) -> np.ndarray:
        """``(s - lower, upper - s)`` ([rad], [m]) for the selected coordinates."""
        s = self._kinematics.evaluate(self._robot_q(configuration), self._target)[1][self._indices]
        return np.concatenate([s - self.lower, self.upper - s])

    def compute_jacobian(self, configuration: pink.Configuration) -> np.ndarray:
        """``dh/dq``, shape ``(dim, model.nv)``, the target fixed."""
        rows = self._kinematics.evaluate(self._robot_q(configuration), self._target)[2][self._indices]
        return np.vstack([rows, -rows])

    def compute_qp_inequalities(self, configuration: pink.Configuration, dt: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
        """``-J dq / dt <= gain h(q) + dh/dX X_dot`` for the current target and its velocity
        (computed afresh: Pink's own cache keys on ``q`` alone)."""
        values = self.compute_barrier(configuration)
        follow = self._follow(configuration)
        h = np.array([self.gain[i] * self.gain_function(values[i]) for i in range(self.dim)])
        h += np.concatenate([follow, -follow])
        return -self.compute_jacobian(configuration) / dt, h

    def _follow(self, configuration: pink.Configuration) -> np.ndarray:
        """``ds/dt`` of the selected coordinates from the target's own velocity (the robot still)."""
        ds_dx = self._kinematics.evaluate(self._robot_q(configuration), self._target)[3]
        return (ds_dx @ self._velocity[: ds_dx.shape[1]])[self._indices]

    def compute_qp_objective(self, configuration: pink.Configuration) -> tuple[np.ndarray, np.ndarray]:
        """No cost term (no safe displacement)."""
        nv = configuration.model.nv
        return np.zeros((nv, nv)), np.zeros(nv)

    def __repr__(self) -> str:
        return f"FieldOfViewBarrier(link={self.chain.links[self.link_index].name!r}, margin={self.margin}, dim={self.dim})"


class TargetTrackingTask(_PinkAdapter, Task):
    r"""Look at the target from ``range`` [m]: the virtual link's coordinates to a goal.

    The error is ``e(q) = s(q) - s*``, ``s = (pan, tilt, range)`` of the virtual link
    (planar: ``(theta, r)``, ``theta`` given as ``pan``) with the target fixed in the
    world, ``s* = (pan, tilt, range)``; the Jacobian is ``ds/dq``. So "keep the target
    centred at 1.6 m" is ``TargetTrackingTask(chain, target, range=1.6)``.

    Args:
        chain: The robot with its virtual link.
        target: The target's position [m] in the world (:meth:`set_target` each step).
        range: Goal range [m], inside the link's depth range.
        pan: Goal pan [rad] (planar: theta), inside the field of view.
        tilt: Goal tilt [rad] (0 for planar links).
        cost: Pink's task cost: one number, or one per coordinate (in the link's
            order: [rad]^-1 for the angles, [m]^-1 for the range).
        gain: Pink's task gain in [0, 1] (1: dead-beat).
        lm_damping: Pink's Levenberg-Marquardt damping.
        link: The virtual link.
    """

    def __init__(self, chain: Chain, target: Any, range: float, pan: float = 0.0, tilt: float = 0.0,
                 cost: Any = 1.0, gain: float = 1.0, lm_damping: float = 0.0, link: int | str = 0) -> None:
        self._init_adapter(chain, target, link)
        self.goal = tracking_goal(self.chain, self.link_index, range, pan, tilt)
        dim = self.goal.shape[0]
        costs = check_costs(cost, dim)
        gain = check_number("gain", gain, low=0.0, high=1.0)
        lm_damping = check_number("lm_damping", lm_damping, low=0.0)
        self._kinematics = VirtualLinkKinematics(self.chain, self.link_index)
        Task.__init__(self, cost=costs, gain=gain, lm_damping=lm_damping)

    def set_goal(self, range: float, pan: float = 0.0, tilt: float = 0.0) -> None:
        """A new goal ``(pan, tilt, range)`` ([rad], [rad], [m])."""
        self.goal = tracking_goal(self.chain, self.link_index, range, pan, tilt)

    def compute_error(self, configuration: pink.Configuration) -> np.ndarray:
        """``s(q) - s*`` ([rad], [rad], [m]), in the link's coordinate order."""
        return self._kinematics.evaluate(self._robot_q(configuration), self._target)[1] - self.goal

    def compute_jacobian(self, configuration: pink.Configuration) -> np.ndarray:
        """``ds/dq``, shape ``(link dim, model.nv)``."""
        return self._kinematics.evaluate(self._robot_q(configuration), self._target)[2].copy()

    def __repr__(self) -> str:
        return (f"TargetTrackingTask(link={self.chain.links[self.link_index].name!r}, goal={self.goal.tolist()}, "
                f"cost={self.cost.tolist()}, gain={self.gain})")
