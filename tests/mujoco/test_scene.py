"""The MuJoCo scene against Pinocchio, without rendering: joint map by name, poses to 1e-9."""

from __future__ import annotations

import functools
import warnings

import vlink.mujoco  # noqa: F401, I001 - first: it sets MUJOCO_GL before mujoco's first import (docs/mujoco.md)
import mujoco
import numpy as np
import pinocchio as pin
import pytest

import vlink
from vlink.mujoco import JointMap, JointNotFound, MujocoScene
from vlink.mujoco.scene import MUJOCO_FROM_OPTICAL, OPTICAL_FROM_PLANAR

ROBOTS = {  # name: (mobile_base, camera frame)
    "samm": (None, "camera"),
    "planar3": (None, "camera"),
    "ur5": ("omni", "tool0"),
    "panda": ("omni", "panda_hand"),
}


@functools.lru_cache(maxsize=None)
def scene_of(name: str) -> MujocoScene:
    base, camera = ROBOTS[name]
    robot = vlink.load_robot(name, mobile_base=base)
    chain = vlink.attach_virtual_link(robot, camera, kind="planar" if name == "planar3" else "spatial")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # example-robot-data's DAE visuals fall back (tested below)
        return MujocoScene(chain)


def random_configurations(robot: vlink.Robot, count: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    low = np.maximum(robot.model.lowerPositionLimit, -2.0)
    high = np.minimum(robot.model.upperPositionLimit, 2.0)
    return [rng.uniform(low, high) for _ in range(count)]


@pytest.mark.parametrize("name", ["samm", "ur5", "panda"])
def test_joints_are_mapped_by_name(name):
    scene = scene_of(name)
    model = scene.robot.model
    names = [model.names[i] for i in range(1, model.njoints)]
    assert list(scene.joint_map.names) == names
    if ROBOTS[name][0] == "omni":
        assert names[:3] == ["base_x", "base_y", "base_yaw"]
    for pair in scene.joint_map.pairs:
        assert scene.model.joint(pair.mujoco_id).name == pair.name
        assert pair.q_index == model.joints[model.getJointId(pair.name)].idx_q
        assert scene.model.jnt_qposadr[pair.mujoco_id] == pair.qpos_address
        assert scene.model.jnt_dofadr[pair.mujoco_id] == pair.dof_address
    assert scene.model.neq == 0  # panda's mimic finger: independent, as in Pinocchio


@pytest.mark.parametrize("name", list(ROBOTS))
def test_camera_and_every_link_pose_agree_with_pinocchio(name):
    scene = scene_of(name)
    robot, model, data = scene.robot, scene.model, scene.data
    pin_data = robot.model.createData()
    link = scene.chain.links[0]
    optical = OPTICAL_FROM_PLANAR if link.kind == "planar" else np.eye(3)
    camera_id = scene.camera_ids[0]
    compared = 0
    for q in random_configurations(robot, 5, seed=7):
        scene.set_robot(q)
        np.testing.assert_allclose(scene.robot_q(), q, atol=1e-12)
        pin.framesForwardKinematics(robot.model, pin_data, q)
        camera = pin_data.oMf[robot.frame_id(link.camera_frame)]
        np.testing.assert_allclose(data.cam_xpos[camera_id], camera.translation, atol=1e-9)
        np.testing.assert_allclose(data.cam_xmat[camera_id].reshape(3, 3),
                                   camera.rotation @ optical @ MUJOCO_FROM_OPTICAL, atol=1e-9)
        for frame_id, frame in enumerate(robot.model.frames):
            # MuJoCo's "world" body is the ground; a Pinocchio frame of that name rides on an omni base.
            if frame.type != pin.FrameType.BODY or frame.name == "world":
                continue
            body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, frame.name)
            assert body >= 0, f"no MuJoCo body for link {frame.name!r}"
            np.testing.assert_allclose(data.xpos[body], pin_data.oMf[frame_id].translation, atol=1e-9)
            np.testing.assert_allclose(data.xmat[body].reshape(3, 3), pin_data.oMf[frame_id].rotation, atol=1e-9)
            compared += 1
    assert compared >= 5 * 4


def test_locked_joints_are_fixed_at_their_values_in_mujoco_too():
    """A robot with locked joints (the Panda's fingers, here at 0.03 m, not their neutral 0)
    builds a MuJoCo model with those joints fixed where Pinocchio's reduced model holds them:
    the same joints, and every link (the fingers included) at the same pose."""
    locked = {"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.01}
    robot = vlink.load_robot("panda", mobile_base="omni", locked_joints=locked)
    chain = vlink.attach_virtual_link(robot, "panda_hand_tcp")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the DAE visuals fall back (tested below)
        scene = MujocoScene(chain)
    assert not any("finger" in name for name in scene.joint_map.names)
    assert scene.model.nq == robot.model.nq
    pin_data = robot.model.createData()
    for q in random_configurations(robot, 3, seed=11):
        scene.set_robot(q)
        pin.framesForwardKinematics(robot.model, pin_data, q)
        for finger in ("panda_leftfinger", "panda_rightfinger", "panda_hand"):
            body = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_BODY, finger)
            frame = pin_data.oMf[robot.frame_id(finger)]
            np.testing.assert_allclose(scene.data.xpos[body], frame.translation, atol=1e-9)
            np.testing.assert_allclose(scene.data.xmat[body].reshape(3, 3), frame.rotation, atol=1e-9)


