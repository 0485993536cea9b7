"""vlink's virtual link as mink limits and a mink task, on a MuJoCo model of the robot.

Add the line of sight to an existing mink controller::

    from vlink.interop.mink import LineOfSightBarrier, FieldOfViewBarrier

    line_of_sight = LineOfSightBarrier(model, chain, world, target, safety=0.1)
    field_of_view = FieldOfViewBarrier(model, chain, target)
    ...
    line_of_sight.set_target(target); field_of_view.set_target(target)   # every step
    velocity = mink.solve_ik(configuration, tasks, dt, solver="daqp",
                             limits=[*limits, line_of_sight, field_of_view])

``model`` is the ``mujoco.MjModel`` that mink's ``Configuration`` holds (for example
from :func:`vlink.mujoco.build_mujoco_model`); the chain is vlink's (Pinocchio) model
of the same robot. The two are joined joint by joint, by name
(:class:`vlink.mujoco.joints.JointMap`, with ``other_joints=True``: joints of other
objects in the MuJoCo model get zero columns): a joint missing or of another kind is
a :class:`vlink.ModelMismatch` at construction, and a ``Configuration`` of another
MuJoCo model is one at each call. The geometry (distances, bearing) is vlink's: the
line of sight against the :class:`~vlink.World`'s obstacles (Coal), not MuJoCo's geoms.

The limits are mink inequalities ``G dq <= h`` on the step's displacement ``dq``
(``v = dq / dt``): ``-J dq <= dt (gain h(q) + rate)``, i.e.
``dh/dt >= -gain h``, with ``gain`` in [1/s] as in :mod:`vlink.interop.pink` and vlink's
velocity damper (mink's own ``CollisionAvoidanceLimit`` takes a per-step gain instead).
The task follows mink's convention (``gain`` in [0, 1] per step). This module imports
mink and MuJoCo (``pip install mink``).
"""

from __future__ import annotations

from typing import Any

import mink
import mujoco
import numpy as np
from mink.limits import Constraint, Limit

from vlink.geometry.obstacles import World
from vlink.model.virtual_link import Chain
from vlink.mujoco.joints import JointMap

from .line_of_sight_rows import (
    LineOfSightHolder,
    MovingTargetHolder,
    TargetHolder,
    VirtualLinkKinematics,
    check_costs,
    check_number,
    field_of_view_rows,
    tracking_goal,
)

__all__ = ["FieldOfViewBarrier", "LineOfSightBarrier", "TargetTrackingTask"]


class _MinkAdapter(TargetHolder):
    """The Pinocchio q of a mink configuration, through the joint map."""

    joint_map: JointMap

    def _init_adapter(self, model: Any, chain: Any, target: Any, link: int | str) -> None:
        self._init_target(chain, target, link)
        if isinstance(model, JointMap):
            if model.pin_model is not self.chain.robot.model:
                model = JointMap(self.chain.robot.model, model.mj_model, other_joints=True)
            self.joint_map = model
        else:
            self.joint_map = JointMap(self.chain.robot.model, model, other_joints=True)
        self.model = self.joint_map.mj_model

    def _robot_q(self, configuration: mink.Configuration) -> np.ndarray:
        self.joint_map.check_model(getattr(configuration, "model", configuration))
        return self.joint_map.q_of(np.asarray(configuration.q, dtype=float))


