"""Any robot a user brings (issue 17, the robot part): the camera's own body, the scenario keys
robot.collision, robot.line_of_sight_exclude and robot.camera_offset, the start-of-run warning,
and a UR5, a Panda and a TIAGo keeping a target in view past an obstacle under every method.

The robot runs are short (4 simulated seconds at 50 Hz) and kept here rather than bundled:
their poses were chosen for these tests (the camera looking at the target's path), not as
examples of what to write.
"""

from __future__ import annotations

import functools
import warnings

import vlink.mujoco  # noqa: F401, I001 - first: it sets MUJOCO_GL before mujoco's first import (docs/mujoco.md)
import numpy as np
import pinocchio as pin
import pytest

import vlink
from vlink.app.metrics import compute_metrics
from vlink.geometry.camera_body import SelfOcclusionWarning
from vlink.geometry.distance_query import DistanceQuery
from vlink.scenario.build import build
from vlink.scenario.dump import dumps_scenario
from vlink.scenario.load import loads_scenario

METHODS = ("paper", "priority", "hqp")
FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]

# A UR5 on the omni base looking along +x from tool0 at (0.5, 0, 0.5); the target passes behind a ball.
UR5 = """name = "ur5-wrist-visibility"
description = "A UR5 on an omni base, camera at tool0, keeps a target in view as it passes behind a ball."
dt = 0.02
duration = 4.0

[robot]
model = "ur5"
mobile_base = "omni"
camera = "tool0"
q0 = [0.0, 0.0, 0.0, -0.2644, -1.5252, 1.3174, 0.2078, 1.3064, -3.1416]

[virtual_link]
fov = [60.0, 45.0]
depth_range = [0.3, 3.0]

[target]
trajectory = "linear"
start = [2.0, -0.6, 0.5]
velocity = [0.0, 0.3, 0.0]

[[obstacles]]
shape = "sphere"
radius = 0.1
position = [1.25, 0.0, 0.5]
name = "ball"

[[tasks]]
type = "closure"
[[tasks]]
type = "visibility"
influence = 0.3
safety = 0.05
[[tasks]]
type = "tracking"
range_goal = 1.5

[output]
plots = false
"""
# A Panda on the omni base, fingers locked, looking 30 deg down from panda_hand_tcp at (0.5, 0, 0.6).
PANDA = """name = "panda-hand-visibility"
description = "A Panda on an omni base, camera at the hand, fingers locked, keeps a target in view as it passes behind a ball."
dt = 0.02
duration = 4.0

[robot]
model = "panda"
locked_joints = ["panda_finger_joint1", "panda_finger_joint2"]
mobile_base = "omni"
camera = "panda_hand_tcp"
q0 = [0.0, 0.0, 0.0, -0.3427, -0.6546, 0.3132, -2.4046, 0.53, 2.7955, 1.9708]

[virtual_link]
fov = [60.0, 45.0]
depth_range = [0.3, 3.0]

[target]
trajectory = "linear"
start = [1.8, -0.5, -0.05]
velocity = [0.0, 0.3, 0.0]

[[obstacles]]
shape = "sphere"
radius = 0.1
position = [1.15, 0.0, 0.275]
name = "ball"

[[tasks]]
type = "closure"
[[tasks]]
type = "visibility"
influence = 0.3
safety = 0.05
[[tasks]]
type = "tracking"
range_goal = 1.5

[output]
plots = false
"""
# TIAGo on its own base (torso, arm, head; the wheels do not move the camera), camera on its
# head: tracking centres the target (pan, tilt) and the torso lifts the line of sight over the ball.
TIAGO = """name = "tiago-head-visibility"
description = "TIAGo, camera on its head, raises its torso to see a target over a ball."
dt = 0.02
duration = 4.0

[robot]
model = "tiago_no_hand"
camera = "xtion_rgb_optical_frame"
collision = "convex"
q0 = [0.15, 0.2, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0]

[virtual_link]
fov = [58.0, 45.0]
depth_range = [0.4, 4.0]

[target]
trajectory = "linear"
start = [2.2, -0.4, 1.0]
velocity = [0.0, 0.2, 0.0]

[[obstacles]]
shape = "sphere"
radius = 0.06
position = [0.91, 0.015, 1.117]
name = "ball"

[[tasks]]
type = "closure"
[[tasks]]
type = "visibility"
influence = 0.2
safety = 0.04
[[tasks]]
type = "tracking"
range_goal = 2.0
select = ["pan", "tilt"]

[output]
plots = false
"""
SCENARIOS = {"ur5": UR5, "panda": PANDA, "tiago": TIAGO}