def test_undecodable_meshes_fall_back_with_a_warning():
    robot = vlink.load_robot("ur5")
    chain = vlink.attach_virtual_link(robot, "tool0")
    with pytest.warns(UserWarning, match="dae"):
        scene = MujocoScene(chain)
    assert scene.fallbacks and all("collision geometry" in line for line in scene.fallbacks)
    visual = [g for g in range(scene.model.ngeom) if scene.model.geom_group[g] == 1]
    assert visual and all(scene.model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH for g in visual)


def test_a_missing_joint_is_a_typed_error_naming_it():
    planar = vlink.load_robot("planar3")
    with pytest.raises(JointNotFound, match="x_b"):
        JointMap(planar.model, scene_of("samm").model)
    with pytest.raises(vlink.NameNotFound, match="extra_hinge"):  # and the reverse: a MuJoCo joint Pinocchio lacks
        JointMap(planar.model, _extra_joint_model(scene_of("planar3")))


def _extra_joint_model(_scene):
    """planar3's joints and one more."""
    return mujoco.MjModel.from_xml_string("""<mujoco><worldbody>
      <body><joint name="x_b" type="slide"/><geom size="0.1"/>
        <body><joint name="phi1"/><geom size="0.1"/>
          <body><joint name="phi2"/><geom size="0.1"/>
            <body><joint name="extra_hinge"/><geom size="0.1"/></body></body></body></body>
    </worldbody></mujoco>""")


CONTINUOUS_URDF = """<?xml version="1.0"?>
<robot name="wheel">
  <link name="world"/>
  <joint name="slide" type="prismatic">
    <parent link="world"/><child link="cart"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/>
  </joint>
  <link name="cart"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="spin" type="continuous">
    <parent link="cart"/><child link="rotor"/><origin xyz="0 0 0.5"/><axis xyz="0 0 1"/>
    <limit effort="10" velocity="5"/>
  </joint>
  <link name="rotor"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="to_eye" type="fixed"><parent link="rotor"/><child link="eye"/><origin xyz="0.2 0 0" rpy="0 1.5707963 0"/></joint>
  <link name="eye"/>
</robot>
"""


def test_continuous_joints_map_cos_sin_to_an_angle(tmp_path):
    path = tmp_path / "wheel.urdf"
    path.write_text(CONTINUOUS_URDF)
    robot = vlink.load_robot(str(path))
    assert (robot.nq, robot.nv) == (3, 2)
    scene = MujocoScene(vlink.attach_virtual_link(robot, "eye"))
    assert [pair.kind for pair in scene.joint_map.pairs] == ["prismatic", "continuous"]
    pin_data = robot.model.createData()
    for angle in (0.3, 2.9, -2.5):
        q = np.array([0.2, np.cos(angle), np.sin(angle)])
        scene.set_robot(q)
        assert scene.data.qpos[scene.joint_map.pairs[1].qpos_address] == pytest.approx(angle)
        np.testing.assert_allclose(scene.robot_q(), q, atol=1e-12)
        pin.framesForwardKinematics(robot.model, pin_data, q)
        np.testing.assert_allclose(scene.data.cam_xpos[scene.camera_ids[0]],
                                   pin_data.oMf[robot.frame_id("eye")].translation, atol=1e-9)


def test_appearing_and_moving_obstacles():
    robot = vlink.load_robot("planar3")
    chain = vlink.attach_virtual_link(robot, "camera", kind="planar")
    world = vlink.World([vlink.Sphere(0.1, position=(1.0, 0.0, 0.0), velocity=(0.0, 0.5, 0.0), name="ball"),
                         vlink.Box((0.2, 0.2, 0.2), position=(2.0, 0.0, 0.0), name="crate"),
                         vlink.Capsule(0.05, 0.3, position=(0.0, 2.0, 0.0)),
                         vlink.ConvexMesh(np.eye(3).tolist() + [[0.0, 0.0, 0.0]], position=(3.0, 0.0, 0.0))])
    scene = MujocoScene(chain, world, appear_times=[None, 1.5, None, None])
    scene.place(1.0, (1.0, 1.0, 0.0))
    scene.forward()
    assert not scene.obstacle_present("crate") and scene.obstacle_present("ball")
    np.testing.assert_allclose(scene.data.xpos[scene.model.body("obstacle:ball").id], [1.0, 0.5, 0.0])
    np.testing.assert_allclose(scene.target_position, [1.0, 1.0, 0.0])
    scene.place(2.0, (1.0, 1.0, 0.0))
    assert scene.obstacle_present("crate")
    with pytest.raises(vlink.InvalidInput, match="appear_times"):
        MujocoScene(chain, world, appear_times=[None])
    with pytest.raises(vlink.InvalidInput, match=r"appear_times\[1\]"):
        MujocoScene(chain, world, appear_times=[None, -1.0, None, None])


@pytest.mark.parametrize("kwargs, name", [
    ({"target_radius": 0.0}, "target_radius"),
    ({"target_radius": -0.05}, "target_radius"),
    ({"target_rgb": "red"}, "target_rgb"),
    ({"target_rgb": (1.0, 0.0)}, "target_rgb"),
    ({"target_rgb": (1.0, 0.0, 1.5)}, "target_rgb"),
    ({"target_rgb": (1.0, float("nan"), 0.0)}, "target_rgb"),
    ({"timestep": 0.0}, "timestep"),
])
def test_bad_scene_arguments_are_typed_errors(kwargs, name):
    chain = vlink.attach_virtual_link(vlink.load_robot("planar3"), "camera", kind="planar")
    with pytest.raises(vlink.InvalidInput) as error:
        MujocoScene(chain, **kwargs)
    assert error.value.name == name