class LineOfSightBarrier(LineOfSightHolder, _MinkAdapter, Limit):
    r"""Keep the segment camera -> target ``safety`` [m] away from every obstacle (a mink limit).

    One row per obstacle of ``world``, ``h_j(q) = L_j(q) - safety`` (``L_j`` the
    distance [m] of the segment camera -> target to obstacle ``j``, the target fixed
    in the world), kept by ``dL_j/dt >= -gain (L_j - safety)``. A world without
    obstacles gives an inactive constraint. See :class:`vlink.interop.pink.LineOfSightBarrier`.

    Args:
        model: The ``mujoco.MjModel`` of mink's configuration (or a :class:`JointMap`).
        chain: vlink's chain of the same robot (:func:`vlink.attach_virtual_link`).
        world: A :class:`vlink.World` (or a list of obstacles, or ``None``).
        target: The target's position (x, y, z) [m] (:meth:`set_target` each step).
        safety: ``L_s`` [m] >= 0.
        gain: [1/s] > 0.
        link: The virtual link.

    Raises:
        ModelMismatch: the MuJoCo model lacks a joint of the chain's robot (by name) or
            has it of another kind.
        InvalidInput: a bad chain, world, target, safety or gain.
    """

    def __init__(self, model: mujoco.MjModel | JointMap, chain: Chain, world: World | None, target: Any,
                 safety: float = 0.1, gain: float = 1.0, link: int | str = 0) -> None:
        self._init_adapter(model, chain, target, link)
        self.gain = check_number("gain", gain, low=0.0, low_open=True, unit="[1/s]")
        self._init_line_of_sight(world, safety)

    @property
    def dim(self) -> int:
        """Number of rows (one per obstacle)."""
        return len(self.obstacle_names)

    def _evaluate(self, configuration: mink.Configuration) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.line_of_sight_rows(self._robot_q(configuration))

    def compute_barrier(self, configuration: mink.Configuration) -> np.ndarray:
        """``h(q) = L(q) - safety`` [m], one per obstacle."""
        return self._evaluate(configuration)[0] - self.safety

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        """``dh/dq`` over MuJoCo's dofs, shape ``(len(world), model.nv)``, the target fixed."""
        return self.joint_map.mujoco_columns(self._evaluate(configuration)[1])

    def clearance(self, configuration: mink.Configuration) -> float:
        """The line of sight's distance [m] to the nearest obstacle (``math.inf`` without obstacles)."""
        return self.clearance_at(self._robot_q(configuration))

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> Constraint:
        """``-J dq <= dt (gain h(q) + rate)``; inactive without obstacles."""
        if self.dim == 0:
            self._robot_q(configuration)  # still check the model
            return Constraint()
        dt = check_number("dt", dt, low=0.0, low_open=True, unit="[s]")
        distances, jacobian, rates = self._evaluate(configuration)
        h = dt * (self.gain * (distances - self.safety) + rates)
        return Constraint(G=-self.joint_map.mujoco_columns(jacobian), h=h)

    def __repr__(self) -> str:
        return (f"LineOfSightBarrier(link={self.chain.links[self.link_index].name!r}, "
                f"obstacles={list(self.obstacle_names)}, safety={self.safety}, gain={self.gain})")


class FieldOfViewBarrier(MovingTargetHolder, _MinkAdapter, Limit):
    r"""Keep the target inside the camera's field of view (and depth range) (a mink limit).

    Rows ``s_i - (lower_i + margin)`` and ``(upper_i - margin) - s_i`` for the virtual
    link's angles and, with ``include_range``, its range; every lower row, then every
    upper row. See :class:`vlink.interop.pink.FieldOfViewBarrier`.

    Args:
        model: The ``mujoco.MjModel`` of mink's configuration (or a :class:`JointMap`).
        chain: vlink's chain of the same robot.
        target: The target's position [m] (:meth:`set_target` each step).
        margin: [rad] >= 0 kept inside the field of view on each side.
        include_range: Also keep the range within the depth range.
        gain: [1/s] > 0.
        link: The virtual link.
    """

    def __init__(self, model: mujoco.MjModel | JointMap, chain: Chain, target: Any, margin: float = 0.0,
                 include_range: bool = True, gain: float = 1.0, link: int | str = 0) -> None:
        self._init_adapter(model, chain, target, link)
        self.margin = check_number("margin", margin, low=0.0, unit="[rad]")
        self.gain = check_number("gain", gain, low=0.0, low_open=True, unit="[1/s]")
        self._indices, self.lower, self.upper = field_of_view_rows(self.chain, self.link_index, self.margin,
                                                                  bool(include_range))
        self._kinematics = VirtualLinkKinematics(self.chain, self.link_index)

    @property
    def dim(self) -> int:
        """Number of rows (two per limited coordinate)."""
        return 2 * len(self._indices)

    def compute_barrier(self, configuration: mink.Configuration) -> np.ndarray:
        """``(s - lower, upper - s)`` ([rad], [m]) for the selected coordinates."""
        s = self._kinematics.evaluate(self._robot_q(configuration), self._target)[1][self._indices]
        return np.concatenate([s - self.lower, self.upper - s])

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        """``dh/dq`` over MuJoCo's dofs, shape ``(dim, model.nv)``, the target fixed."""
        rows = self._kinematics.evaluate(self._robot_q(configuration), self._target)[2][self._indices]
        return self.joint_map.mujoco_columns(np.vstack([rows, -rows]))

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> Constraint:
        """``-J dq <= dt (gain h(q) + dh/dX X_dot)``."""
        dt = check_number("dt", dt, low=0.0, low_open=True, unit="[s]")
        _, s, ds_dq, ds_dx = self._kinematics.evaluate(self._robot_q(configuration), self._target)
        s, rows = s[self._indices], ds_dq[self._indices]
        follow = (ds_dx @ self._velocity[: ds_dx.shape[1]])[self._indices]
        h = dt * np.concatenate([self.gain * (s - self.lower) + follow, self.gain * (self.upper - s) - follow])
        return Constraint(G=-self.joint_map.mujoco_columns(np.vstack([rows, -rows])), h=h)

    def __repr__(self) -> str:
        return f"FieldOfViewBarrier(link={self.chain.links[self.link_index].name!r}, margin={self.margin}, dim={self.dim})"


