r"""Searching for a lost target: turn the camera's view along a widening pattern.

When the target has not been measured for longer than the simulation's
``hold_time``, tracking has nothing left to track: the estimate is old, and the
target may be anywhere near it. :class:`Search` then turns the camera's optical axis
toward a *search direction* :math:`d(\tau)` that starts at the bearing of the
estimate's predicted position and widens about it (a spiral in space, a sweep of
growing amplitude in the plane), so the camera looks at the likeliest place first and
at ever wider places after. It is a task like the others (one equality), so it takes
its place in the stack below the safety tasks and never overrides them; it gives no
row unless :meth:`Search.aim` has switched it on (the simulation does, only while it
searches; :meth:`Search.stop` switches it off).

The rows. With :math:`R` the camera frame's rotation and :math:`d_c = R^T d` the
search direction in the camera frame, the error :math:`e` is the direction's angles
in the virtual link's convention (spatial: pan :math:`= \operatorname{atan2}(x, z)`,
tilt :math:`= \operatorname{atan2}(-y, \sqrt{x^2 + z^2})`, the coordinates the
virtual link would have if the target were along :math:`d`; planar:
:math:`\theta = \operatorname{atan2}(y, x)`), and :math:`e \to 0` puts the optical
axis on :math:`d`. Since :math:`\dot d_c = [d_c]_\times \omega` (:math:`\omega` the
camera's angular velocity in its own frame, :math:`J_\omega \dot\Phi`),

.. math:: J = \frac{\partial e}{\partial d_c} [d_c]_\times J_\omega, \qquad
          \dot x = -k e - \frac{\partial e}{\partial d_c} R^T \dot d

(first-order convergence at the gain :math:`k`, and the pattern's own motion
:math:`\dot d` fed forward). Only the robot's joints move the camera frame, so the
virtual columns of :math:`J` are zero. The ``paper`` law takes joint-space motions
only (eqs. 12, 20): :meth:`Search.joint_space_motion` gives the damped least-squares
motion :math:`J^T (J J^T + \lambda^2 I)^{-1} \dot x`, which the stack adds to
:math:`\xi` of eq. (12) (not to :math:`\xi_2` of eq. 20, whose term is zero by the
erratum of docs/design.md section 2, so a search there would do nothing).

The pattern (:meth:`Search.pattern`): an Archimedean spiral about the predicted
bearing :math:`d_0`, run at the constant angular speed :math:`v` (``speed``) so the
robot can follow it at any width. Its turns lie :math:`p` apart, :math:`p` the
narrower field of view, so every direction inside the spiral comes within
:math:`p/2` of the camera's axis, in view (a cone of half-angle :math:`p/2` about
the axis lies inside the field of view). The cone half-angle :math:`a` and the
turn angle :math:`\varphi` after :math:`\tau` seconds of search:

.. math:: a = \sqrt{a_0^2 + p v \tau / \pi}, \qquad \varphi = 2\pi (a - a_0) / p,

(:math:`a \dot\varphi = v`), starting on the small ring :math:`a_0 = p/8` about
:math:`d_0`; so the search widens at :math:`\dot a = p v / (2 \pi a)`, fast at first
and slower as the rings grow. At ``max_angle`` it starts again from :math:`a_0`.
Spatial: :math:`d = \cos a\, d_0 + \sin a (\cos\varphi\, u + \sin\varphi\, w)` with
:math:`u` horizontal and :math:`w = d_0 \times u`; planar: a sweep of growing
amplitude in the plane, :math:`d = \cos\alpha\, d_0 + \sin\alpha\, u` with
:math:`\alpha = a \sin\varphi`.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from vlink.exceptions import InvalidInput
from vlink.model.state import State
from vlink.model.virtual_link import Chain
from vlink.tasks.task import Equality, Task, empty_equality
from vlink.validation import as_float

# Below this |horizontal component| of d_c (times |d_c|) pan is undefined (the pole).
POLE = 1e-6
# Damping of the paper law's joint-space motion (J^T (J J^T + lambda^2 I)^-1 xdot):
# small next to the rows' scale (radians per radian).
MOTION_DAMPING = 1e-2


def _unit(vector: np.ndarray) -> np.ndarray:
    return vector / np.linalg.norm(vector)


class Search(Task):
    r"""Turn a link's camera toward a widening search direction while the target is lost.

    Args:
        chain: The chain.
        gain: :math:`k` in [1/s]: how fast the optical axis is turned onto the search
            direction (default 2.0).
        speed: :math:`v` in [rad/s]: the angular speed of the search direction along
            its spiral (default 1.0); the searched cone widens at
            :math:`p v / (2 \pi a)`.
        max_angle: The widest half-angle [rad] of the search about the predicted
            bearing, in (0, pi] (default pi/2: the half space in front of it); the
            pattern starts again from the predicted bearing when it gets there.
        link: Index or name of the virtual link whose camera searches (default 0).
        name: Label (default ``"search"``).

    Attributes:
        active: Whether the task gives rows (set by :meth:`aim`, cleared by :meth:`stop`).
        direction: The current search direction (unit, world frame), ``None`` when off.
        pitch: The spacing of the pattern's turns [rad]: the narrower field of view.
    """

    def __init__(
        self,
        chain: Chain,
        gain: float = 2.0,
        speed: float = 1.0,
        max_angle: float = math.pi / 2.0,
        link: int | str = 0,
        name: str = "search",
    ) -> None:
        super().__init__(chain, name)
        self.link = chain.link(link)
        self.link_index = chain.links.index(self.link)
        self.gain = as_float("gain", gain, positive=True)
        self.speed = as_float("speed", speed, positive=True)
        self.max_angle = as_float("max_angle", max_angle, positive=True)
        if self.max_angle > math.pi:
            raise InvalidInput("max_angle", self.max_angle, "an angle in (0, pi] [rad]")
        fov = self.link.fov if self.link.kind == "spatial" else self.link.fov[:1]
        self.pitch = math.radians(min(fov))
        self.active = False
        self.direction: np.ndarray | None = None
        self.direction_rate: np.ndarray | None = None

    # -- switching on and off ------------------------------------------------------------
    def aim(self, center: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """Switch the task on, searching about the bearing ``center`` after ``tau`` [s] of search.

        Args:
            center: Direction from the camera to the predicted target (world frame; any
                length but zero; planar: its z component is dropped).
            tau: Time since the search began [s].

        Returns:
            The search direction (unit, world, 3 components) and its rate [1/s].
        """
        direction, rate = self.pattern(center, tau)
        self.active, self.direction, self.direction_rate = True, direction, rate
        return direction, rate

    def stop(self) -> None:
        """Switch the task off: it gives no row until the next :meth:`aim`."""
        self.active, self.direction, self.direction_rate = False, None, None

    # -- the pattern -------------------------------------------------------------------
    def pattern(self, center: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
        r"""The search direction :math:`d(\tau)` about ``center`` and :math:`\dot d` [1/s] (module docstring)."""
        d0 = np.zeros(3)
        values = np.asarray(center, dtype=float).ravel()[:3]
        d0[: values.shape[0]] = values
        if self.link.kind == "planar":
            d0[2] = 0.0
        norm = float(np.linalg.norm(d0))
        if not np.isfinite(norm) or norm < POLE:
            raise InvalidInput("center", values.tolist(), "a non-zero direction from the camera [m]")
        d0 /= norm
        p, v = self.pitch, self.speed
        a0 = min(p / 8.0, self.max_angle / 2.0)
        period = math.pi * (self.max_angle**2 - a0**2) / (p * v)  # then the spiral starts again
        tau = math.fmod(max(float(tau), 0.0), period)
        a = math.sqrt(a0 * a0 + p * v * tau / math.pi)
        a_dot = p * v / (2.0 * math.pi * a)
        phi = 2.0 * math.pi * (a - a0) / p
        phi_dot = v / a
        up = np.array([0.0, 0.0, 1.0])
        if self.link.kind == "planar":
            u = np.cross(up, d0)
            alpha = a * math.sin(phi)
            alpha_dot = a_dot * math.sin(phi) + a * phi_dot * math.cos(phi)
            direction = math.cos(alpha) * d0 + math.sin(alpha) * u
            rate = alpha_dot * (-math.sin(alpha) * d0 + math.cos(alpha) * u)
            return direction, rate
        side = np.cross(up, d0)
        u = _unit(side if np.linalg.norm(side) > 1e-3 else np.cross(np.array([0.0, 1.0, 0.0]), d0))
        w = np.cross(d0, u)
        ring = math.cos(phi) * u + math.sin(phi) * w
        ring_dot = phi_dot * (-math.sin(phi) * u + math.cos(phi) * w)
        direction = math.cos(a) * d0 + math.sin(a) * ring
        rate = a_dot * (-math.sin(a) * d0 + math.cos(a) * ring) + math.sin(a) * ring_dot
        return direction, rate

    # -- the rows ----------------------------------------------------------------------
    def compute_error(self, state: State, direction: np.ndarray | None = None) -> np.ndarray:
        """The search direction's angles in the camera frame [rad] (0: the optical axis is on it)."""
        d = self._direction(direction)
        d_c = state.frame_pose(self.link.camera_frame_id).rotation.T @ d
        return self._angles(d_c)

    def compute_jacobian(self, state: State, direction: np.ndarray | None = None) -> np.ndarray:
        r""":math:`\partial e / \partial \dot\Phi`: (2, nv) spatial, (1, nv) planar; zero on the virtual columns."""
        d = self._direction(direction)
        d_c = state.frame_pose(self.link.camera_frame_id).rotation.T @ d
        J_omega = state.frame_jacobian(self.link.camera_frame_id, pin.ReferenceFrame.LOCAL)[3:]
        return self._angle_gradient(d_c) @ _skew(d_c) @ J_omega

    def compute_equality(self, state: State) -> Equality:
        self.check_state(state)
        if not self.active or self.direction is None:
            return empty_equality(state.nv)
        d_c = state.frame_pose(self.link.camera_frame_id).rotation.T @ self.direction
        rotation = state.frame_pose(self.link.camera_frame_id).rotation
        gradient = self._angle_gradient(d_c)
        xdot = -self.gain * self._angles(d_c)
        if self.direction_rate is not None:
            xdot = xdot - gradient @ (rotation.T @ self.direction_rate)
        return Equality(self.compute_jacobian(state), xdot)

    def joint_space_motion(self, state: State) -> np.ndarray:
        r"""The rows as one joint-space motion (``paper``, eq. 12's :math:`\xi`): :math:`J^T (J J^T + \lambda^2 I)^{-1} \dot x`."""
        equality = self.compute_equality(state)
        if equality.inactive:
            return np.zeros(state.nv)
        J = equality.J
        scale = max(float(np.linalg.norm(J, 2)), 1.0)
        gram = J @ J.T + (MOTION_DAMPING * scale) ** 2 * np.eye(J.shape[0])
        return J.T @ np.linalg.solve(gram, equality.xdot)

    # -- helpers -----------------------------------------------------------------------
    def _direction(self, direction: np.ndarray | None) -> np.ndarray:
        if direction is None:
            direction = self.direction
        if direction is None:
            raise InvalidInput("direction", None, "a search direction (call aim() first, or pass one)")
        d = np.zeros(3)
        values = np.asarray(direction, dtype=float).ravel()[:3]
        d[: values.shape[0]] = values
        return d

    def _angles(self, d_c: np.ndarray) -> np.ndarray:
        x, y, z = d_c
        if self.link.kind == "planar":
            return np.array([math.atan2(y, x)])
        return np.array([math.atan2(x, z), math.atan2(-y, math.hypot(x, z))])

    def _angle_gradient(self, d_c: np.ndarray) -> np.ndarray:
        """:math:`\\partial e / \\partial d_c`, (1|2, 3)."""
        x, y, z = d_c
        if self.link.kind == "planar":
            planar = max(x * x + y * y, POLE**2)
            return np.array([[-y, x, 0.0]]) / planar
        h = max(math.hypot(x, z), POLE)
        norm2 = h * h + y * y
        return np.array([
            [z / (h * h), 0.0, -x / (h * h)],
            [y * x / (h * norm2), -h / norm2, y * z / (h * norm2)],
        ])


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
