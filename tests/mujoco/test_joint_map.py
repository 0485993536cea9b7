"""The joint map's velocity and Jacobian mapping, other objects' joints, model checks, and the
kinematics-only model of build_mujoco_model (the MuJoCo model mink users are given)."""

from __future__ import annotations

import functools

import vlink.mujoco  # noqa: F401, I001 - first: it sets MUJOCO_GL before mujoco's first import (docs/mujoco.md)
import mujoco
import numpy as np
import pinocchio as pin
import pytest

import vlink
from vlink.mujoco import JointKindMismatch, JointMap, JointNotFound, build_mujoco_model
from vlink.mujoco.robot_model import robot_spec

CASES = {"samm": (None, "camera"), "ur5": ("omni", "tool0"), "panda": ("omni", "panda_hand")}
PILLAR = vlink.World([vlink.Cylinder(0.12, 2.0, position=(1.7, 0.0, 1.0), rpy=(0.1, 0.2, 0.0), name="pillar")])


@functools.lru_cache(maxsize=None)
def robot_and_model(name: str):
    robot = vlink.load_robot(name, mobile_base=CASES[name][0])
    return robot, build_mujoco_model(robot, geometry="none")


def random_q(robot, rng):
    model = robot.model
    pin.seed(int(rng.integers(2**31)))  # Pinocchio's own generator, seeded from the test's
    return pin.randomConfiguration(model, np.maximum(model.lowerPositionLimit, -3.0),
                                   np.minimum(model.upperPositionLimit, 3.0))


@pytest.mark.parametrize("name", list(CASES))
def test_kinematics_only_model_has_pinocchios_frames_and_jacobians(name):
    """Frames to 1e-12 and a frame's Jacobian, its columns mapped by name, equal to MuJoCo's."""
    robot, model = robot_and_model(name)
    joint_map = JointMap(robot.model, model)
    frame = CASES[name][1]
    frame_id, body = robot.model.getFrameId(frame), model.body(frame).id
    data, pin_data = mujoco.MjData(model), robot.model.createData()
    rng = np.random.default_rng(3)
    for _ in range(4):
        q = random_q(robot, rng)
        data.qpos[:] = joint_map.full_qpos(q)
        mujoco.mj_forward(model, data)
        pin.computeJointJacobians(robot.model, pin_data, q)
        pin.updateFramePlacements(robot.model, pin_data)
        np.testing.assert_allclose(data.xpos[body], pin_data.oMf[frame_id].translation, atol=1e-12)
        np.testing.assert_allclose(data.xmat[body].reshape(3, 3), pin_data.oMf[frame_id].rotation, atol=1e-12)
        np.testing.assert_allclose(joint_map.q_of(data.qpos), q, atol=1e-15)
        jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jacBody(model, data, jacp, jacr, body)
        pin_jacobian = pin.getFrameJacobian(robot.model, pin_data, frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(joint_map.mujoco_columns(pin_jacobian), np.vstack([jacp, jacr]), atol=1e-10)
        v = rng.normal(size=robot.model.nv)
        np.testing.assert_allclose(joint_map.v_of(joint_map.qvel_of(v)), v)
        np.testing.assert_allclose(joint_map.mujoco_columns(np.eye(robot.model.nv)) @ joint_map.qvel_of(v), v)


def test_other_objects_joints_are_allowed_on_request_and_get_zero_columns():
    robot = vlink.load_robot("samm")
    model = build_mujoco_model(robot, geometry="none")
    # The same robot and a free-floating box (7 more qpos, 6 more dofs, after the robot's).
    spec = robot_spec(robot, visuals=False, collisions=False)[0]
    box = spec.worldbody.add_body(name="box", pos=[3.0, 0.0, 0.5])
    box.add_freejoint(name="box_free")
    box.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.1, 0.1])
    scene = spec.compile()
    with pytest.raises(JointNotFound, match="box_free"):
        JointMap(robot.model, scene)
    joint_map = JointMap(robot.model, scene, other_joints=True)
    assert (joint_map.mujoco_nq, joint_map.mujoco_nv) == (model.nq + 7, model.nv + 6)
    q = random_q(robot, np.random.default_rng(0))
    qpos = joint_map.full_qpos(q)
    np.testing.assert_allclose(qpos[-7:], scene.qpos0[-7:])  # the box keeps its qpos0
    np.testing.assert_allclose(joint_map.q_of(qpos), q, atol=1e-15)
    columns = joint_map.mujoco_columns(np.ones((2, robot.model.nv)))
    assert columns.shape == (2, scene.nv) and np.all(columns[:, -6:] == 0.0) and np.all(columns[:, :-6] == 1.0)
    assert np.all(joint_map.qvel_of(np.ones(robot.model.nv))[-6:] == 0.0)


def test_missing_or_mismatched_joints_are_model_mismatches_naming_the_joint():
    samm, _ = robot_and_model("samm")
    _, ur5_model = robot_and_model("ur5")
    with pytest.raises(JointNotFound, match="puma_joint1") as error:
        JointMap(samm.model, ur5_model)
    assert isinstance(error.value, vlink.ModelMismatch) and isinstance(error.value, vlink.NameNotFound)
    hinge = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><joint name="base_x" type="hinge"/><geom size="0.1"/></body></worldbody></mujoco>')
    with pytest.raises(JointKindMismatch, match="base_x") as kind_error:
        JointMap(samm.model, hinge)
    assert isinstance(kind_error.value, vlink.ModelMismatch) and isinstance(kind_error.value, vlink.InvalidInput)
    with pytest.raises(vlink.InvalidInput, match="mj_model"):
        JointMap(samm.model, "model.xml")


def test_check_model_accepts_the_same_joints_and_names_another_model():
    samm, model = robot_and_model("samm")
    _, ur5_model = robot_and_model("ur5")
    joint_map = JointMap(samm.model, model)
    joint_map.check_model(model)
    joint_map.check_model(build_mujoco_model(samm, PILLAR))  # a copy with obstacles: the same joints
    with pytest.raises(vlink.ModelMismatch, match="not the MuJoCo model"):
        joint_map.check_model(ur5_model)
    with pytest.raises(vlink.ModelMismatch, match="mujoco.MjModel"):
        joint_map.check_model(samm.model)


def test_build_mujoco_model_adds_static_obstacles_and_checks_its_input():
    samm = vlink.load_robot("samm")
    model = build_mujoco_model(vlink.attach_virtual_link(samm, "camera"), PILLAR)  # a Chain: its robot
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    geom = model.geom("obstacle:pillar")
    assert geom.type == mujoco.mjtGeom.mjGEOM_CYLINDER and geom.bodyid == 0  # static, of the world body
    np.testing.assert_allclose(data.geom_xpos[geom.id], PILLAR[0].position, atol=1e-12)
    np.testing.assert_allclose(data.geom_xmat[geom.id].reshape(3, 3), PILLAR[0].rotation, atol=1e-9)
    np.testing.assert_allclose(geom.size[:2], [0.12, 1.0])
    assert model.ngeom > 1 and not any(model.geom_group[g] == 1 for g in range(model.ngeom))  # no visuals
    with pytest.raises(vlink.InvalidInput, match="geometry"):
        build_mujoco_model(samm, geometry="meshes")
    with pytest.raises(vlink.InvalidInput, match="robot"):
        build_mujoco_model("samm")
    with pytest.raises(vlink.InvalidInput, match="world"):
        build_mujoco_model(samm, ["pillar"])
