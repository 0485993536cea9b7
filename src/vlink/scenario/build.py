r"""From a validated :class:`vlink.Scenario` to the objects that run it.

Building is kept apart from running so that a test or a benchmark can build a
scenario's controller and look inside (its stack, its levels) without running it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vlink.control.controller import Controller
from vlink.exceptions import NameNotFound, VlinkError
from vlink.geometry.camera_body import warn_if_self_occluded
from vlink.geometry.contacts import warn_if_in_contact
from vlink.geometry.distance_query import DistanceQuery
from vlink.geometry.geometry_model_engine import GeometryModelQuery
from vlink.geometry.tolerances import DEFAULT_INFLUENCE
from vlink.geometry.obstacles import World
from vlink.model.robot import Robot
from vlink.model.virtual_link import Chain
from vlink.scenario.config import Scenario
from vlink.scenario.load import build_chain, build_robot
from vlink.sim.plant import Plant
from vlink.sim.sensor import Sensor
from vlink.sim.target import TargetMotion, target_trajectory
from vlink.geometry.appearing import AppearingDistances
from vlink.sim.faults import SensorFaults
from vlink.sim.loop import Simulation
from vlink import vocabulary
from vlink.tasks import TASK_TYPES, JointLimits, ProximityTask, Search, Task, TaskStack, make_task

# The fault draws use seed + this, so that they are independent of the camera noise
# (seeded with seed + link index).
FAULT_SEED_OFFSET = 10_007


@dataclass
class Built:
    """Everything a scenario run needs.

    Attributes:
        scenario: The scenario (with the method actually used).
        robot: The robot.
        chain: The extended chain.
        world: The obstacles.
        stack: The task stack.
        controller: The controller (method, solver, distances).
        simulation: The closed loop, ready to ``run()``.
        line_of_sight_excluded: Per virtual link, the robot links (or geometries) its line
            of sight leaves out: the camera's own body (:mod:`vlink.geometry.camera_body`)
            and ``robot.line_of_sight_exclude``.
    """

    scenario: Scenario
    robot: Robot
    chain: Chain
    world: World
    stack: TaskStack
    controller: Controller
    simulation: Simulation
    line_of_sight_excluded: dict[str, list[str]] = field(default_factory=dict)


def _closure_arguments(chain: Chain, params: dict[str, Any], config: Any, method: str, q0: np.ndarray) -> dict[str, Any]:
    return dict(gain=params.get("gain", 0.0))


def _tracking_arguments(chain: Chain, params: dict[str, Any], config: Any, method: str, q0: np.ndarray) -> dict[str, Any]:
    return dict(range_goal=params["range_goal"], gain=params["gain"], select=params.get("select"))


def _relative_pose_arguments(chain: Chain, params: dict[str, Any], config: Any, method: str,
                             q0: np.ndarray) -> dict[str, Any]:
    pan = params.get("theta", 0.0) if chain.links[0].kind == "planar" else params.get("pan", 0.0)
    return dict(range=params["range"], pan=pan, tilt=params.get("tilt", 0.0), gain=params["gain"],
                roll=params.get("roll"))


def _proximity_arguments(chain: Chain, params: dict[str, Any], config: Any, method: str,
                         q0: np.ndarray) -> dict[str, Any]:
    form = config.resolved_form(method)
    options: dict[str, Any] = dict(influence=params["influence"], safety=params["safety"], form=form,
                                   profile=params["profile"], f_max=params["f_max"], sigma=params["sigma"])
    # The scenario's one gain is k of the distance/damper forms, or G of eq. (6).
    if form == "force":
        options.update(G=params["gain"], gain=1.0)
    else:
        options.update(gain=params["gain"])
    if form == "distance":
        options.update(blend=params.get("blend"))
    return options


def _joint_limits_arguments(chain: Chain, params: dict[str, Any], config: Any, method: str,
                            q0: np.ndarray) -> dict[str, Any]:
    return dict(gain=params["gain"], margin=params["margin"])


def _posture_arguments(chain: Chain, params: dict[str, Any], config: Any, method: str, q0: np.ndarray) -> dict[str, Any]:
    q_ref = params.get("q_ref")
    return dict(q_ref=q0 if q_ref is None else q_ref, gain=params["gain"])


def _search_arguments(chain: Chain, params: dict[str, Any], config: Any, method: str, q0: np.ndarray) -> dict[str, Any]:
    return dict(gain=params["gain"], speed=params["speed"], max_angle=params["max_angle"])


def _manipulability_arguments(chain: Chain, params: dict[str, Any], config: Any, method: str,
                              q0: np.ndarray) -> dict[str, Any]:
    return dict(frame=params["frame"], gain=params["gain"])


# How a [[tasks]] entry's keys become the task class's arguments, per type of
# vlink.vocabulary.TASK_TYPES (the class itself comes from vlink.tasks.TASK_TYPES).
_ARGUMENTS: dict[str, Callable[[Chain, dict[str, Any], Any, str, np.ndarray], dict[str, Any]]] = dict(zip(
    vocabulary.TASK_TYPES,
    (_closure_arguments, _tracking_arguments, _relative_pose_arguments, _proximity_arguments, _proximity_arguments,
     _joint_limits_arguments, _posture_arguments, _manipulability_arguments, _search_arguments),
    strict=True,
))


def build_task(chain: Chain, config: Any, method: str, index: int, q0: np.ndarray) -> Task:
    """One task from a ``[[tasks]]`` entry (``config.type``, ``config.params``)."""
    kind = config.type
    if kind not in _ARGUMENTS:
        raise NameNotFound("task type", kind, TASK_TYPES)
    name = f"{kind}" if index < 0 else f"{kind}[{index}]"
    return make_task(chain, kind, name=name, **_ARGUMENTS[kind](chain, dict(config.params), config, method, q0))


def build_stack(scenario: Scenario, chain: Chain, method: str | None = None) -> TaskStack:
    """The scenario's tasks as a :class:`vlink.TaskStack` for ``method``."""
    method = method or scenario.solver.method
    q0 = np.asarray(scenario.robot.q0, dtype=float)
    counts: dict[str, int] = {}
    for task in scenario.tasks:
        counts[task.type] = counts.get(task.type, 0) + 1
    seen: dict[str, int] = {}
    levels = []
    for group in scenario.levels():
        tasks = []
        for config in group:
            index = seen.get(config.type, 0)
            seen[config.type] = index + 1
            tasks.append(build_task(chain, config, method, index if counts[config.type] > 1 else -1, q0))
        levels.append(tasks)
    estimator = scenario.target.estimator
    if estimator.search and "search" not in counts:
        search = Search(chain, gain=estimator.search_gain, speed=estimator.search_speed,
                        max_angle=estimator.search_angle, name="search")
        levels.insert(search_level(levels), [search])
    return TaskStack(levels)


