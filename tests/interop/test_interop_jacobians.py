"""Each barrier's and the task's value and Jacobian against finite differences of the robot's q.

Pink: central differences along each tangent direction with ``pin.integrate``; mink:
with ``mujoco.mj_integratePos``; on samm, ur5 and panda (omnidirectional base).
Configurations are random within the joint limits; the target is put in front of the
camera and the obstacles near (not on) the line of sight, so each barrier row is
smooth there.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import vlink

import vlink.mujoco  # noqa: F401, I001 - first: it sets MUJOCO_GL before mujoco's first import (docs/mujoco.md)
pink = pytest.importorskip("pink")
mink = pytest.importorskip("mink")
mujoco = pytest.importorskip("mujoco")

from vlink.interop import mink as vmink  # noqa: E402
from vlink.interop import pink as vpink  # noqa: E402
from vlink.mujoco import JointMap, build_mujoco_model  # noqa: E402

EPS = 1e-6  # FD step [rad, m]
FD_TOL = 2e-6  # central differences, O(EPS^2) truncation plus round-off / EPS
CASES = [("samm", None, "camera"), ("ur5", "omni", "tool0"), ("panda", "omni", "panda_hand")]
_CACHE: dict = {}


def setup(spec, base, frame):
    key = (spec, base, frame)
    if key not in _CACHE:
        robot = vlink.load_robot(spec, mobile_base=base)
        chain = vlink.attach_virtual_link(robot, frame, kind="spatial", fov=(90.0, 70.0), depth_range=(0.1, 5.0))
        model = build_mujoco_model(robot, geometry="none")
        _CACHE[key] = (chain, model, JointMap(robot.model, model))
    return _CACHE[key]


def random_case(chain, rng):
    """A robot q within its limits, a target in front of the camera, obstacles beside the line of
    sight and clear of it (a segment inside an obstacle has only Coal's penetration depth, whose
    gradient is accurate to ~1e-4: not what these tests check)."""
    for _ in range(200):
        q, target, world = _candidate_case(chain, rng)
        clearances = [vlink.line_of_sight_clearance(chain, vlink.World([obstacle]), chain.configuration(q, target))
                      for obstacle in world]
        if min(clearances) > 0.01:  # [m]
            return q, target, world
    raise AssertionError("no case with the line of sight clear of every obstacle in 200 draws")


def _candidate_case(chain, rng):
    model = chain.robot.model
    lower = np.maximum(model.lowerPositionLimit, -2.5)
    upper = np.minimum(model.upperPositionLimit, 2.5)
    pin.seed(int(rng.integers(2**31)))  # Pinocchio's own generator, seeded from the test's
    q = pin.randomConfiguration(model, lower, upper)
    camera = chain.camera_pose(q)
    local = np.r_[rng.uniform(-0.3, 0.3, 2), rng.uniform(1.2, 2.0)]
    target = camera.act(local)
    # Obstacles offset sideways from points of the segment (fractions 0.3 and 0.6).
    side = np.cross(local / np.linalg.norm(local), rng.normal(size=3))
    side /= np.linalg.norm(side)
    world = vlink.World([
        vlink.Sphere(0.08, position=camera.act(0.3 * local + 0.25 * side), name="ball"),
        vlink.Cylinder(0.05, 0.6, position=camera.act(0.6 * local - 0.3 * side), rpy=tuple(rng.uniform(-1, 1, 3)),
                       name="post"),
        vlink.Box((0.1, 0.2, 0.3), position=camera.act(0.5 * local + 0.5 * side), name="crate"),
    ])
    return q, target, world


def pink_fd(function, model, q):
    """Columns d function / d v_i by central differences with pin.integrate."""
    columns = []
    for i in range(model.nv):
        dv = np.zeros(model.nv)
        dv[i] = EPS
        plus = function(pink.Configuration(model, model.createData(), pin.integrate(model, q, dv)))
        minus = function(pink.Configuration(model, model.createData(), pin.integrate(model, q, -dv)))
        columns.append((plus - minus) / (2 * EPS))
    return np.column_stack(columns)


def mink_fd(function, model, qpos):
    configuration = mink.Configuration(model)
    columns = []
    for i in range(model.nv):
        dv = np.zeros(model.nv)
        dv[i] = 1.0
        values = []
        for sign in (1.0, -1.0):
            shifted = qpos.copy()
            mujoco.mj_integratePos(model, shifted, dv, sign * EPS)
            configuration.update(shifted)
            values.append(function(configuration))
        columns.append((values[0] - values[1]) / (2 * EPS))
    return np.column_stack(columns)


@pytest.mark.parametrize("spec, base, frame", CASES)
def test_pink_objects_value_and_jacobian(spec, base, frame):
    chain, _, _ = setup(spec, base, frame)
    model = chain.robot.model
    rng = np.random.default_rng(3)
    for _ in range(3):
        q, target, world = random_case(chain, rng)
        configuration = pink.Configuration(model, model.createData(), q)
        line_of_sight = vpink.LineOfSightBarrier(chain, world, target, safety=0.05)
        field_of_view = vpink.FieldOfViewBarrier(chain, target, margin=0.05)
        tracking = vpink.TargetTrackingTask(chain, target, range=1.5, pan=0.1, tilt=-0.05)

        # Values against vlink's own quantities.
        q_extended = chain.configuration(q, target)
        s = q_extended[chain.links[0].q_indices]
        query = vlink.DistanceQuery(chain, world, influence=np.inf)
        query.place(q_extended)
        h = line_of_sight.compute_barrier(configuration)
        assert h.shape == (3,) and line_of_sight.obstacle_names == ("ball", "post", "crate")
        assert np.min(h) + 0.05 == pytest.approx(query.line_of_sight_clearance(0, robot=False), abs=1e-9)
        assert np.all(h > -0.05)  # the segment misses every obstacle here: the rows are smooth
        assert np.allclose(tracking.compute_error(configuration), s - np.array([0.1, -0.05, 1.5]), atol=1e-12)
        link = chain.links[0]
        assert np.allclose(field_of_view.compute_barrier(configuration),
                           np.r_[s - (link.lower + [0.05, 0.05, 0.0]), (link.upper - [0.05, 0.05, 0.0]) - s], atol=1e-12)

        # Jacobians against finite differences over the robot's q.
        for obj, value in ((line_of_sight, line_of_sight.compute_barrier),
                           (field_of_view, field_of_view.compute_barrier),
                           (tracking, tracking.compute_error)):
            analytic = obj.compute_jacobian(configuration)
            numeric = pink_fd(value, model, q)
            assert analytic.shape == (numeric.shape[0], model.nv)
            assert np.all(np.isfinite(analytic))
            assert np.allclose(analytic, numeric, atol=FD_TOL, rtol=0), (type(obj).__name__, np.abs(analytic - numeric).max())


@pytest.mark.parametrize("spec, base, frame", CASES)
def test_mink_objects_value_and_jacobian(spec, base, frame):
    chain, model, joint_map = setup(spec, base, frame)
    rng = np.random.default_rng(5)
    for _ in range(2):
        q, target, world = random_case(chain, rng)
        qpos = joint_map.full_qpos(q)
        configuration = mink.Configuration(model)
        configuration.update(qpos)
        line_of_sight = vmink.LineOfSightBarrier(model, chain, world, target, safety=0.05)
        field_of_view = vmink.FieldOfViewBarrier(model, chain, target, margin=0.05)
        tracking = vmink.TargetTrackingTask(model, chain, target, range=1.5)
        pink_configuration = pink.Configuration(chain.robot.model, chain.robot.model.createData(), q)
        twins = (vpink.LineOfSightBarrier(chain, world, target, safety=0.05),
                 vpink.FieldOfViewBarrier(chain, target, margin=0.05),
                 vpink.TargetTrackingTask(chain, target, range=1.5))
        for obj, twin, name in zip((line_of_sight, field_of_view, tracking), twins,
                                   ("compute_barrier", "compute_barrier", "compute_error")):
            value = getattr(obj, name)
            # The same numbers as the Pink twin, the Jacobian's columns mapped by joint name.
            assert np.allclose(value(configuration), getattr(twin, name)(pink_configuration), atol=1e-12)
            analytic = obj.compute_jacobian(configuration)
            assert np.allclose(analytic, joint_map.mujoco_columns(twin.compute_jacobian(pink_configuration)),
                               atol=1e-12)
            numeric = mink_fd(value, model, qpos)
            assert np.allclose(analytic, numeric, atol=FD_TOL, rtol=0), (type(obj).__name__, np.abs(analytic - numeric).max())


@pytest.mark.parametrize("spec, base, frame", CASES)
def test_mujoco_model_has_pinocchios_kinematics(spec, base, frame):
    """The compiled MuJoCo model and the joint map reproduce Pinocchio's frames (fusestatic off)."""
    chain, model, joint_map = setup(spec, base, frame)
    robot = chain.robot
    data, pin_data = mujoco.MjData(model), robot.model.createData()
    frame_id = robot.model.getFrameId(frame)
    body = model.body(frame).id
    rng = np.random.default_rng(0)
    for _ in range(5):
        pin.seed(int(rng.integers(2**31)))  # Pinocchio's own generator, seeded from the test's
        q = pin.randomConfiguration(robot.model, np.maximum(robot.model.lowerPositionLimit, -3),
                                    np.minimum(robot.model.upperPositionLimit, 3))
        data.qpos[:] = joint_map.full_qpos(q)
        mujoco.mj_kinematics(model, data)
        pin.framesForwardKinematics(robot.model, pin_data, q)
        assert np.allclose(data.xpos[body], pin_data.oMf[frame_id].translation, atol=1e-12)
        assert np.allclose(data.xmat[body].reshape(3, 3), pin_data.oMf[frame_id].rotation, atol=1e-12)
        assert np.allclose(joint_map.q_of(data.qpos), q, atol=1e-15)
        v = rng.normal(size=robot.model.nv)
        assert np.allclose(joint_map.v_of(joint_map.qvel_of(v)), v)
    if base == "omni":
        kinds = [model.jnt_type[model.joint(name).id] for name in ("base_x", "base_y", "base_yaw")]
        assert kinds == [mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE]