class TargetTrackingTask(_MinkAdapter, mink.Task):
    r"""Look at the target from ``range`` [m] (a mink task): ``e(q) = s(q) - (pan, tilt, range)``.

    See :class:`vlink.interop.pink.TargetTrackingTask`; the Jacobian is over MuJoCo's dofs.

    Args:
        model: The ``mujoco.MjModel`` of mink's configuration (or a :class:`JointMap`).
        chain: vlink's chain of the same robot.
        target: The target's position [m] (:meth:`set_target` each step).
        range: Goal range [m], inside the link's depth range.
        pan: Goal pan [rad] (planar: theta).
        tilt: Goal tilt [rad] (0 for planar links).
        cost: One number or one per coordinate (link order).
        gain: mink's task gain in [0, 1].
        lm_damping: mink's Levenberg-Marquardt damping.
        link: The virtual link.
    """

    def __init__(self, model: mujoco.MjModel | JointMap, chain: Chain, target: Any, range: float, pan: float = 0.0,
                 tilt: float = 0.0, cost: Any = 1.0, gain: float = 1.0, lm_damping: float = 0.0,
                 link: int | str = 0) -> None:
        self._init_adapter(model, chain, target, link)
        self.goal = tracking_goal(self.chain, self.link_index, range, pan, tilt)
        dim = self.goal.shape[0]
        costs = check_costs(cost, dim)
        gain = check_number("gain", gain, low=0.0, high=1.0)
        lm_damping = check_number("lm_damping", lm_damping, low=0.0)
        self._kinematics = VirtualLinkKinematics(self.chain, self.link_index)
        mink.Task.__init__(self, cost=costs, gain=gain, lm_damping=lm_damping)

    def set_goal(self, range: float, pan: float = 0.0, tilt: float = 0.0) -> None:
        """A new goal ``(pan, tilt, range)`` ([rad], [rad], [m])."""
        self.goal = tracking_goal(self.chain, self.link_index, range, pan, tilt)

    def compute_error(self, configuration: mink.Configuration) -> np.ndarray:
        """``s(q) - s*`` ([rad], [rad], [m]), in the link's coordinate order."""
        return self._kinematics.evaluate(self._robot_q(configuration), self._target)[1] - self.goal

    def compute_jacobian(self, configuration: mink.Configuration) -> np.ndarray:
        """``ds/dq`` over MuJoCo's dofs, shape ``(link dim, model.nv)``."""
        return self.joint_map.mujoco_columns(self._kinematics.evaluate(self._robot_q(configuration), self._target)[2])

    def __repr__(self) -> str:
        return (f"TargetTrackingTask(link={self.chain.links[self.link_index].name!r}, goal={self.goal.tolist()}, "
                f"cost={self.cost.tolist()}, gain={self.gain})")