def without_visibility(text: str) -> str:
    """The same scenario, tracking only."""
    parts = text.split("[[tasks]]")
    return "[[tasks]]".join(part for part in parts if 'type = "visibility"' not in part)


@functools.cache
def run(robot: str, method: str, visibility: bool = True) -> dict:
    text = SCENARIOS[robot] if visibility else without_visibility(SCENARIOS[robot])
    with warnings.catch_warnings():
        warnings.simplefilter("error", SelfOcclusionWarning)  # none of these starts self-occluded
        built = build(loads_scenario(text), method)
    log = built.simulation.run()
    return compute_metrics(log, built.scenario.name, method)


# -- the camera's own body -----------------------------------------------------------------------


@functools.cache
def chain_of(name: str, camera: str, mobile_base: str = "none", offset: tuple | None = None):
    locked = FINGERS if name == "panda" else None
    robot = vlink.load_robot(name, mobile_base=mobile_base, locked_joints=locked)
    return vlink.attach_virtual_link(robot, camera, camera_offset=offset)


def test_ur5_wrist_capsule_that_holds_tool0_is_the_cameras_body():
    chain = chain_of("ur5", "tool0", "omni")
    capsules = DistanceQuery(chain, None, collision="capsules")
    # tool0 lies inside wrist_2_link's bounding capsule, on wrist_3's axis: in every pose.
    assert capsules.line_of_sight_excluded() == ["wrist_2_link", "wrist_3_link", "ee_link"]
    assert "wrist_2_link_0" not in capsules.occluders()
    # The convex hulls keep tool0 outside wrist_2_link: it stays a possible occluder.
    convex = DistanceQuery(chain, None, collision="convex")
    assert convex.line_of_sight_excluded() == ["wrist_3_link", "ee_link"]
    assert "wrist_2_link_0" in convex.occluders()
    # In many poses, the line of sight is clear of the robot (it was blocked in every one before).
    rng = np.random.default_rng(3)
    model = chain.robot.model
    clear = 0
    for _ in range(20):
        q = rng.uniform(np.maximum(model.lowerPositionLimit, -3.0), np.minimum(model.upperPositionLimit, 3.0))
        camera = chain.camera_pose(q)
        target = camera.translation + camera.rotation @ np.array([0.0, 0.0, 1.0])
        capsules.place(chain.configuration(q, target))
        clear += not capsules.is_occluded(0)
    assert clear >= 10


def test_a_link_that_touches_the_camera_only_in_some_poses_stays_an_occluder():
    # Panda at q = 0 holds its hand against link 5; the path joints 6 and 7 move the
    # TCP relative to link 5, so it is no part of the camera's body.
    chain = chain_of("panda", "panda_hand_tcp", "omni")
    query = DistanceQuery(chain, None)
    assert "panda_link5" not in query.line_of_sight_excluded()
    assert "panda_link5_0" in query.occluders()
    assert query.line_of_sight_excluded() == ["panda_link7", "panda_hand", "panda_leftfinger", "panda_rightfinger"]
    tiago = DistanceQuery(chain_of("tiago_no_hand", "xtion_rgb_optical_frame"), None)
    assert tiago.line_of_sight_excluded() == ["head_2_link"]


def test_exclude_adds_names_and_a_camera_offset_moves_the_origin():
    chain = chain_of("ur5", "tool0", "omni")
    query = DistanceQuery(chain, None, exclude=["forearm_link", "wrist_1_link_0"])
    assert query.line_of_sight_excluded() == ["forearm_link", "wrist_1_link", "wrist_2_link", "wrist_3_link",
                                              "ee_link"]
    with pytest.raises(vlink.NameNotFound, match="wrist_2_link"):
        DistanceQuery(chain, None, exclude=["wrist_9_link"])
    # 15 cm out along tool0's axis, the camera leaves wrist_2_link's capsule.
    offset = chain_of("ur5", "tool0", "omni", (0.0, 0.0, 0.15, 0.0, 0.0, 0.0))
    assert "wrist_2_link" not in DistanceQuery(offset, None).line_of_sight_excluded()


# -- robot.camera_offset -------------------------------------------------------------------------


