"""Loading robots: bundled, example-robot-data, URDF paths, the omni base, bad input."""

from __future__ import annotations

from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest

import vlink
from conftest import cached_robot


def test_bundled_names_are_the_urdf_files():
    names = vlink.bundled_robot_names()
    assert "planar3" in names and "samm" in names
    folder = Path(vlink.__file__).parent / "urdf"
    assert sorted(p.stem for p in folder.glob("*.urdf")) == names


def test_planar3_is_the_robot_of_eq1(planar3):
    model = planar3.model
    assert [model.names[i] for i in range(1, model.njoints)] == ["x_b", "phi1", "phi2"]
    assert model.nq == model.nv == 3
    assert "camera" in planar3.frames
    shapes = {g.name: type(g.geometry) for g in planar3.collision_model.geometryObjects}
    assert shapes == {"base_0": coal.Box, "link1_0": coal.Capsule, "link2_0": coal.Capsule}
    assert np.all(model.velocityLimit > 0)


def test_planar3_capsules_span_their_links(planar3):
    data = planar3.model.createData()
    geometry_data = planar3.collision_model.createData()
    q = np.array([0.0, 0.0, 0.0])
    pin.framesForwardKinematics(planar3.model, data, q)
    pin.updateGeometryPlacements(planar3.model, data, planar3.collision_model, geometry_data)
    for name, start, length in (("link1_0", 0.0, 0.5), ("link2_0", 0.5, 0.4)):
        index = planar3.collision_model.getGeometryId(name)
        capsule = planar3.collision_model.geometryObjects[index].geometry
        placement = geometry_data.oMg[index]
        axis = placement.rotation[:, 2]
        ends = sorted([placement.translation[0] - capsule.halfLength * abs(axis[0]),
                       placement.translation[0] + capsule.halfLength * abs(axis[0])])
        assert np.allclose(ends, [start, start + length], atol=1e-12)
        assert capsule.radius == pytest.approx(0.04)


@pytest.mark.parametrize("name", ["ur5", "panda", "tiago_no_hand"])
def test_example_robot_data_names_load(name):
    robot = cached_robot(name)
    assert robot.model.nq > 0 and robot.collision_model.ngeoms > 0 and robot.visual_model.ngeoms > 0


@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_omni_base_makes_a_mobile_manipulator(name):
    arm = cached_robot(name)
    mobile = cached_robot(name, "omni")
    model = mobile.model
    assert model.nq == arm.model.nq + 3 and model.nv == arm.model.nv + 3
    assert [model.names[i] for i in (1, 2, 3)] == ["base_x", "base_y", "base_yaw"]
    assert mobile.collision_model.ngeoms == arm.collision_model.ngeoms
    # every visual of the arm, plus the body the viewers draw for the base (visual only)
    assert mobile.visual_model.ngeoms == arm.visual_model.ngeoms + 1
    assert mobile.visual_model.geometryObjects[mobile.visual_model.ngeoms - 1].name == "mobile_base_body"
    # The base moves every frame of the arm rigidly: frame poses equal base pose * arm pose.
    rng = np.random.default_rng(3)
    data_arm, data_mobile = arm.model.createData(), model.createData()
    pin.seed(3)  # Pinocchio's own generator (randomConfiguration)
    q_arm = pin.randomConfiguration(arm.model)
    x, y, yaw = rng.uniform(-1, 1, 3)
    pin.framesForwardKinematics(arm.model, data_arm, q_arm)
    pin.framesForwardKinematics(model, data_mobile, np.concatenate([[x, y, yaw], q_arm]))
    base = pin.SE3(pin.utils.rpyToMatrix(0.0, 0.0, yaw), np.array([x, y, 0.0]))
    for frame in arm.model.frames[1:]:
        expected = base * data_arm.oMf[arm.model.getFrameId(frame.name)]
        got = data_mobile.oMf[model.getFrameId(frame.name)]
        assert np.allclose(expected.homogeneous, got.homogeneous, atol=1e-12), frame.name


def test_urdf_path_loads(tmp_path):
    robot = vlink.load_robot(str(Path(vlink.__file__).parent / "urdf" / "planar3.urdf"))
    assert robot.name == "planar3" and robot.model.nq == 3


def test_unknown_robot_lists_the_names():
    with pytest.raises(vlink.RobotNotFound) as error:
        vlink.load_robot("no_such_robot")
    assert "no_such_robot" in str(error.value)
    assert "planar3" in error.value.available and "ur5" in error.value.available
    assert "samm" in str(error.value)


def test_missing_urdf_file(tmp_path):
    with pytest.raises(vlink.ModelFileError, match="no such file"):
        vlink.load_robot(tmp_path / "absent.urdf")


def test_urdf_that_does_not_parse(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'>")
    with pytest.raises(vlink.ModelFileError, match="bad.urdf"):
        vlink.load_robot(bad)


def test_urdf_with_missing_mesh(tmp_path):
    bad = tmp_path / "mesh.urdf"
    bad.write_text(
        "<robot name='m'><link name='a'><collision><geometry><mesh filename='nowhere/absent.stl'/>"
        "</geometry></collision></link></robot>"
    )
    with pytest.raises(vlink.ModelFileError, match="mesh.urdf"):
        vlink.load_robot(bad)


def test_bad_mobile_base():
    with pytest.raises(vlink.InvalidInput, match="mobile_base.*'wheels'.*omni"):
        vlink.load_robot("planar3", mobile_base="wheels")


def test_omni_base_refused_on_a_floating_robot():
    with pytest.raises(vlink.InvalidInput, match="FreeFlyer"):
        vlink.load_robot("go1", mobile_base="omni")


def test_unknown_frame_lists_frames(planar3):
    with pytest.raises(vlink.FrameNotFound) as error:
        planar3.frame_id("nose")
    assert "camera" in error.value.available and "nose" in str(error.value)
