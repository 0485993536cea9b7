"""The bundled Samm URDF (docs/design.md section 5): joints, limits, DH kinematics, frames, shapes."""

from __future__ import annotations

from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest

URDF = Path(__file__).parents[1] / "src/vlink/urdf/samm.urdf"

FK_TOL = 1e-12  # flange / DH-frame pose against the independent numpy DH product
GEOM_TOL = 1e-12  # camera layout and shape dimensions
N_RANDOM = 50
SEED = 20240

# Corke's Puma560 standard DH table, d1 = 0.2 m (no pedestal), offsets 0.
DH_A = np.array([0.0, 0.4318, 0.0203, 0.0, 0.0, 0.0])
DH_D = np.array([0.2, 0.0, 0.15005, 0.4318, 0.0, 0.0])
DH_ALPHA = np.array([np.pi / 2, 0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, 0.0])
BASE_HEIGHT = 0.75
BASE_RADIUS = 0.31

JOINT_NAMES = ["base_x", "base_y", "base_yaw"] + [f"puma_joint{i}" for i in range(1, 7)]
JOINT_SHORTNAMES = ["JointModelPX", "JointModelPY", "JointModelRZ"] + ["JointModelRZ"] * 6
ARM_LIMITS_DEG = [(-160, 160), (-45, 225), (-225, 45), (-110, 170), (-100, 100), (-266, 266)]
LOWER = np.r_[-20.0, -20.0, -2 * np.pi, np.radians([lo for lo, _ in ARM_LIMITS_DEG])]
UPPER = np.r_[20.0, 20.0, 2 * np.pi, np.radians([hi for _, hi in ARM_LIMITS_DEG])]
VELOCITY = np.array([1.0, 1.0, 1.5, 2.0, 2.0, 2.0, 3.0, 3.0, 3.0])

CAMERA_OFFSET = 0.1  # camera origins along the flange z axis
BASELINE = 0.1

# Arm poses (rad) checked to keep the upper arm and forearm clear of the base.
COLLISION_FREE_ARM_POSES = {
    "zero": [0.0] * 6,
    "corke_qr_arm_up": [0, np.pi / 2, -np.pi / 2, 0, 0, 0],
    "corke_qn_nominal": [0, np.pi / 4, -np.pi, 0, np.pi / 4, 0],
    "ready_forward": [0, 0.8, -2.4, 0, 0.6, 0],
    "look_forward": list(np.radians([0, 70, -193, 0, 33, -90])),
}
# Full q of the "camera looks horizontally along world +x" start pose (base_y cancels
# the Puma's 0.15005 m shoulder offset so the camera is on the world x axis).
Q_LOOK_FORWARD = np.r_[0.0, 0.15005, 0.0, np.radians([0, 70, -193, 0, 33, -90])]


@pytest.fixture(scope="module")
def samm():
    model, collision, visual = pin.buildModelsFromUrdf(str(URDF))
    return model, collision, visual