def test_camera_offset_is_a_fixed_frame_of_the_chain():
    values = (0.02, -0.03, 0.05, 0.1, -0.2, 0.3)
    plain, chain = chain_of("ur5", "tool0", "omni"), chain_of("ur5", "tool0", "omni", values)
    link = chain.links[0]
    assert (link.camera_frame, link.mount_frame) == ("target_camera", "tool0")
    offset = pin.SE3(pin.rpy.rpyToMatrix(*values[3:]), np.array(values[:3]))
    q_robot = np.array([0.1, -0.2, 0.3, -0.26, -1.5, 1.3, 0.2, 1.3, -3.0])
    expected = plain.camera_pose(q_robot) * offset
    np.testing.assert_allclose(chain.camera_pose(q_robot).homogeneous, expected.homogeneous, atol=1e-12)
    data = chain.model.createData()
    q = chain.configuration(q_robot, [1.5, 0.2, 0.6])
    pin.framesForwardKinematics(chain.model, data, q)
    np.testing.assert_allclose(data.oMf[link.camera_frame_id].homogeneous, expected.homogeneous, atol=1e-12)
    np.testing.assert_allclose(chain.target_position(q), [1.5, 0.2, 0.6], atol=1e-12)
    # eq. (3) through the offset frame, against central differences.
    jacobian = chain.target_jacobian(q)
    numeric = np.zeros_like(jacobian)
    for i in range(chain.model.nv):
        step = np.zeros(chain.model.nv)
        step[i] = 1e-6
        numeric[:, i] = (chain.target_position(pin.integrate(chain.model, q, step))
                         - chain.target_position(pin.integrate(chain.model, q, -step))) / 2e-6
    np.testing.assert_allclose(jacobian, numeric, atol=1e-7)
    with pytest.raises(vlink.InvalidInput, match="camera_offset"):
        vlink.attach_virtual_link(chain.robot, "tool0", camera_offset=[0.0, 0.1])