def search_level(levels: list[list[Task]]) -> int:
    """Where ``[target.estimator] search`` puts its search task: a level of its own
    right below the lowest level that holds a safety task (visibility, obstacle
    avoidance, joint limits), or right below the first level (the closure) when there
    is none, so the search never overrides safety. Tracking may sit above it: while
    searching, the simulation points the virtual link along the search direction, so
    tracking centres the same direction the search task turns to."""
    safety = [i for i, level in enumerate(levels) if any(isinstance(t, ProximityTask | JointLimits) for t in level)]
    return (max(safety) + 1) if safety else min(1, len(levels))


def influence_of(stack: TaskStack) -> float:
    """The largest influence distance of the stack's proximity tasks [m] (inf if none)."""
    values = [task.influence for task in stack.tasks if isinstance(task, ProximityTask)]
    return max(values) if values else math.inf


def build(scenario: Scenario, method: str | None = None, engine: type[DistanceQuery] | None = None) -> Built:
    """Build a scenario's robot, chain, world, stack, controller and simulation.

    Args:
        scenario: A validated scenario.
        method: ``"paper"``, ``"priority"`` or ``"hqp"``; default the scenario's.
        engine: The distance engine's class: :class:`vlink.GeometryModelQuery` (``None``,
            the default: compiled) or :class:`vlink.DistanceQuery` (the reference it is tested against).
    """
    engine_class = GeometryModelQuery if engine is None else engine
    if method is not None and method != scenario.solver.method:
        scenario = scenario.with_overrides(method=method)
    method = scenario.solver.method
    robot = build_robot(scenario)
    chain = build_chain(scenario, robot)
    world = World.from_data(scenario.obstacle_data())
    stack = build_stack(scenario, chain, method)
    radius = scenario.virtual_link.line_of_sight_radius
    appear_times = scenario.appear_times()
    appearing = any(time is not None for time in appear_times)
    # The robot's collision geometry and the links its lines of sight leave out, for the
    # controller's distances and the camera's occlusion test alike.
    options: dict[str, Any] = dict(line_of_sight_radius=radius, collision=scenario.robot.collision,
                   exclude=scenario.robot.line_of_sight_exclude)

    def make_engine(influence: float) -> DistanceQuery | AppearingDistances:
        if appearing:  # an obstacle absent before its appear_time, for the controller too
            return AppearingDistances(chain, world, appear_times, engine=engine_class, influence=influence, **options)
        return engine_class(chain, world, influence=influence, **options)

    distances: DistanceQuery | AppearingDistances | None = None
    if any(isinstance(task, ProximityTask) for task in stack.tasks):
        distances = make_engine(influence_of(stack))
    # The controller's distance engine is of the same world (the same chain, geometry,
    # exclusions, obstacles, appear times and line-of-sight radius; its influence distance
    # only limits what update() reports), so it serves as the truth too: the camera's
    # occlusion test then reuses the placement the controller makes at the same (q, t)
    # instead of placing every shape again. With occlusion on, the robot's own links can
    # hide the target in an empty world too.
    truth = distances
    if truth is None and (len(world) or scenario.sensor.occlusion):
        truth = make_engine(DEFAULT_INFLUENCE)
    reporter = truth if truth is not None else engine_class(chain, None, **options)
    excluded = {link.name: list(reporter.line_of_sight_excluded(link.name)) for link in chain.links}
    weights = None if scenario.solver.weights is None else np.asarray(scenario.solver.weights, dtype=float)
    controller = Controller(
        chain,
        stack,
        method=method,
        dt=scenario.dt,
        distances=distances,
        weights=weights,
        damping=scenario.solver.damping if method != "hqp" else 0.0,
        damping_threshold=(scenario.solver.damping_threshold or None) if method != "hqp" else None,
        backend=scenario.solver.backend,
        strict=scenario.solver.strict,
    )
    estimator = scenario.target.estimator
    trajectory = target_trajectory(scenario.target)
    plant, sensor = engine_of(scenario, chain, world, trajectory)
    simulation = Simulation(
        chain,
        controller,
        trajectory,
        q0=scenario.robot.q0,
        dt=scenario.dt,
        duration=scenario.duration,
        world=world if len(world) else None,
        truth=truth,
        line_of_sight_radius=radius,
        noise=[scenario.sensor.noise],
        occlusion=scenario.sensor.occlusion,
        velocity_known=scenario.target.velocity_known,
        estimator_tau=estimator.time_constant,
        hold_time=estimator.hold_time,
        gate=estimator.gate if estimator.gate > 0.0 else np.inf,
        seed=scenario.seed,
        faults=SensorFaults.from_config(chain, scenario.sensor.faults, seed=scenario.seed + FAULT_SEED_OFFSET)
        if scenario.sensor.faults.active else None,
        appear_times=appear_times if appearing else None,
        plant=plant,
        sensor=sensor,
        search=estimator.search,
    )
    if truth is not None:
        try:
            q_start = chain.configuration(scenario.robot.q0, trajectory.position(0.0))
        except VlinkError:  # a target at the camera: the simulation says so at its first step
            q_start = None
        if q_start is not None:
            if scenario.sensor.occlusion:
                warn_if_self_occluded(truth, q_start, 0.0)
            if len(world):
                warn_if_in_contact(truth, q_start, 0.0)
    return Built(scenario, robot, chain, world, stack, controller, simulation, excluded)


def engine_of(scenario: Scenario, chain: Chain, world: World, trajectory: TargetMotion) -> tuple[Plant | None, Sensor | None]:
    """The plant and sensor of ``[simulator] engine``: ``(None, None)`` for the kinematic
    engine (the simulation's own integrator and geometric camera), MuJoCo's servoed robot and
    rendered camera sharing one scene for ``"mujoco"`` (imported only then)."""
    simulator = scenario.simulator
    if simulator.engine == "kinematic":
        return None, None
    from vlink.mujoco import MujocoPlant, MujocoScene, RenderedCamera

    scene = MujocoScene(
        chain, world if len(world) else None, appear_times=scenario.appear_times(),
        target_radius=simulator.target_radius, target_rgb=simulator.target_color,
        target_position=trajectory.position(0.0), timestep=simulator.timestep,
    )
    plant = MujocoPlant(scene, target=trajectory, omega=simulator.servo_frequency, zeta=simulator.servo_damping)
    sensor = RenderedCamera(scene, size=(simulator.camera_width, simulator.camera_height))
    return plant, sensor