def rot_z(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def trans(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = [x, y, z]
    return T


def dh(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """Standard DH: Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def dh_frames(q: np.ndarray) -> list[np.ndarray]:
    """World poses of DH frames 0..6 for q = (x, y, yaw, q1..q6)."""
    T = trans(q[0], q[1], 0.0) @ rot_z(q[2]) @ trans(0.0, 0.0, BASE_HEIGHT)
    frames = [T]
    for i in range(6):
        T = T @ dh(q[3 + i], DH_D[i], DH_A[i], DH_ALPHA[i])
        frames.append(T)
    return frames


def random_configurations(model, n: int = N_RANDOM) -> list[np.ndarray]:
    rng = np.random.default_rng(SEED)
    # the base range is +-20 m: sample it fully (translation precision stays ~1e-14)
    return [rng.uniform(model.lowerPositionLimit, model.upperPositionLimit) for _ in range(n)]


def frame_pose(model, data, name: str) -> pin.SE3:
    return data.oMf[model.getFrameId(name)]


def test_dimensions_and_joint_order(samm):
    model, _, _ = samm
    assert model.nq == 9 and model.nv == 9
    assert list(model.names)[1:] == JOINT_NAMES
    assert [j.shortname() for j in model.joints[1:]] == JOINT_SHORTNAMES
    # fixed-base chain rooted at `world`, one joint after the other
    assert [model.parents[i] for i in range(1, 10)] == list(range(0, 9))
    assert model.frames[model.getFrameId("world")].parentJoint == 0
    for name in ["base_link", "puma_base", "flange", "camera", "camera_left", "camera_right"] + [
        f"puma_link{i}" for i in range(1, 7)
    ]:
        assert model.existFrame(name), name


def test_position_and_velocity_limits(samm):
    model, _, _ = samm
    np.testing.assert_allclose(model.lowerPositionLimit, LOWER, rtol=0, atol=1e-15)
    np.testing.assert_allclose(model.upperPositionLimit, UPPER, rtol=0, atol=1e-15)
    np.testing.assert_allclose(model.velocityLimit, VELOCITY, rtol=0, atol=0)
    assert np.all(model.effortLimit > 0)


def test_flange_and_dh_frames_match_standard_dh(samm):
    model, _, _ = samm
    data = model.createData()
    for q in random_configurations(model):
        pin.framesForwardKinematics(model, data, q)
        expected = dh_frames(q)
        np.testing.assert_allclose(
            frame_pose(model, data, "flange").homogeneous, expected[6], rtol=0, atol=FK_TOL
        )
        np.testing.assert_allclose(
            frame_pose(model, data, "puma_base").homogeneous, expected[0], rtol=0, atol=FK_TOL
        )
        for i in range(1, 7):
            np.testing.assert_allclose(
                frame_pose(model, data, f"puma_link{i}").homogeneous,
                expected[i],
                rtol=0,
                atol=FK_TOL,
                err_msg=f"puma_link{i} is not DH frame {i}",
            )


def test_stereo_head_frames(samm):
    model, _, _ = samm
    data = model.createData()
    for q in random_configurations(model, 10):
        pin.framesForwardKinematics(model, data, q)
        flange = frame_pose(model, data, "flange")
        cam, left, right = (frame_pose(model, data, n) for n in ("camera", "camera_left", "camera_right"))
        for M in (cam, left, right):
            # optical axis = flange z; same axes as the camera frame
            np.testing.assert_allclose(M.rotation[:, 2], flange.rotation[:, 2], atol=GEOM_TOL)
            np.testing.assert_allclose(M.rotation, cam.rotation, atol=GEOM_TOL)
        np.testing.assert_allclose(
            cam.translation, flange.translation + CAMERA_OFFSET * flange.rotation[:, 2], atol=GEOM_TOL
        )
        np.testing.assert_allclose(cam.translation, 0.5 * (left.translation + right.translation), atol=GEOM_TOL)
        # baseline 0.1 m along the camera x axis, left at x = -0.05, right at x = +0.05
        np.testing.assert_allclose(cam.actInv(left.translation), [-BASELINE / 2, 0, 0], atol=GEOM_TOL)
        np.testing.assert_allclose(cam.actInv(right.translation), [BASELINE / 2, 0, 0], atol=GEOM_TOL)


def test_collision_shapes_are_primitives_and_base_is_the_cylinder(samm):
    model, collision, visual = samm
    primitives = (coal.Cylinder, coal.Sphere, coal.Box, coal.Capsule)
    assert collision.ngeoms > 0
    for g in list(collision.geometryObjects) + list(visual.geometryObjects):
        assert isinstance(g.geometry, primitives), (g.name, type(g.geometry))
    assert visual.ngeoms == collision.ngeoms

    base = [g for g in collision.geometryObjects if model.frames[g.parentFrame].name == "base_link"]
    assert len(base) == 1
    cyl = base[0].geometry
    assert isinstance(cyl, coal.Cylinder)
    assert abs(cyl.radius - BASE_RADIUS) < GEOM_TOL
    assert abs(2 * cyl.halfLength - BASE_HEIGHT) < GEOM_TOL
    # stands on the floor: axis along base z, centre at half height
    np.testing.assert_allclose(base[0].placement.homogeneous, trans(0, 0, BASE_HEIGHT / 2), atol=GEOM_TOL)

    # every Puma link and the head carry geometry
    owners = {model.frames[g.parentFrame].name for g in collision.geometryObjects}
    assert {f"puma_link{i}" for i in range(1, 7)} | {"stereo_head"} <= owners


def test_head_box_is_behind_the_cameras(samm):
    model, collision, _ = samm
    head = [g for g in collision.geometryObjects if model.frames[g.parentFrame].name == "stereo_head"]
    assert len(head) == 1 and isinstance(head[0].geometry, coal.Box)
    # stereo_head coincides with the flange; the box's front face is below the camera origins
    box_front = head[0].placement.translation[2] + head[0].geometry.halfSide[2]
    assert box_front < CAMERA_OFFSET


def _base_to_arm_distances(model, collision, q) -> dict[str, float]:
    data = model.createData()
    gdata = pin.GeometryData(collision)
    pin.updateGeometryPlacements(model, data, collision, gdata, q)
    objs = list(collision.geometryObjects)
    ib = next(i for i, g in enumerate(objs) if model.frames[g.parentFrame].name == "base_link")
    out = {}
    for i, g in enumerate(objs):
        if model.frames[g.parentFrame].name in ("puma_link2", "puma_link3"):
            out[g.name] = coal.distance(
                objs[ib].geometry,
                gdata.oMg[ib],
                g.geometry,
                gdata.oMg[i],
                coal.DistanceRequest(),
                coal.DistanceResult(),
            )
    return out


@pytest.mark.parametrize("pose", sorted(COLLISION_FREE_ARM_POSES))
def test_arm_clear_of_base(samm, pose):
    model, collision, _ = samm
    q = np.r_[0.0, 0.0, 0.0, COLLISION_FREE_ARM_POSES[pose]]
    assert np.all(q >= model.lowerPositionLimit) and np.all(q <= model.upperPositionLimit)
    dists = _base_to_arm_distances(model, collision, q)
    assert len(dists) >= 2
    assert min(dists.values()) > 0.05, dists


def test_base_collision_is_detected_when_arm_folds_down(samm):
    # sanity check of the distance set-up: upper arm pitched down, elbow folded -> hits the base
    model, collision, _ = samm
    q = np.r_[0.0, 0.0, 0.0, 0.0, -0.7, -2.4, 0.0, 0.0, 0.0]
    assert min(_base_to_arm_distances(model, collision, q).values()) < 0


def test_look_forward_start_pose(samm):
    """Start pose for scenarios: camera level, looking along world +x, at ~1.1 m height."""
    model, _, _ = samm
    data = model.createData()
    q = Q_LOOK_FORWARD
    assert np.all(q >= model.lowerPositionLimit) and np.all(q <= model.upperPositionLimit)
    pin.framesForwardKinematics(model, data, q)
    cam = frame_pose(model, data, "camera")
    # z forward (+x), x right (-y), y down (-z)
    np.testing.assert_allclose(cam.rotation, [[0, 0, 1], [-1, 0, 0], [0, -1, 0]], atol=1e-12)
    assert abs(cam.translation[1]) < 1e-12
    assert 1.0 <= cam.translation[2] <= 1.3
    assert 0.5 < cam.translation[0] < 0.7