def test_the_mujoco_camera_follows_the_offset():
    from vlink.mujoco import MujocoScene
    from vlink.mujoco.scene import MUJOCO_FROM_OPTICAL

    chain = chain_of("ur5", "tool0", "omni", (0.0, 0.04, 0.03, 0.2, 0.0, -0.1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # the UR5's .dae visuals fall back to collision meshes
        scene = MujocoScene(chain, None)
    q = np.array([0.3, 0.1, 0.5, -0.26, -1.5, 1.3, 0.2, 1.3, -3.0])
    scene.set_robot(q)
    camera = chain.camera_pose(q)
    np.testing.assert_allclose(scene.data.cam_xpos[scene.camera_ids[0]], camera.translation, atol=1e-9)
    np.testing.assert_allclose(scene.data.cam_xmat[scene.camera_ids[0]].reshape(3, 3),
                               camera.rotation @ MUJOCO_FROM_OPTICAL, atol=1e-9)


# -- scenario keys -------------------------------------------------------------------------------


def test_scenario_keys_reach_the_chain_and_the_engines():
    text = UR5.replace('camera = "tool0"', 'camera = "tool0"\ncollision = "convex"\n'
                       'line_of_sight_exclude = ["forearm_link"]\ncamera_offset = [0.0, 0.0, 0.02, 0.0, 0.0, 0.0]')
    scenario = loads_scenario(text)
    assert scenario.robot.collision == "convex"
    assert scenario.robot.line_of_sight_exclude == ("forearm_link",)
    built = build(scenario, "hqp")
    assert built.chain.links[0].camera_frame == "target_camera"
    assert built.controller.state.distances is built.simulation.truth  # one engine for both
    for engine in (built.controller.state.distances, built.simulation.truth):
        assert engine.collision == "convex" and engine.exclude == ("forearm_link",)
    assert built.line_of_sight_excluded == {"target": ["forearm_link", "wrist_3_link", "ee_link"]}
    again = loads_scenario(dumps_scenario(scenario))
    assert again.robot == scenario.robot


@pytest.mark.parametrize("line, key, words", [
    ('line_of_sight_exclude = ["wrist_9_link"]', "robot.line_of_sight_exclude", "wrist_2_link"),
    ('line_of_sight_exclude = "wrist_2_link"', "robot.line_of_sight_exclude", "ee_link"),
    ('collision = "mesh"', "robot.collision", "convex"),
    ('camera_offset = [0.0, 0.0, 0.1]', "robot.camera_offset", "6"),
    ('camera_offset = [0.0, 0.0, 1e9, 0.0, 0.0, 0.0]', "robot.camera_offset", "magnitude"),
])
def test_bad_robot_keys_name_the_key_and_what_is_allowed(line, key, words):
    with pytest.raises(vlink.ScenarioError) as caught:
        loads_scenario(UR5.replace('camera = "tool0"', f'camera = "tool0"\n{line}'))
    assert caught.value.key == key and words in str(caught.value)


def test_a_target_hidden_by_the_robot_at_the_start_is_a_warning_naming_the_link():
    # The user's UR5 of issue 17 at its neutral pose: the folded arm hides the target.
    text = UR5.replace("q0 = [0.0, 0.0, 0.0, -0.2644, -1.5252, 1.3174, 0.2078, 1.3064, -3.1416]\n", "")
    text = text.replace("start = [2.0, -0.6, 0.5]", "start = [1.0, -0.5, 0.5]")
    with pytest.warns(SelfOcclusionWarning, match="forearm_link") as caught:
        build(loads_scenario(text), "hqp")
    assert "robot.line_of_sight_exclude" in str(caught[0].message)


def test_a_run_lists_what_its_line_of_sight_leaves_out(tmp_path):
    scenario = loads_scenario(UR5).with_overrides(duration=0.1)
    result = vlink.run_scenario(scenario, out=tmp_path / "run", plots=False)
    assert result.metrics["line_of_sight_excluded"] == {"target": ["wrist_2_link", "wrist_3_link", "ee_link"]}
    assert '"line_of_sight_excluded"' in (tmp_path / "run" / "metrics.json").read_text()


# -- issue 17, must show: three robots, an obstacle, every method --------------------------------


@pytest.mark.parametrize("robot", list(SCENARIOS))
@pytest.mark.parametrize("method", METHODS)
def test_with_visibility_the_target_is_seen_on_every_step(robot, method, record_property):
    metrics = run(robot, method)
    record_property("max_joint_limit_violation", metrics["max_joint_limit_violation"])
    print(f"{robot} {method}: visible {metrics['visible_fraction']}, collisions {metrics['collisions']}, "
          f"max_joint_limit_violation {metrics['max_joint_limit_violation']:.4g}")
    assert metrics["visible_fraction"] == 1.0
    assert metrics["occluded_steps"] == 0 and metrics["self_occluded_steps"] == 0
    assert metrics["min_los_clearance"] > 0.0
    assert metrics["collisions"] == 0
    # hqp's hard bounds, and the saturation in the null space of paper and priority
    assert metrics["max_joint_limit_violation"] <= 1e-9


@pytest.mark.parametrize("robot", list(SCENARIOS))
def test_tracking_only_loses_the_target_behind_the_obstacle(robot):
    metrics = run(robot, "hqp", visibility=False)
    assert metrics["visible_fraction"] < 0.9
    assert metrics["occluded_steps"] > 0 and metrics["self_occluded_steps"] == 0
    assert metrics["min_los_clearance"] < 0.0
    assert metrics["collisions"] == 0


# -- many close pairs pushing against each other (issue 17, item 6c) ---------------------------
# A UR5 on a fixed base, camera at tool0, between two pillars: up to 9 robot pairs and 3
# line-of-sight pairs inside their influence distance at once, in one level of the priority
# law, with singular values down to ~1e-3 of the level's own scale.
PILLARS = """name = "ur5-between-pillars"
dt = 0.02
duration = 3.0

[robot]
model = "ur5"
mobile_base = "none"
camera = "tool0"
q0 = [0.0, -1.2, 1.6, -0.4, 1.5708, 0.0]

[virtual_link]
fov = [60.0, 45.0]
depth_range = [0.3, 3.0]

[target]
trajectory = "linear"
start = [1.7, -0.4, 0.6]
velocity = [0.0, 0.2, 0.0]

[[obstacles]]
name = "left"
shape = "cylinder"
radius = 0.06
length = 1.2
position = [0.45, 0.28, 0.6]

[[obstacles]]
name = "right"
shape = "cylinder"
radius = 0.06
length = 1.2
position = [0.45, -0.28, 0.6]

[[tasks]]
type = "closure"
[[tasks]]
type = "visibility"
influence = 0.3
safety = 0.05
[[tasks]]
type = "obstacle_avoidance"
level = 1
influence = 0.3
safety = 0.05
[[tasks]]
type = "tracking"
range_goal = 1.3

[output]
plots = false
"""


def pillars_run(**solver: float) -> tuple[dict, np.ndarray, list[str]]:
    scenario = loads_scenario(PILLARS).with_overrides({f"solver.{key}": value for key, value in solver.items()})
    built = build(scenario, "priority")
    log = built.simulation.run()
    raw = np.abs(np.asarray(log["phi_dot"], dtype=float)[:, :6]).max(axis=1)  # before the uniform scaling
    return compute_metrics(log, built.scenario.name, "priority"), raw, [str(s) for s in log["status"]]


def test_a_run_damps_an_ill_conditioned_level_instead_of_scaling_the_robot_to_a_crawl():
    """The scenario default (singular-value-dependent damping, 0.2 / 0.2) keeps the commands
    within the velocity limits on its own; the exact law asks tens of rad/s of the same scene,
    and every one of its commands is scaled down to a few percent."""
    metrics, raw, status = pillars_run()
    assert not any("+scaled" in s for s in status)
    assert np.median(raw) < 1.0  # [rad/s]
    assert metrics["visible_fraction"] == 1.0 and metrics["collisions"] == 0
    assert metrics["min_robot_clearance"] > 0.05 - 1e-3  # the obstacle avoidance's safety distance

    exact, raw_exact, status_exact = pillars_run(damping=0.0)
    assert np.median(raw_exact) > 10.0  # the scene is what the test says: ill-conditioned
    assert sum("+scaled" in s for s in status_exact) > 0.9 * len(status_exact)


# -- a robot that starts inside an obstacle (issue 17, item 6b) -----------------------------------
def test_a_link_inside_an_obstacle_at_the_start_is_a_warning_that_says_it_cannot_leave():
    from vlink.geometry.contacts import ContactAtStartWarning

    text = PILLARS.replace('position = [0.45, 0.28, 0.6]', 'position = [0.0, 0.0, 0.05]').replace(
        'shape = "cylinder"\nradius = 0.06\nlength = 1.2\nposition = [0.0, 0.0, 0.05]',
        'shape = "sphere"\nradius = 0.15\nposition = [0.0, 0.0, 0.05]')
    assert 'radius = 0.15' in text
    with pytest.warns(ContactAtStartWarning) as caught:
        build(loads_scenario(text), "hqp")
    message = str(caught[0].message)
    assert "'left'" in message and "base_link" in message and "no joint moves it" in message
    assert "cannot be met" in message
    # The scene of the other tests starts clear: no warning.
    with warnings.catch_warnings():
        warnings.simplefilter("error", ContactAtStartWarning)
        build(loads_scenario(PILLARS), "hqp")


def test_a_bearing_held_at_the_edge_of_the_field_of_view_keeps_the_target_in_it():
    """A light damping leaves the tracking task weak in the pillars scene, so the saturation
    holds the bearing at the edge of the field of view on most steps; its bound stops 1 % of the
    range inside the edge (vlink.control.controller.VIRTUAL_LIMIT_MARGIN), so the next
    measurement, where the bearing moved with the robot to first order only, is still in view."""
    metrics, _, status = pillars_run(damping=0.05, damping_threshold=0.05)
    assert sum("saturated" in s for s in status) > len(status) / 2  # the edge is reached and held
    assert metrics["visible_fraction"] == 1.0 and metrics["in_view_fraction"] == 1.0
    # (Without the margin the same run had the target in view on 28 % of its steps.)


def test_the_pseudo_joint_bounds_stop_short_of_the_field_of_view():
    from vlink.control.controller import VIRTUAL_LIMIT_MARGIN

    built = build(loads_scenario(PILLARS), "hqp")
    controller, chain = built.controller, built.chain
    link = chain.links[0]
    q = chain.configuration(loads_scenario(PILLARS).robot.q0, [1.7, -0.4, 0.6])
    lower, upper = controller.bounds(q)
    model = chain.model
    for v, qi in zip(link.v_indices, link.q_indices):
        low, high = model.lowerPositionLimit[qi], model.upperPositionLimit[qi]
        inset = VIRTUAL_LIMIT_MARGIN * (high - low)
        dt = controller.dt
        assert upper[v] == pytest.approx(max((high - inset - q[qi]) / dt, 0.0), rel=1e-12)
        assert lower[v] == pytest.approx(min((low + inset - q[qi]) / dt, 0.0), rel=1e-12)