def test_barrier_at_the_segment_end_and_through_an_obstacle():
    """The gradient holds where the target is the nearest point (f = 1: the robot cannot move
    it, the row is 0) and, with a looser tolerance, through an obstacle (Coal's penetration depth)."""
    chain, _, _ = setup("samm", None, "camera")
    model = chain.robot.model
    q = np.array([0.0, 0.15005, 0.0, 0.0, 1.221730, -3.368485, 0.0, 0.575959, -1.570796])
    camera = chain.camera_pose(q)
    target = camera.act(np.array([0.1, 0.0, 1.5]))
    beyond = vlink.World([vlink.Sphere(0.1, position=camera.act(np.array([0.12, 0.0, 1.8])), name="beyond")])
    barrier = vpink.LineOfSightBarrier(chain, beyond, target, safety=0.0)
    configuration = pink.Configuration(model, model.createData(), q)
    analytic = barrier.compute_jacobian(configuration)
    assert np.allclose(analytic, 0.0, atol=1e-12)
    assert np.allclose(pink_fd(barrier.compute_barrier, model, q), analytic, atol=FD_TOL)
    through = vlink.World([vlink.Cylinder(0.1, 1.0, position=camera.act(np.array([0.07, 0.0, 0.8])), name="post")])
    barrier = vpink.LineOfSightBarrier(chain, through, target, safety=0.0)
    assert barrier.compute_barrier(configuration)[0] < 0.0
    assert np.allclose(pink_fd(barrier.compute_barrier, model, q), barrier.compute_jacobian(configuration), atol=1e-3)
