"""Pink and mink closed loops on the samm-visibility scene, with and without vlink's objects.

The scene is the bundled ``samm-visibility`` (Samm, the pillar, the camera frame, the
field of view and depth range) with the target starting nearer the pillar
(``(2.6, -0.5, 1.0)``, 0.15 m/s along y) so that a few seconds show what 14 s show
in the scenario: Pink's and mink's own controllers (a look-at frame task, a posture
task, limits, collision avoidance of the robot's links) lose the target behind the
pillar; with vlink's barriers they do not.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin

import vlink

RANGE_GOAL = 1.6  # [m]
SAFETY = 0.1  # [m], samm-visibility's line-of-sight safety distance
START = (2.6, -0.5, 1.0)  # [m]


@dataclass
class Scene:
    scenario: vlink.Scenario
    chain: vlink.Chain
    world: vlink.World
    trajectory: object
    dt: float
    fov: tuple[float, float]
    depth_range: tuple[float, float]


def samm_scene(duration: float = 7.0) -> Scene:
    base = vlink.load_scenario(vlink.bundled_scenarios()["samm-visibility"])
    scenario = base.with_overrides({"target.start": list(START)}, duration=duration)
    built = vlink.build(scenario)
    return Scene(scenario, built.chain, built.world, vlink.target_trajectory(scenario.target), scenario.dt,
                 tuple(scenario.virtual_link.fov), tuple(scenario.virtual_link.depth_range))


def look_at(camera: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation and position of the camera RANGE_GOAL from the target, optical axis (z) on it, x horizontal."""
    z = target - camera
    z = z / np.linalg.norm(z)
    x = -np.cross([0.0, 0.0, 1.0], z)
    x = x / np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z]), target - RANGE_GOAL * z


class PinkLoop:
    """Pink: FrameTask (look-at) + PostureTask, limits, a SelfCollisionBarrier (robot vs pillar);
    ``with_vlink`` adds LineOfSightBarrier and FieldOfViewBarrier (the two lines)."""

    def __init__(self, scene: Scene, with_vlink: bool, tracking: bool = False, solver: str = "daqp") -> None:
        import pink
        from pink.barriers import SelfCollisionBarrier
        from pink.limits import ConfigurationLimit, VelocityLimit
        from pink.tasks import FrameTask, PostureTask

        from vlink.interop.pink import FieldOfViewBarrier, LineOfSightBarrier, TargetTrackingTask

        self.pink, self.scene, self.solver = pink, scene, solver
        robot = scene.chain.robot
        self.model = robot.model
        collision = robot.collision_model.copy()
        pillar = scene.world.obstacles[0]
        obstacle = collision.addGeometryObject(
            pin.GeometryObject("pillar", 0, 0, pillar.pose_at(0.0), coal.Cylinder(pillar.radius, pillar.length)))
        geometries = [i for i in range(len(collision.geometryObjects)) if i != obstacle]
        for i in geometries:
            collision.addCollisionPair(pin.CollisionPair(i, obstacle))
        self.q = np.asarray(scene.scenario.robot.q0, dtype=float).copy()
        self.configuration = pink.Configuration(self.model, self.model.createData(), self.q, collision_model=collision)
        self.frame = FrameTask(scene.scenario.robot.camera, position_cost=1.0, orientation_cost=0.5)
        posture = PostureTask(cost=1e-3)
        posture.set_target(self.q)
        self.tasks = [self.frame, posture]
        self.barriers = [SelfCollisionBarrier(n_collision_pairs=len(geometries), gain=1.0, d_min=0.05)]
        self.limits = [ConfigurationLimit(self.model), VelocityLimit(self.model)]
        self.camera = self.model.getFrameId(scene.scenario.robot.camera)
        self.vlink_objects = []
        target = scene.trajectory.position(0.0)
        if with_vlink:
            self.line_of_sight = LineOfSightBarrier(scene.chain, scene.world, target, safety=SAFETY)
            self.field_of_view = FieldOfViewBarrier(scene.chain, target, margin=0.02)
            self.barriers += [self.line_of_sight, self.field_of_view]
            self.vlink_objects += [self.line_of_sight, self.field_of_view]
        if tracking:
            self.tracking = TargetTrackingTask(scene.chain, target, range=RANGE_GOAL)
            self.tasks[0] = self.tracking
            self.vlink_objects.append(self.tracking)

    def step(self, k: int) -> None:
        t = k * self.scene.dt
        target, velocity = self.scene.trajectory.position(t), self.scene.trajectory.velocity(t)
        self.configuration.update(self.q)
        rotation, position = look_at(self.configuration.data.oMf[self.camera].translation, target)
        self.frame.set_target(pin.SE3(rotation, position))
        for obj in self.vlink_objects:
            obj.set_target(target) if hasattr(obj, "goal") else obj.set_target(target, velocity)
        v = self.pink.solve_ik(self.configuration, self.tasks, self.scene.dt, solver=self.solver,
                               barriers=self.barriers, limits=self.limits, safety_break=False)
        self.q = pin.integrate(self.model, self.q, v * self.scene.dt)

    def q_robot(self) -> np.ndarray:
        return self.q


