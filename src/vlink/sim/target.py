r"""The true target's motion along a configured trajectory (static, linear, circle, waypoints, with an optional jump)."""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

# -- target trajectories ------------------------------------------------------------------


class TargetTrajectory(Protocol):
    """What the loop needs of a target: ``position(t)`` [m] and ``velocity(t)`` [m/s], world frame."""

    def position(self, t: float) -> np.ndarray: ...

    def velocity(self, t: float) -> np.ndarray: ...


class TargetMotion:
    """The true target's motion: ``position(t)`` [m] and ``velocity(t)`` [m/s].

    Both return new arrays of 2 (planar) or 3 (spatial) components. A jump
    (``jump_time``, ``jump_offset``) shifts the position from ``jump_time`` on; the
    velocity is the derivative elsewhere (the jump is not in it).
    """

    def __init__(self, config: Any) -> None:
        self.config = config
        self.kind = config.trajectory
        self._jump_time = config.jump_time
        self._jump_offset = np.array(config.jump_offset, dtype=float)
        if self.kind in ("static", "linear"):
            self._start = np.array(config.start, dtype=float)
            self._velocity = np.array(config.velocity if self.kind == "linear" else np.zeros_like(self._start),
                                      dtype=float)
        elif self.kind == "circle":
            self._center = np.array(config.center, dtype=float)
            if self._center.shape[0] == 2:
                self._u, self._v = np.array([1.0, 0.0]), np.array([0.0, 1.0])
            else:
                axis = np.array(config.axis, dtype=float)
                axis /= np.linalg.norm(axis)
                reference = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
                u = reference - axis * (reference @ axis)
                self._u = u / np.linalg.norm(u)
                self._v = np.cross(axis, self._u)
        else:
            self._points = np.array(config.points, dtype=float)
            if config.times is not None:
                self._times = np.array(config.times, dtype=float)
            else:
                lengths = np.linalg.norm(np.diff(self._points, axis=0), axis=1)
                self._times = np.concatenate([[0.0], np.cumsum(lengths) / config.speed])

    @property
    def jump_time(self) -> float | None:
        """Time [s] of the target's jump (``None``: no jump)."""
        return self._jump_time

    def _base_position(self, t: float) -> np.ndarray:
        if self.kind in ("static", "linear"):
            return self._start + self._velocity * t
        if self.kind == "circle":
            angle = self.config.phase + self.config.angular_velocity * t
            return self._center + self.config.radius * (np.cos(angle) * self._u + np.sin(angle) * self._v)
        return np.array([np.interp(t, self._times, self._points[:, i]) for i in range(self._points.shape[1])])

    def position(self, t: float) -> np.ndarray:
        """Target position at time ``t`` [s], world frame [m]."""
        position = self._base_position(float(t))
        if self._jump_time is not None and t >= self._jump_time:
            position = position + self._jump_offset
        return position

    def velocity(self, t: float) -> np.ndarray:
        """Target velocity at time ``t`` [s], world frame [m/s]."""
        t = float(t)
        if self.kind in ("static", "linear"):
            return self._velocity.copy()
        if self.kind == "circle":
            w = self.config.angular_velocity
            angle = self.config.phase + w * t
            return self.config.radius * w * (-np.sin(angle) * self._u + np.cos(angle) * self._v)
        times = self._times
        if t < times[0] or t >= times[-1]:
            return np.zeros(self._points.shape[1])
        k = int(np.searchsorted(times, t, side="right")) - 1
        return (self._points[k + 1] - self._points[k]) / (times[k + 1] - times[k])


def target_trajectory(target: Any) -> TargetMotion:
    """The motion of ``scenario.target`` (a :class:`vlink.scenario.TargetConfig`)."""
    return TargetMotion(target)


