r"""The simulation loop: sense -> reset the virtual joints -> solve -> integrate.

Each step of :class:`Simulation`:

1. the true world: the robot's state, the target on its trajectory, the obstacles
   (possibly moving);
2. the simulated camera measures each virtual link's coordinates (noise, field of
   view, depth range, occlusion by obstacles and by the robot's own links);
3. the virtual coordinates are reset from the measurement, so the model never drifts
   from the world. When the target is not seen, the last estimate of the target's
   position (extrapolated with its estimated velocity) stands in for
   ``hold_time`` seconds; after that the robot **searches** (when the stack has a
   :class:`vlink.Search` task for the link and ``search`` is on): the virtual link
   points along the task's widening search direction about the predicted bearing
   (its end at the predicted range), so the camera turns toward the prediction, then
   ever wider about it, until the target is measured again and tracking resumes.
   Without a search (no task, ``search=False``, no estimate yet, a prediction outside
   the depth range, which turning the camera cannot bring back) the controller holds
   still. The log marks those steps (``searching``, ``holding``) and says why
   (``search_status``);
   Sensor faults (:mod:`vlink.sim.faults`: dropouts, bursts, outliers) act on the
   measurement through the ``faults`` hook; the estimator's innovation gate refuses
   outliers; obstacles may appear at a time (``appear_times``), before which they
   are absent for the camera and the controller alike;
4. the target velocity is known (feed-forward, the paper's ceiling camera) or
   estimated from the measurements (finite differences, first-order filter);
5. the stack is solved by the chosen method;
6. the robot's joints are integrated with ``pinocchio.integrate`` over ``dt``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from vlink.control.controller import Controller
from vlink.exceptions import InvalidInput, SingularConfiguration
from vlink.model.virtual_link import Chain
from vlink.sim.camera import SimulatedCamera
from vlink.sim.estimator import TargetEstimator
from vlink.sim.plant import KinematicPlant, Plant
from vlink.sim.sensor import GeometricSensor, Sensor
from vlink.sim.target import TargetTrajectory
from vlink.tasks.search_task import Search
from vlink.validation import as_float

# robot_clearance logged when there are no obstacles (finite, so logs stay plain numbers).
NO_OBSTACLE_CLEARANCE = 1e9
MISSING_VALUES = object()
# How far past the last measurement [s] a search extrapolates the estimate (at least
# hold_time): a velocity estimate says little about where the target is seconds later,
# and an unbounded extrapolation would carry the searched bearing away.
PREDICTION_HORIZON = 1.0


@dataclass
class SimulationLog:
    """Per-step records, turned into the arrays of ``log.npz`` by :meth:`arrays`.

    With a ``sink`` (e.g. :meth:`vlink.outputs.LogWriter.write`) the log is streamed:
    every ``chunk_steps`` steps the records so far go to the sink as arrays and are
    dropped from memory, so a long run's memory stays flat; :meth:`flush` hands over
    the rest. :attr:`flushed` counts the steps handed over.
    """

    columns: dict[str, list] = field(default_factory=dict)
    sink: Callable[[dict[str, np.ndarray]], None] | None = None
    chunk_steps: int = 1_000
    flushed: int = 0

    def add(self, **values: Any) -> None:
        for key, value in values.items():
            self.columns.setdefault(key, []).append(value)
        if self.sink is not None and len(self) >= self.chunk_steps:
            self.flush()

    def flush(self) -> None:
        """Hand the records held in memory to the sink (then drop them)."""
        if self.sink is None or len(self) == 0:
            return
        arrays = self.arrays()
        self.sink(arrays)  # if this raises (a full disk, Ctrl-C), the records stay
        self.flushed += len(self)
        self.columns = {}

    def arrays(self, extra: dict[str, Any] | None = None) -> dict[str, np.ndarray]:
        # A step interrupted inside add() (Ctrl-C) may have filled some columns only:
        # the log keeps the steps every column holds.
        steps = min((len(values) for values in self.columns.values()), default=0)
        arrays = {key: np.asarray(values[:steps]) for key, values in self.columns.items()}
        for key in ("status", "sensor_status", "fault", "search_status"):
            if key in arrays:
                arrays[key] = arrays[key].astype(str)
        if extra:
            arrays.update({key: np.asarray(value) for key, value in extra.items()})
        return arrays

    def __len__(self) -> int:
        return min((len(values) for values in self.columns.values()), default=0)


class Simulation:
    r"""A closed-loop run of a controller on a chain in a world.

    Args:
        chain: The extended chain.
        controller: The :class:`vlink.Controller` (its stack and method).
        trajectory: The target's motion (``position(t)``, ``velocity(t)``); one target
            seen by every virtual link.
        q0: Initial robot configuration.
        dt: Control period [s].
        duration: Length of the run [s].
        world: Obstacles (:class:`vlink.World`) or ``None``.
        truth: The distance engine of the true world (:class:`vlink.DistanceQuery`),
            used by the camera's occlusion test and for the log's clearances; built
            from ``world`` (and ``line_of_sight_radius``) when not given.
        line_of_sight_radius: Radius [m] of the lines of sight for occlusion (the
            target's size); 0 for the bare segment.
        noise: Measurement noise std per link (range first, docs/design.md section 6).
        occlusion: Whether obstacles and the robot hide the target (default True).
        velocity_known: Feed the true target velocity forward (default True); else
            estimate it from measurements.
        estimator_tau: Time constant [s] of the velocity filter.
        hold_time: How long [s] to go on with the last estimate when the target is
            not seen, before searching (or holding still).
        search: Search for a target unseen for longer than ``hold_time`` (default
            True), with the controller's stack's :class:`vlink.Search` task of the link
            (a stack without one holds still, as with ``search=False``).
        gate: Outlier gate [m] of the estimator.
        seed: Seed of the camera noise.
        faults: Optional callable ``faults(k, t, link_index, measurement) -> measurement``
            applied to each measurement (sensor fault injection, e.g.
            :class:`vlink.SensorFaults`); a changed measurement says why in its
            ``fault`` field, which the log keeps.
        appear_times: One time [s] or ``None`` per obstacle of ``world``: an obstacle
            with a time is absent (for the camera and the log's clearances) before it.
            The controller's own distance engine must be built the same way
            (:class:`vlink.AppearingDistances`; :func:`vlink.build` does).
        plant: What the command drives (:class:`vlink.sim.Plant`); default the
            kinematic integrator (:class:`vlink.sim.KinematicPlant`). Its
            ``apply`` extras join the step's log record.
        sensor: What measures the target (:class:`vlink.sim.Sensor`); default one
            :class:`vlink.SimulatedCamera` per link with ``noise``, ``seed`` and
            ``occlusion`` (:class:`vlink.sim.GeometricSensor`). Its ``extras`` join
            the step's log record.

    The log (LOG CONTRACT, :data:`vlink.app.metrics.LOG_KEYS`; N steps, L links) marks
    the faults: ``in_view`` (N, L) the camera could see the target (field of view,
    depth range, occlusion); ``visible`` (N, L) a measurement was delivered (not
    lost to a fault); ``rejected`` (N, L) the estimator's gate refused it;
    ``measured`` (N, L) it was delivered and used; ``sensor_status`` (N, L) the
    camera's status after the faults (``"ok"``, ``"out_of_fov"``, ...,
    ``"dropout"``); ``fault`` (N,) the faults of the step joined by ``"+"``
    (``"dropout"``, ``"burst"``, ``"outlier"``, ``"jump"`` of the target,
    ``"appear"`` of an obstacle; ``""`` for none); ``searching`` (N,) the robot
    searched for a lost target on that step; ``holding`` (N,) it held still;
    ``search_status`` (N, L) why, per link: ``""`` (measured, or unseen for less than
    ``hold_time``: the estimate stands in), ``"search:<why lost>"`` (the camera's status
    or ``"rejected"``, e.g. ``"search:out_of_fov"``), or ``"hold:<why>"``
    (``no_estimate``, ``search_off``, ``no_search_task``, ``out_of_range``: the
    prediction lies outside the depth range).
    """

    def __init__(
        self,
        chain: Chain,
        controller: Controller,
        trajectory: TargetTrajectory,
        q0: Any,
        dt: float,
        duration: float,
        world: Any = None,
        truth: Any = None,
        line_of_sight_radius: float = 0.0,
        noise: Sequence[Any] | None = None,
        occlusion: bool = True,
        velocity_known: bool = True,
        estimator_tau: float = 0.1,
        hold_time: float = 0.5,
        gate: float = np.inf,
        seed: int = 0,
        faults: Callable[..., Any] | None = None,
        appear_times: Sequence[float | None] | None = None,
        plant: Plant | None = None,
        sensor: Sensor | None = None,
        search: bool = True,
    ) -> None:
        self.chain = chain
        self.controller = controller
        self.trajectory = trajectory
        self.q_robot = chain.check_q_robot(q0)
        self.dt = as_float("dt", dt, positive=True)
        self.duration = as_float("duration", duration, positive=True)
        self.steps = int(round(self.duration / self.dt))
        self.world = world
        self.appear_times = tuple(appear_times) if appear_times is not None else None
        if self.appear_times is not None and (world is None or len(self.appear_times) != len(world)):
            raise InvalidInput("appear_times", list(self.appear_times),
                               f"one time [s] or None per obstacle of world ({0 if world is None else len(world)})")
        # With occlusion on, the robot's own links can hide the target even in an empty
        # world: the camera's occlusion test needs a distance engine then too.
        if truth is None and (world is not None or occlusion):
            if self.appear_times is not None and any(a is not None for a in self.appear_times):
                from vlink.geometry.appearing import AppearingDistances

                truth = AppearingDistances(chain, world, self.appear_times, line_of_sight_radius=line_of_sight_radius)
            else:
                from vlink.geometry.geometry_model_engine import GeometryModelQuery

                truth = GeometryModelQuery(chain, world, line_of_sight_radius=line_of_sight_radius)
        self.truth = truth
        if faults is not None and not callable(faults):
            raise InvalidInput("faults", faults, "a callable faults(k, t, link_index, measurement) -> measurement, or None")
        self._events = self._world_events()
        self.velocity_known = bool(velocity_known)
        self.hold_time = as_float("hold_time", hold_time, nonnegative=True)
        self.faults = faults
        self._time = 0.0
        occluded = self._occluded if (occlusion and self.truth is not None) else None
        noises = list(noise) if noise is not None else [None] * len(chain.links)
        if sensor is None:
            sensor = GeometricSensor([
                SimulatedCamera(chain, i, noise=noises[i] if i < len(noises) else None, seed=seed + i, occlusion=occluded)
                for i in range(len(chain.links))
            ])
        elif not isinstance(sensor, Sensor):
            raise InvalidInput("sensor", type(sensor).__name__, "a vlink.sim.Sensor (measure(q_robot, target, t), extras())")
        self.sensor = sensor
        if plant is None:
            plant = KinematicPlant(chain.robot.model, self.q_robot)
        elif not isinstance(plant, Plant):
            raise InvalidInput("plant", type(plant).__name__, "a vlink.sim.Plant (reset(q), configuration(), apply(q_dot, t, dt))")
        plant.reset(self.q_robot)
        self.plant = plant
        self.estimators = [TargetEstimator(estimator_tau, gate) for _ in chain.links]
        self.search = bool(search)
        # The stack's search task of each link (the first one, if several name a link).
        self.search_tasks: dict[int, Search] = {}
        for task in controller.stack.tasks:
            if isinstance(task, Search):
                self.search_tasks.setdefault(task.link_index, task)
                task.stop()  # a task left on by an earlier run starts off
        self._search_start: list[float | None] = [None] * len(chain.links)
        self._last_seen = [-np.inf] * len(chain.links)
        self._s_last: list[np.ndarray | None] = [None] * len(chain.links)
        self.log = SimulationLog()
        self.interrupted = False
        self._data = chain.model.createData()  # for the target position implied by a measurement
        # The robot's position limits, for the log's joint_limit_violation (constant: read once).
        model = chain.robot.model
        self._position_limits = (np.array(model.lowerPositionLimit), np.array(model.upperPositionLimit))

    # -- occlusion through the true world's distance engine ------------------------------
    def _occluded(self, q: np.ndarray, link: int) -> bool:
        self.truth.place(q, self._time)
        return bool(self.truth.is_occluded(link))

    # -- the loop ---------------------------------------------------------------------------
    def run(self, progress: bool = False, on_step: Callable[[int, dict[str, Any]], None] | None = None) -> dict[str, np.ndarray]:
        """Run every step (or until interrupted by Ctrl-C) and return the log arrays.

        Args:
            progress: Show a progress bar (tqdm) on stderr.
            on_step: Called after each step with ``(k, record)`` (a viewer, say).

        Returns:
            The log (the arrays of ``log.npz``; see :meth:`SimulationLog.arrays`). On
            KeyboardInterrupt the steps done so far are returned and
            :attr:`interrupted` is set.
        """
        steps = range(self.steps)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=self.steps, unit="step", desc="vlink run", leave=False)
        try:
            for k in steps:
                record = self.step(k)
                if on_step is not None:
                    on_step(k, record)
                if bar is not None:
                    bar.update(1)
        except KeyboardInterrupt:
            self.interrupted = True
        finally:
            if bar is not None:
                bar.close()
        return self.arrays()

    def arrays(self) -> dict[str, np.ndarray]:
        """The log so far as arrays (the LOG CONTRACT of ``log.npz``; when streamed, the steps not yet flushed)."""
        return self.log.arrays(self.log_extras())

    def log_extras(self) -> dict[str, Any]:
        """The log's constant arrays: ``link_sizes`` and ``dt``."""
        return {"link_sizes": [link.dim for link in self.chain.links], "dt": self.dt}

    def step(self, k: int) -> dict[str, Any]:
        """One control step at ``t = k dt``; returns what it logged."""
        chain, dt = self.chain, self.dt
        t = k * dt
        self._time = t
        start = time.perf_counter()
        target = np.asarray(self.trajectory.position(t), dtype=float)
        s_parts, s_true_parts, s_meas_parts = [], [], []
        measured, holding, searching = [], False, False
        velocities = []
        marks: dict[str, list] = {"in_view": [], "visible": [], "rejected": [], "sensor_status": [],
                                  "search_status": []}
        faults = [event for time, event in self._events if t - dt < time <= t]
        measurements = self.sensor.measure(self.q_robot, target, t)
        if len(measurements) != len(chain.links):
            raise InvalidInput("sensor.measure(...) result", len(measurements),
                               f"one measurement per virtual link ({len(chain.links)})")
        for i, estimator in enumerate(self.estimators):
            link = chain.links[i]
            measurement = measurements[i]
            marks["in_view"].append(measurement.visible)
            if self.faults is not None:
                measurement = self._checked(self.faults(k, t, i, measurement), link)
                if measurement.fault and measurement.fault not in faults:
                    faults.append(measurement.fault)
            marks["visible"].append(measurement.visible)
            marks["sensor_status"].append(measurement.status)
            true_values = measurement.true_values if measurement.true_values is not None else np.zeros(link.dim)
            s_true_parts.append(true_values)
            seen = measurement.visible
            rejected = False
            if seen and measurement.values is not None:
                s_i = measurement.values
                position = self._target_from(i, s_i)
                accepted = estimator.update(t, position)
                if not accepted:
                    seen, rejected = False, True
                else:
                    self._last_seen[i] = t
            marks["rejected"].append(rejected)
            search_velocity, why = None, ""
            if not seen:
                s_i, stale = self._stand_in(i, t, link)
                if stale:
                    lost = "rejected" if rejected else measurement.status
                    found = self._searched(i, t, link)
                    if isinstance(found, str):
                        why, holding = f"hold:{found}", True
                    else:
                        s_i, search_velocity = found
                        why, searching = f"search:{lost}", True
            else:
                self._stop_search(i)
            marks["search_status"].append(why)
            measured.append(seen)
            s_meas_parts.append(measurement.values if measurement.visible else np.zeros(link.dim))
            s_parts.append(s_i)
            self._s_last[i] = s_i
            if search_velocity is not None:
                velocities.append(search_velocity[: link.dim])
            elif self.velocity_known:
                velocities.append(np.asarray(self.trajectory.velocity(t), dtype=float)[: link.dim])
            else:
                velocities.append(estimator.velocity[: link.dim] if estimator.velocity is not None else np.zeros(link.dim))
        q = np.concatenate([self.q_robot, *s_parts])
        command = self.controller.step(q, t, _stack(velocities))
        q_dot = command.q_dot if not holding else np.zeros_like(command.q_dot)
        step_time = time.perf_counter() - start
        record = self._record(k, t, q, target, s_true_parts, s_meas_parts, measured, command, q_dot, holding, step_time,
                              marks, "+".join(faults))
        record.update(searching=searching, search_status=np.array(marks["search_status"], dtype=str))
        record.update(self.sensor.extras())
        record.update(self.plant.apply(q_dot, t, dt))
        self.q_robot = self.plant.configuration()
        self.log.add(**record)
        return record

    # -- helpers ----------------------------------------------------------------------------
    def _world_events(self) -> list[tuple[float, str]]:
        """Times [s] of the world's faults: the target's jump, obstacles appearing."""
        events = []
        jump_time = getattr(self.trajectory, "jump_time", None)
        if jump_time is not None:
            events.append((float(jump_time), "jump"))
        for time in self.appear_times or ():
            if time is not None:
                events.append((float(time), "appear"))
        return events

    def _checked(self, measurement: Any, link: Any) -> Any:
        """A fault hook's answer, checked: a measurement with finite values of the link's size."""
        values = getattr(measurement, "values", MISSING_VALUES)
        if values is MISSING_VALUES or not hasattr(measurement, "status"):
            raise InvalidInput("faults(...) result", type(measurement).__name__, "a vlink.Measurement")
        if values is not None:
            values = np.asarray(values, dtype=float)
            if values.shape != (link.dim,) or not np.all(np.isfinite(values)):
                raise InvalidInput("faults(...) result values", values.tolist(),
                                   f"None or {link.dim} finite pseudo-joint values")
        return measurement

    def _target_from(self, link: int, s: np.ndarray) -> np.ndarray:
        """The target position in the world implied by measured coordinates (3-D)."""
        q = np.concatenate([self.q_robot, np.zeros(self.chain.model.nq - self.chain.robot_nq)])
        q[self.chain.links[link].q_indices] = s
        pin.framesForwardKinematics(self.chain.model, self._data, q)
        return self._data.oMf[self.chain.links[link].target_frame_id].translation.copy()


    def _stand_in(self, link_index: int, t: float, link: Any) -> tuple[np.ndarray, bool]:
        """Virtual coordinates when the target is not seen: from the extrapolated
        estimate while it is fresh; stale (hold) after ``hold_time``."""
        estimator = self.estimators[link_index]
        stale = (t - self._last_seen[link_index]) > self.hold_time or not estimator.ready
        if estimator.ready and estimator.position is not None:
            guess = estimator.predict(t) if not stale else estimator.position
            try:
                return self.chain.virtual_coordinates(self.q_robot, guess[: 3], link_index), stale
            except SingularConfiguration:  # the estimate is at the camera: keep the last coordinates
                pass
        last = self._s_last[link_index]
        if last is None:
            last = np.zeros(link.dim)
            last[-1] = link.depth_range[0]
        return np.asarray(last, dtype=float), True

    def _searched(self, link_index: int, t: float, link: Any) -> tuple[np.ndarray, np.ndarray] | str:
        """The virtual coordinates and target velocity of a search step, or why the robot holds.

        The link's search task turns about the bearing of the estimate's prediction
        (extrapolated at most ``max(hold_time, PREDICTION_HORIZON)`` past the last
        measurement); the virtual link's end is put on the search direction at the
        predicted range, and its velocity (the direction's rate times the range, plus
        the prediction's) feeds the closure forward, so the tracking task centres the
        same direction the search task turns to, and the field-of-view limits of the
        virtual joints hold under every method.
        """
        estimator = self.estimators[link_index]
        task = self.search_tasks.get(link_index)
        position, velocity = estimator.position, estimator.velocity
        if position is None or velocity is None or task is None or not self.search:
            self._stop_search(link_index)
            return ("no_estimate" if position is None or velocity is None
                    else "search_off" if not self.search else "no_search_task")
        elapsed = t - estimator.t_last
        horizon = max(self.hold_time, PREDICTION_HORIZON)
        predicted = position + velocity * min(elapsed, horizon)
        if elapsed >= horizon:
            velocity = np.zeros_like(velocity)
        camera = self.chain.camera_pose(self.q_robot, link_index).translation
        offset = np.zeros(3)
        offset[: predicted.shape[0]] = predicted[:3]
        offset -= camera
        if link.kind == "planar":
            offset[2] = 0.0
        distance = float(np.linalg.norm(offset))
        near, far = link.depth_range
        if not near < distance < far:
            self._stop_search(link_index)
            return "out_of_range"
        start = self._search_start[link_index]
        if start is None:
            start = self._search_start[link_index] = t
        direction, rate = task.aim(offset, t - start)
        point = camera + distance * direction
        try:
            s = self.chain.virtual_coordinates(self.q_robot, point[:2] if link.kind == "planar" else point, link_index)
        except SingularConfiguration:
            self._stop_search(link_index)
            return "out_of_range"
        target_velocity = distance * rate
        target_velocity[: velocity.shape[0]] += velocity[:3]
        return s, target_velocity

    def _stop_search(self, link_index: int) -> None:
        """End a link's search (the target is seen again, or the robot holds)."""
        self._search_start[link_index] = None
        task = self.search_tasks.get(link_index)
        if task is not None and task.active:
            task.stop()

    def _record(self, k, t, q, target, s_true, s_meas, measured, command, q_dot, holding, step_time, marks,
                fault) -> dict[str, Any]:
        chain = self.chain
        q_true = np.concatenate([self.q_robot, *s_true])
        los, occluded, self_occluded, robot_clearance = self._clearances(q_true, t)
        closure = 0.0
        state = self.controller.state  # updated at this step's q by controller.step: no second FK
        for i, link in enumerate(chain.links):
            if measured[i]:
                error = state.target_position(i) - target[: link.dim]
                closure = max(closure, float(np.linalg.norm(error)))
        lower, upper = self._position_limits
        violation = float(
            max(0.0, np.max(lower - self.q_robot, initial=0.0), np.max(self.q_robot - upper, initial=0.0))
        )
        record = dict(
            t=t,
            q=q,
            q_robot=self.q_robot.copy(),
            s_true=np.concatenate(s_true),
            s_measured=np.concatenate(s_meas),
            measured=np.array(measured, dtype=bool),
            visible=np.array(marks["visible"], dtype=bool),
            in_view=np.array(marks["in_view"], dtype=bool),
            rejected=np.array(marks["rejected"], dtype=bool),
            sensor_status=np.array(marks["sensor_status"], dtype=str),
            fault=fault,
            occluded=occluded,
            self_occluded=self_occluded,
            los_clearance=los,
            robot_clearance=robot_clearance,
            target=np.tile(target[:3] if target.shape[0] >= 3 else np.append(target, 0.0), (len(chain.links), 1)),
            command=q_dot.copy(),
            phi_dot=command.phi_dot.copy(),
            closure_error=closure,
            joint_limit_violation=violation,
            status=command.status,
            holding=holding,
            step_time=step_time,
        )
        return record

    def _clearances(self, q_true: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        n_links = len(self.chain.links)
        if self.truth is None:
            none = np.zeros(n_links, dtype=bool)
            return np.full(n_links, NO_OBSTACLE_CLEARANCE), none, none.copy(), NO_OBSTACLE_CLEARANCE
        self.truth.place(q_true, t)
        # The clearance to the world's obstacles: the robot's own links right behind the
        # camera would pin it to their constant distance. Self-occlusion still counts
        # in ``occluded`` (and so in what the camera sees).
        los = np.array([self.truth.line_of_sight_clearance(i, robot=False) for i in range(n_links)], dtype=float)
        occluded = np.array([self.truth.is_occluded(i) for i in range(n_links)], dtype=bool)
        # Blocked by the robot itself (the camera's own body excluded): reported apart,
        # since the world clearance above leaves the robot out.
        self_occluded = np.array([
            bool(occluded[i]) and self.truth.line_of_sight_clearance(i, obstacles=False, robot=True) <= 0.0
            for i in range(n_links)
        ], dtype=bool)
        robot = float(self.truth.robot_clearance())
        return np.minimum(los, NO_OBSTACLE_CLEARANCE), occluded, self_occluded, min(robot, NO_OBSTACLE_CLEARANCE)


def _stack(velocities: list[np.ndarray]) -> np.ndarray | list[np.ndarray]:
    sizes = {v.shape[0] for v in velocities}
    if len(sizes) == 1:
        return np.array(velocities)
    return velocities