class MinkLoop:
    """mink: FrameTask (look-at) + PostureTask, ConfigurationLimit, VelocityLimit,
    CollisionAvoidanceLimit (robot geoms vs pillar); ``with_vlink`` adds the two barriers."""

    def __init__(self, scene: Scene, with_vlink: bool, tracking: bool = False) -> None:
        import mink

        from vlink.interop.mink import FieldOfViewBarrier, LineOfSightBarrier, TargetTrackingTask
        from vlink.mujoco import JointMap, build_mujoco_model

        self.mink, self.scene = mink, scene
        model = build_mujoco_model(scene.chain.robot, scene.world)
        self.model = model
        self.joint_map = JointMap(scene.chain.robot.model, model)
        self.configuration = mink.Configuration(model)
        q0 = self.joint_map.full_qpos(np.asarray(scene.scenario.robot.q0, dtype=float))
        self.configuration.update(q0)
        self.frame = mink.FrameTask(scene.scenario.robot.camera, "body", position_cost=1.0, orientation_cost=0.5)
        posture = mink.PostureTask(model, cost=1e-3)
        posture.set_target(q0)
        self.tasks = [self.frame, posture]
        pinocchio_model = scene.chain.robot.model
        velocities = {name: float(pinocchio_model.velocityLimit[pinocchio_model.joints[pinocchio_model.getJointId(name)].idx_v])
                      for name in self.joint_map.names}
        robot_geoms = [i for i in range(model.ngeom) if model.geom_bodyid[i] != 0]
        self.limits = [mink.ConfigurationLimit(model), mink.VelocityLimit(model, velocities),
                       mink.CollisionAvoidanceLimit(model, [(robot_geoms, ["obstacle:pillar"])], gain=1.0,
                                                    minimum_distance_from_collisions=0.05,
                                                    collision_detection_distance=0.3)]
        self.camera = model.body(scene.scenario.robot.camera).id
        self.vlink_objects = []
        target = scene.trajectory.position(0.0)
        if with_vlink:
            self.line_of_sight = LineOfSightBarrier(model, scene.chain, scene.world, target, safety=SAFETY)
            self.field_of_view = FieldOfViewBarrier(model, scene.chain, target, margin=0.02)
            self.limits += [self.line_of_sight, self.field_of_view]
            self.vlink_objects += [self.line_of_sight, self.field_of_view]
        if tracking:
            self.tracking = TargetTrackingTask(model, scene.chain, target, range=RANGE_GOAL)
            self.tasks[0] = self.tracking
            self.vlink_objects.append(self.tracking)

    def step(self, k: int) -> None:
        mink = self.mink
        t = k * self.scene.dt
        target, velocity = self.scene.trajectory.position(t), self.scene.trajectory.velocity(t)
        rotation, position = look_at(self.configuration.data.xpos[self.camera].copy(), target)
        self.frame.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(rotation), position))
        for obj in self.vlink_objects:
            obj.set_target(target) if hasattr(obj, "goal") else obj.set_target(target, velocity)
        v = mink.solve_ik(self.configuration, self.tasks, self.scene.dt, solver="daqp", limits=self.limits)
        self.configuration.integrate_inplace(v, self.scene.dt)

    def q_robot(self) -> np.ndarray:
        return self.joint_map.q_of(self.configuration.q)


@dataclass
class Record:
    visible: list[bool] = field(default_factory=list)
    clearance: list[float] = field(default_factory=list)  # line of sight to the world [m]


class Judge:
    """vlink's yardstick on any loop's robot configuration: the target in the field of
    view and depth range, and not occluded (obstacles or robot links); the line of
    sight's clearance to the world."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self.query = vlink.DistanceQuery(scene.chain, scene.world)
        self.half = np.radians(scene.fov) / 2.0

    def __call__(self, q_robot: np.ndarray, target: np.ndarray, record: Record) -> None:
        chain = self.scene.chain
        q = chain.configuration(q_robot, target)
        pan, tilt, r = q[chain.links[0].q_indices]
        self.query.place(q)
        in_view = (abs(pan) <= self.half[0] and abs(tilt) <= self.half[1]
                   and self.scene.depth_range[0] <= r <= self.scene.depth_range[1])
        record.visible.append(bool(in_view and not self.query.is_occluded(0)))
        record.clearance.append(self.query.line_of_sight_clearance(0, robot=False))


def run(loop, scene: Scene, steps: int | None = None) -> Record:
    steps = scene.scenario.steps if steps is None else steps
    judge, record = Judge(scene), Record()
    for k in range(steps):
        judge(loop.q_robot(), scene.trajectory.position(k * scene.dt), record)
        loop.step(k)
    return record
