r"""The robot as a MuJoCo physics plant that servos vlink's joint-velocity command.

vlink's controllers output a robot velocity ``q_dot`` each control period ``dt``. The
plant holds it over the period with one servo per joint (MuJoCo actuators):

- a position servo on a reference ``q_ref`` that integrates the command
  (``q_ref += q_dot h`` every physics substep ``h``; clipped to the joint's range) and a
  velocity servo on ``q_dot`` itself (feed-forward), so the joint force is
  ``kp (q_ref - q) + kv (q_dot - qdot)``. Gains per joint from a natural frequency
  ``omega`` [rad/s] and a damping ratio ``zeta``: ``kp = m omega^2``,
  ``kv = 2 zeta m omega``, with ``m`` the joint's diagonal entry of the joint-space
  inertia matrix (armature included) at the configuration of :meth:`MujocoPlant.reset`;
  units: kp [N m/rad] or [N/m], kv [N m s/rad] or [N s/m];
- ideal gravity compensation: every robot body has ``gravcomp = 1`` (MuJoCo adds the
  forces that cancel gravity), so the servos work only against inertia and contacts;
- armature (reflected rotor inertia) per joint as the scene set it;
- physics with MuJoCo's implicit-fast integrator, ``n = round(dt / timestep)`` substeps
  of ``dt / n`` (the scene's timestep, adjusted so that they fill ``dt`` exactly).

During the period the target follows its trajectory and the obstacles their motion
(including appearing ones), substep by substep; at the end the scene shows time
``t + dt``. The measured configuration is MuJoCo's, in Pinocchio's convention.
"""

from __future__ import annotations

import math
import time
from typing import Any, Protocol

import numpy as np

from vlink.exceptions import InvalidInput
from vlink.validation import as_float, as_vector

from .scene import MujocoScene

DEFAULT_OMEGA = 30.0  # [rad/s] servo natural frequency
DEFAULT_ZETA = 1.0  # servo damping ratio (critically damped)


class Trajectory(Protocol):
    """A target motion: position [m] and velocity [m/s] at time t [s]."""

    def position(self, t: float) -> np.ndarray: ...

    def velocity(self, t: float) -> np.ndarray: ...


class MujocoPlant:
    """A MuJoCo robot that tracks vlink's velocity commands (the ``Plant`` protocol).

    Args:
        scene: The scene to step (shared with a :class:`vlink.mujoco.RenderedCamera`).
        target: The target's trajectory (``position(t)`` [m], ``velocity(t)`` [m/s]); ``None``
            leaves the target where the scene has it.
        omega: Servo natural frequency [rad/s], > 0. Keep ``omega * timestep`` well
            below 1 (the default 30 rad/s with 2 ms steps: 0.06).
        zeta: Servo damping ratio, > 0.

    Raises:
        InvalidInput: a bad argument (named).
    """

    def __init__(self, scene: MujocoScene, target: Trajectory | None = None, *,
                 omega: float = DEFAULT_OMEGA, zeta: float = DEFAULT_ZETA) -> None:
        if not isinstance(scene, MujocoScene):
            raise InvalidInput("scene", type(scene).__name__, "a vlink.mujoco.MujocoScene")
        if target is not None and not (callable(getattr(target, "position", None))
                                       and callable(getattr(target, "velocity", None))):
            raise InvalidInput("target", type(target).__name__, "a trajectory with position(t) and velocity(t), or None")
        self.scene = scene
        self.target = target
        self.omega = as_float("omega", omega, positive=True, unit="rad/s")
        self.zeta = as_float("zeta", zeta, positive=True, unit="1")
        model, joints = scene.model, scene.joint_map
        self.nv = joints.nv
        limited = model.jnt_limited[[pair.mujoco_id for pair in joints.pairs]].astype(bool)
        ranges = model.jnt_range[[pair.mujoco_id for pair in joints.pairs]]
        self._lower = np.where(limited, ranges[:, 0], -np.inf)
        self._upper = np.where(limited, ranges[:, 1], np.inf)
        self.kp = np.zeros(self.nv)
        self.kv = np.zeros(self.nv)
        self.q_ref = np.zeros(self.nv)
        self.reset(scene.robot_q())

    def reset(self, q_robot: np.ndarray) -> None:
        """Put the robot at ``q_robot`` (Pinocchio convention) at rest, the reference on it,
        the world at t = 0, and set the servo gains from the inertia there."""
        import mujoco

        scene = self.scene
        scene.set_robot(q_robot)
        self.q_ref = np.clip(scene.joint_map.qpos_of(scene.chain.check_q_robot(q_robot)), self._lower, self._upper)
        model, data = scene.model, scene.data
        inertia = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, inertia)
        diagonal = inertia[scene.joint_map.dof_addresses, scene.joint_map.dof_addresses]
        self.kp = diagonal * self.omega**2
        self.kv = 2.0 * self.zeta * diagonal * self.omega
        position, velocity = scene.position_actuators, scene.velocity_actuators
        model.actuator_gainprm[position, 0] = self.kp
        model.actuator_biasprm[position, 1] = -self.kp
        model.actuator_gainprm[velocity, 0] = self.kv
        model.actuator_biasprm[velocity, 2] = -self.kv
        data.ctrl[position] = self.q_ref
        data.ctrl[velocity] = 0.0
        if self.target is not None:
            scene.place(0.0, self.target.position(0.0))
        else:
            scene.place(0.0, scene.target_position)
        scene.forward()

    def configuration(self) -> np.ndarray:
        """The measured robot configuration now (Pinocchio convention, size ``robot.nq``)."""
        return self.scene.robot_q()

    def apply(self, q_dot: Any, t: float, dt: float) -> dict[str, float]:
        """Hold the robot velocity command ``q_dot`` (size ``robot.nv``) from ``t`` to ``t + dt`` [s].

        Returns:
            ``servo_error``: the largest ``|q_ref - q|`` over the period's substeps
            [rad or m]; ``physics_time``: CPU seconds spent in MuJoCo; ``contacts``: the
            number of contacts at the end (robot against obstacles).
        """
        import mujoco

        q_dot = as_vector("q_dot", q_dot, self.nv)
        if isinstance(t, bool) or not isinstance(t, (int, float, np.floating, np.integer)) or not math.isfinite(t):
            raise InvalidInput("t", t, "a finite time [s]")
        dt = as_float("dt", dt, positive=True, unit="s")
        scene, model, data = self.scene, self.scene.model, self.scene.data
        steps = max(1, round(dt / scene.timestep))
        h = dt / steps
        model.opt.timestep = h
        position, velocity = scene.position_actuators, scene.velocity_actuators
        qpos = scene.joint_map.qpos_addresses
        data.ctrl[velocity] = q_dot
        error = 0.0
        start = time.process_time()
        for step in range(steps):
            now = t + step * h
            scene.place(now, self.target.position(now) if self.target is not None else scene.target_position)
            self.q_ref = np.clip(self.q_ref + q_dot * h, self._lower, self._upper)
            data.ctrl[position] = self.q_ref
            mujoco.mj_step(model, data)
            error = max(error, float(np.max(np.abs(self.q_ref - data.qpos[qpos]), initial=0.0)))
        end = t + dt
        scene.place(end, self.target.position(end) if self.target is not None else scene.target_position)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)
        return {"servo_error": error, "physics_time": time.process_time() - start, "contacts": float(data.ncon)}

    def __repr__(self) -> str:
        return f"MujocoPlant({self.scene!r}, omega={self.omega} rad/s, zeta={self.zeta})"
