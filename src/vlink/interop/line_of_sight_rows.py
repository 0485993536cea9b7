"""The rows of vlink's virtual link over a robot's own q, shared by the Pink and mink adapters.

Each quantity is a function of the robot's configuration ``q`` with the target **held
fixed in the world** for the step:

- the virtual link's coordinates ``s(q)`` (pan, tilt, range; planar: theta, r), the
  inverse of eq. (2) (``Chain.configuration``), and their Jacobian
  ``ds/dq = -J_ts^-1 J_tq``, from the closure ``J_t Phi_dot = X_t_dot = 0`` (eq. 3)
  split into the robot's columns ``J_tq`` and the pseudo-joints' ``J_ts``;
- per world obstacle, the distance ``L_j(q)`` of the segment camera -> target
  (:class:`vlink.geometry.distance_query.DistanceQuery`), with its gradient through the
  same closure: vlink's distance-rate row over the extended ``Phi = (q, s)``,
  ``dL/dPhi = v^T J_H``, gives ``dL/dq = dL/dq|_s + dL/ds ds/dq``. It equals
  ``(1 - f) v^T J_c`` (``f`` where the nearest point lies on the segment, ``J_c`` the
  camera's linear Jacobian): the segment moves with the camera only; at the target's
  end (``f = 1``) the robot cannot move it.

Also the input checks and the target holder the adapters share.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin

from vlink.exceptions import InvalidInput, ModelMismatch
from vlink.geometry.distance_query import DistanceQuery
from vlink.geometry.obstacles import World
from vlink.model.virtual_link import Chain
from vlink.validation import as_float

def check_chain(chain: Any) -> Chain:
    if not isinstance(chain, Chain):
        raise InvalidInput("chain", type(chain).__name__, "a vlink Chain (vlink.attach_virtual_link)")
    return chain


def check_world(world: Any) -> World:
    if world is None:
        return World([])
    if isinstance(world, World):
        return world
    if isinstance(world, (list, tuple)):
        return World(list(world))
    raise InvalidInput("world", type(world).__name__, "a vlink World, a list of obstacles, or None (no obstacles)")


def check_number(name: str, value: Any, *, low: float = -math.inf, high: float = math.inf,
                 low_open: bool = False, unit: str = "") -> float:
    """``value`` as a finite float (:func:`vlink.validation.as_float`) in ``[low, high]``
    (``(low, high]`` with ``low_open``)."""
    allowed = f"a finite number in {'(' if low_open else '['}{low:g}, {high:g}]{' ' + unit if unit else ''}"
    if isinstance(value, str):
        raise InvalidInput(name, value, allowed)
    try:
        number = as_float(name, value)
    except InvalidInput:
        raise InvalidInput(name, value, allowed) from None
    if number < low or number > high or (low_open and number == low):
        raise InvalidInput(name, value, allowed)
    return number


def check_target(chain: Chain, link_index: int, value: Any, name: str = "target", unit: str = "[m]") -> np.ndarray:
    """A finite vector of the world: (x, y, z), or (x, y) for a planar link (a position [m] or a velocity [m/s])."""
    link = chain.links[link_index]
    sizes = (2, 3) if link.kind == "planar" else (3,)
    what = "position" if unit == "[m]" else "velocity"
    allowed = (f"a finite {what} (x, y) or (x, y, z) {unit} in the world" if link.kind == "planar"
               else f"a finite {what} (x, y, z) {unit} in the world")
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInput(name, value, allowed) from None
    if array.ndim != 1 or array.shape[0] not in sizes or not np.all(np.isfinite(array)):
        raise InvalidInput(name, value, allowed)
    array.setflags(write=False)
    return array


def link_index(chain: Chain, link: int | str) -> int:
    return chain.links.index(chain.link(link))


def check_pinocchio_model(chain: Chain, model: Any, checked: list[pin.Model]) -> None:
    """``model`` must be the chain's robot model, or an equal copy of it (same joints,
    names, placements): a :class:`vlink.ModelMismatch` otherwise. ``checked`` keeps the
    models already accepted (compared by identity, so the check runs once per model)."""
    reference = chain.robot.model
    if model is reference or any(model is seen for seen in checked):
        return
    if not isinstance(model, pin.Model):
        raise ModelMismatch(
            f"configuration.model is a {type(model).__name__}; expected the pinocchio.Model of robot "
            f"{chain.robot.name!r} (chain.robot.model)"
        )
    if model.nq == chain.model.nq and model.nv == chain.model.nv and list(model.names) == list(chain.model.names):
        raise ModelMismatch(
            f"configuration.model is the chain's extended model (nq = {model.nq}, with the pseudo-joints); "
            f"expected the robot's own model chain.robot.model (nq = {reference.nq}, nv = {reference.nv})"
        )
    problems = []
    if model.nq != reference.nq or model.nv != reference.nv:
        problems.append(f"nq, nv = {model.nq}, {model.nv}, expected {reference.nq}, {reference.nv}")
    if list(model.names) != list(reference.names):
        problems.append(f"joints {list(model.names)[1:]}, expected {list(reference.names)[1:]}")
    elif any(
        a.shortname() != b.shortname() or not pa.isApprox(pb, 1e-9)
        for a, b, pa, pb in zip(model.joints, reference.joints, model.jointPlacements, reference.jointPlacements)
    ):
        problems.append("same joint names but different joint types or placements")
    if problems:
        raise ModelMismatch(
            f"configuration.model ({model.name!r}) is not the model of robot {chain.robot.name!r} that the chain "
            f"was built on: {'; '.join(problems)}"
        )
    checked.append(model)


class VirtualLinkKinematics:
    """``s(q)`` and ``ds/dq`` of one virtual link, the target fixed in the world.

    Results are cached on the exact ``(q, target)`` (a QP building step asks for the
    value and the Jacobian separately).
    """

    def __init__(self, chain: Chain, link: int | str = 0) -> None:
        self.chain = check_chain(chain)
        self.link_index = link_index(self.chain, link)
        self.link = self.chain.links[self.link_index]
        self._key: tuple[bytes, bytes] | None = None
        self._value: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None

    def evaluate(self, q_robot: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(q_extended, s, ds/dq, ds/dX)``: ``ds/dq`` of shape ``(link.dim, robot nv)``,
        ``ds/dX`` (how the coordinates follow the target's own motion) ``(link.dim, target dim)``."""
        key = (np.asarray(q_robot, dtype=float).tobytes(), target.tobytes())
        if key == self._key and self._value is not None:
            return self._value
        chain = self.chain
        q = chain.configuration(q_robot, target)  # one target for every link of the chain
        s = q[self.link.q_indices].copy()
        J_t = chain.target_jacobian(q, self.link_index)
        J_tq = J_t[:, chain.robot_indices]
        J_ts = J_t[:, self.link.v_indices]
        # J_ts is invertible away from the range-0 and tilt = +-90 deg singularities
        # (|det| = r^2 cos(tilt) spatial, r planar); the pseudo-inverse keeps the result
        # finite at them.
        if abs(np.linalg.det(J_ts)) > 1e-9:
            J_ts_inverse = np.linalg.inv(J_ts)
        else:
            J_ts_inverse = np.linalg.pinv(J_ts, rcond=1e-12)
        ds_dq = -J_ts_inverse @ J_tq
        value = (q, s, ds_dq, J_ts_inverse)
        self._key, self._value = key, value
        return value


