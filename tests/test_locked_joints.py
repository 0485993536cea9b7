"""Locked joints: a gripper's fingers (or a head, a torso lift) held fixed and removed from
the model, by load_robot and by a scenario's robot.locked_joints."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import vlink
import vlink.scenario as vs

FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]


@pytest.fixture(scope="module")
def panda():
    return vlink.load_robot("panda", mobile_base="omni")


def test_locked_joints_leave_the_model_and_frames_stay_where_the_value_puts_them(panda):
    locked = vlink.load_robot("panda", mobile_base="omni", locked_joints={FINGERS[0]: 0.03, FINGERS[1]: 0.01})
    assert locked.model.nq == panda.model.nq - 2 and locked.model.nv == panda.model.nv - 2
    assert set(locked.locked_joints) == set(FINGERS)
    assert not set(FINGERS) & {str(name) for name in locked.model.names}
    # the same arm pose gives the same hand and finger placements
    pin.seed(3)
    q_full = pin.randomConfiguration(panda.model)
    q_full[[panda.model.joints[panda.model.getJointId(n)].idx_q for n in FINGERS]] = [0.03, 0.01]
    kept = [panda.model.joints[panda.model.getJointId(locked.model.names[j])].idx_q
            for j in range(1, locked.model.njoints)]
    q_reduced = q_full[kept]
    for frame in ("panda_hand", "panda_leftfinger", "panda_rightfinger"):
        full_data, reduced_data = panda.model.createData(), locked.model.createData()
        pin.framesForwardKinematics(panda.model, full_data, q_full)
        pin.framesForwardKinematics(locked.model, reduced_data, q_reduced)
        expected = full_data.oMf[panda.model.getFrameId(frame)]
        got = reduced_data.oMf[locked.model.getFrameId(frame)]
        assert np.allclose(expected.homogeneous, got.homogeneous, atol=1e-12), frame
    # geometry is kept (the fingers' collision shapes ride on the hand)
    assert len(locked.collision_model.geometryObjects) == len(panda.collision_model.geometryObjects)


def test_a_locked_name_without_a_value_is_held_at_its_neutral_value_inside_the_limits(panda):
    locked = vlink.load_robot("panda", locked_joints=FINGERS)
    for name in FINGERS:
        joint = panda.model.joints[panda.model.getJointId(name)]
        low, high = panda.model.lowerPositionLimit[joint.idx_q], panda.model.upperPositionLimit[joint.idx_q]
        assert low <= locked.locked_joints[name] <= high


def test_bad_locked_joints_are_typed_errors_that_list_the_joints():
    with pytest.raises(vlink.NameNotFound) as caught:
        vlink.load_robot("panda", locked_joints=["panda_finger"])
    assert "panda_finger_joint1" in str(caught.value) and "did you mean" in str(caught.value)
    with pytest.raises(vlink.InvalidInput, match=r"limits \[0, 0.04\]"):
        vlink.load_robot("panda", locked_joints={FINGERS[0]: 1.0})
    with pytest.raises(vlink.InvalidInput):
        vlink.load_robot("panda", locked_joints="panda_finger_joint1")


def samm_text(lock: str) -> str:
    text = vlink.bundled_scenarios()["samm-visibility"].read_text()
    return text.replace('mobile_base = "none"', 'mobile_base = "none"\n' + lock)


def test_a_scenario_locks_joints_with_q0_of_the_whole_robot_or_of_the_joints_that_move():
    whole = vs.loads_scenario(samm_text('locked_joints = ["puma_joint6"]'))
    assert whole.robot.locked_joints == {"puma_joint6": -1.570796}  # its value in q0
    assert len(whole.robot.q0) == 8
    moving = vs.loads_scenario(samm_text("locked_joints = {puma_joint6 = -1.0}").replace(", -1.570796]", "]"))
    assert moving.robot.locked_joints == {"puma_joint6": -1.0} and len(moving.robot.q0) == 8
    again = vs.loads_scenario(vs.dumps_scenario(whole))  # the dump says the values
    assert again.robot.locked_joints == whole.robot.locked_joints
    built = vlink.build(whole.with_overrides(duration=0.2))
    assert built.robot.model.nq == 8
    log = built.simulation.run()
    assert log["q_robot"].shape == (20, 8) and np.all(np.isfinite(log["command"]))


def test_a_scenario_with_an_unknown_locked_joint_names_the_key():
    with pytest.raises(vlink.ScenarioError) as caught:
        vs.loads_scenario(samm_text('locked_joints = ["gripper"]'))
    assert caught.value.key == "robot.locked_joints" and "puma_joint6" in str(caught.value)