class LineOfSightKinematics:
    """Per world obstacle: the distance of the segment camera -> target and its gradient over the robot's q."""

    def __init__(self, chain: Chain, world: Any, link: int | str = 0) -> None:
        self.chain = check_chain(chain)
        self.world = check_world(world)
        self.link_index = link_index(self.chain, link)
        self.link = self.chain.links[self.link_index]
        self.names: tuple[str, ...] = tuple(self.world.names)
        self._rows = {name: i for i, name in enumerate(self.names)}
        self.query: DistanceQuery | None = None
        if self.names:
            # Every line-of-sight pair with the world's obstacles (influence = inf), none
            # with the robot's own links (all of them excluded as occluders).
            bodies = DistanceQuery(self.chain, None, robot_pairs=False).body_names
            self.query = DistanceQuery(self.chain, self.world, influence=math.inf, robot_pairs=False, exclude=bodies)
        self._robot_nv = self.chain.robot.model.nv
        self._robot_v = np.asarray(self.chain.robot_indices)
        self._virtual = VirtualLinkKinematics(self.chain, self.link_index)
        self._key: tuple[bytes, bytes, float, bytes] | None = None
        self._value: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    @property
    def count(self) -> int:
        return len(self.names)

    def evaluate(self, q_robot: np.ndarray, target: np.ndarray, t: float = 0.0,
                 target_velocity: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(L, dL/dq, L_rate)``: distances [m] (one per obstacle, shape (m,)), their
        gradients (m, robot nv), and the rates [m/s] that the obstacles' and the
        target's own velocities add (``dL/dt = dL/dq v + L_rate``)."""
        nv = self._robot_nv
        if self.query is None:
            return np.zeros(0), np.zeros((0, nv)), np.zeros(0)
        velocity = np.zeros(3) if target_velocity is None else np.asarray(target_velocity, dtype=float)
        key = (np.asarray(q_robot, dtype=float).tobytes(), target.tobytes(), float(t), velocity.tobytes())
        if key == self._key and self._value is not None:
            return self._value
        q, _, ds_dq, ds_dx = self._virtual.evaluate(q_robot, target)
        proximities = self.query.update(q, t)
        distances = np.full(self.count, math.inf)
        gradients = np.zeros((self.count, nv))
        rates = np.zeros(self.count)
        # With the robot still, the target's own motion moves the pseudo-joints by ds/dX X_dot.
        follow = ds_dx @ velocity[: ds_dx.shape[1]]
        for p in proximities:
            if p.kind != "line_of_sight" or p.obstacle_on_robot or p.link != self.link_index:
                continue
            row = self._rows[p.obstacle]
            rate_row = p.distance_rate_row  # dL/dPhi over the extended chain
            virtual = rate_row[self.link.v_indices]
            distances[row] = p.distance
            gradients[row] = rate_row[self._robot_v] + virtual @ ds_dq
            rates[row] = p.obstacle_rate + float(virtual @ follow)
        if not np.all(np.isfinite(distances)):  # every pair is reported with influence = inf
            missing = [name for name, d in zip(self.names, distances) if not math.isfinite(d)]
            raise InvalidInput("world", missing, "obstacles whose distance to the line of sight is finite")
        value = (distances, gradients, rates)
        self._key, self._value = key, value
        return value


class TargetHolder:
    """The target position [m] an adapter holds fixed for a step, and the obstacles' time [s]."""

    chain: Chain
    link_index: int

    def _init_target(self, chain: Any, target: Any, link: int | str) -> None:
        self.chain = check_chain(chain)
        self.link_index = link_index(self.chain, link)
        self._target = check_target(self.chain, self.link_index, target)
        self._velocity = np.zeros(self._target.shape[0])
        self._time = 0.0

    @property
    def target(self) -> np.ndarray:
        """The target's position in the world [m] (read-only; change it with :meth:`set_target`)."""
        return self._target

    @property
    def target_velocity(self) -> np.ndarray:
        """The target's velocity [m/s] given to :meth:`set_target` (zeros by default)."""
        return self._velocity

    def set_target(self, position: Any) -> None:
        """Move the target to ``position`` [m] in the world (every control step). A task
        has no velocity feed-forward (the libraries' task interface has no step duration).

        Raises:
            InvalidInput: not a finite (x, y, z) (planar links: also (x, y)).
        """
        target = check_target(self.chain, self.link_index, position)
        self._target, self._velocity = target, np.zeros(target.shape[0])

    @property
    def time(self) -> float:
        """Time [s] at which moving obstacles are placed (``position + velocity * t``)."""
        return self._time

    def set_time(self, t: float) -> None:
        """Place moving obstacles at time ``t`` [s] (static worlds never need it)."""
        self._time = check_number("t", t, unit="[s]")


class MovingTargetHolder(TargetHolder):
    """A :class:`TargetHolder` whose target's velocity is fed forward (the barriers)."""

    def set_target(self, position: Any, velocity: Any = None) -> None:
        """Move the target to ``position`` [m] in the world (call it every control step).

        ``velocity`` [m/s], when known (vlink's ``velocity_known``), is fed forward: the
        barriers then also account for how the target's own motion changes the line of
        sight and the bearing over the step (``None``: a target at rest).

        Raises:
            InvalidInput: not a finite (x, y, z) (planar links: also (x, y)), or a velocity
                of another size.
        """
        target = check_target(self.chain, self.link_index, position)
        if velocity is None:
            speed = np.zeros(target.shape[0])
        else:
            speed = check_target(self.chain, self.link_index, velocity, "velocity", "[m/s]")
            if speed.shape != target.shape:
                raise InvalidInput("velocity", velocity, f"a finite velocity of {target.shape[0]} components [m/s], "
                                   "like the position")
        self._target, self._velocity = target, speed


class LineOfSightHolder(MovingTargetHolder):
    """A :class:`MovingTargetHolder` with a world and a safety distance: a line-of-sight barrier's
    rows at a robot ``q`` (the adapters turn a configuration into ``q`` and map the columns)."""

    safety: float
    world: World
    _line_of_sight: LineOfSightKinematics

    def _init_line_of_sight(self, world: Any, safety: Any) -> None:
        self.safety = check_number("safety", safety, low=0.0, unit="[m]")
        self._line_of_sight = LineOfSightKinematics(self.chain, world, self.link_index)
        self.world = self._line_of_sight.world

    @property
    def obstacle_names(self) -> tuple[str, ...]:
        """The obstacle of each row, in order."""
        return self._line_of_sight.names

    def line_of_sight_rows(self, q_robot: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(L, dL/dq, L_rate)`` at ``q_robot`` for the held target, time and velocity
        (:meth:`LineOfSightKinematics.evaluate`)."""
        return self._line_of_sight.evaluate(q_robot, self._target, self._time, self._velocity)

    def clearance_at(self, q_robot: np.ndarray) -> float:
        """The line of sight's distance [m] to the nearest obstacle (``math.inf`` without obstacles)."""
        distances = self.line_of_sight_rows(q_robot)[0]
        return float(distances.min()) if distances.size else math.inf


def check_costs(cost: Any, dim: int) -> np.ndarray:
    """A task's cost: one number >= 0, or ``dim`` of them (one per coordinate)."""
    costs = (np.broadcast_to(np.asarray(cost, dtype=float), (dim,)).copy()
             if np.ndim(cost) <= 1 and np.size(cost) in (1, dim) else None)
    if costs is None or not np.all(np.isfinite(costs)) or np.any(costs < 0.0):
        raise InvalidInput("cost", cost, f"a number >= 0 or {dim} of them (one per coordinate)")
    return costs


def tracking_goal(chain: Chain, index: int, range_: Any, pan: Any, tilt: Any) -> np.ndarray:
    """The goal of the link's coordinates, in their order (pan, tilt, range) or (theta, r)."""
    link = chain.links[index]
    lower, upper = np.asarray(link.lower, dtype=float), np.asarray(link.upper, dtype=float)
    r = link.range_index
    range_ = check_number("range", range_, low=lower[r], high=upper[r], unit="[m] (the link's depth range)")
    angles = [i for i in range(link.dim) if i != r]
    pan = check_number("pan", pan, low=lower[angles[0]], high=upper[angles[0]],
                       unit="[rad] (the link's field of view)")
    if link.kind == "planar":
        if check_number("tilt", tilt) != 0.0:
            raise InvalidInput("tilt", tilt, "0.0 for a planar virtual link (its bearing is theta, given as pan)")
        goal = np.zeros(2)
        goal[angles[0]], goal[r] = pan, range_
        return goal
    tilt = check_number("tilt", tilt, low=lower[angles[1]], high=upper[angles[1]],
                        unit="[rad] (the link's field of view)")
    goal = np.zeros(3)
    goal[angles[0]], goal[angles[1]], goal[r] = pan, tilt, range_
    return goal


def field_of_view_rows(chain: Chain, index: int, margin: float, include_range: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(coordinate indices, lower, upper) of a field-of-view barrier: the angles, and the range if asked."""
    link = chain.links[index]
    selected = [i for i in range(link.dim) if include_range or i != link.range_index]
    lower = np.asarray(link.lower, dtype=float)[selected]
    upper = np.asarray(link.upper, dtype=float)[selected]
    margins = np.array([0.0 if i == link.range_index else margin for i in selected])
    if np.any(upper - lower <= 2.0 * margins):
        raise InvalidInput("margin", margin, f"an angle [rad] below half the field of view ({link.fov} deg)")
    return np.array(selected), lower + margins, upper - margins
