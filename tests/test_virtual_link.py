"""Virtual links: eq. (1)-(3) on planar3, the closure Jacobian by finite differences,
the inverse kinematics of the virtual link (round trips), several links, bad input."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import vlink
from conftest import cached_robot

L1, L2 = 0.5, 0.4  # [m] planar3's links (docs/design.md section 5)
CLOSED_FORM_TOL = 1e-12  # analytic vs Pinocchio, same formula
FD_STEP = 1e-6  # central differences through pin.integrate
FD_TOL = 1e-6  # central differences: error O(step^2) plus round-off O(eps/step)
ROUND_TRIP_TOL = 1e-9  # [m]


def planar_target(phi: np.ndarray) -> np.ndarray:
    """Eq. (1)-(2) with Phi = (x_b, phi1, phi2, theta, r)."""
    x_b, phi1, phi2, theta, r = phi
    x_h = x_b + L1 * np.cos(phi1) + L2 * np.cos(phi1 + phi2)
    y_h = L1 * np.sin(phi1) + L2 * np.sin(phi1 + phi2)
    return np.array([x_h + r * np.cos(phi1 + phi2 + theta), y_h + r * np.sin(phi1 + phi2 + theta)])


def planar_jacobian(phi: np.ndarray) -> np.ndarray:
    """d(eq. 2)/dPhi, written out by hand."""
    _, phi1, phi2, theta, r = phi
    s1, c1 = np.sin(phi1), np.cos(phi1)
    s12, c12 = np.sin(phi1 + phi2), np.cos(phi1 + phi2)
    s, c = np.sin(phi1 + phi2 + theta), np.cos(phi1 + phi2 + theta)
    return np.array(
        [
            [1.0, -L1 * s1 - L2 * s12 - r * s, -L2 * s12 - r * s, -r * s, c],
            [0.0, L1 * c1 + L2 * c12 + r * c, L2 * c12 + r * c, r * c, s],
        ]
    )


def random_q(chain: vlink.Chain, rng: np.random.Generator) -> np.ndarray:
    """A configuration inside the limits (the robot's and the pseudo-joints')."""
    model = chain.model
    low = np.maximum(model.lowerPositionLimit, -3.0)
    high = np.minimum(model.upperPositionLimit, 3.0)
    return rng.uniform(low, high)


def finite_difference_jacobian(function, model: pin.Model, q: np.ndarray) -> np.ndarray:
    columns = []
    for i in range(model.nv):
        step = np.zeros(model.nv)
        step[i] = FD_STEP
        plus = function(pin.integrate(model, q, step))
        minus = function(pin.integrate(model, q, -step))
        columns.append((plus - minus) / (2.0 * FD_STEP))
    return np.stack(columns, axis=1)


def test_planar_chain_layout(planar_chain):
    model = planar_chain.model
    assert [model.names[i] for i in range(1, model.njoints)] == ["x_b", "phi1", "phi2", "target_theta", "target_range"]
    assert list(planar_chain.robot_indices) == [0, 1, 2]
    assert list(planar_chain.virtual_indices) == [3, 4]
    assert model.existFrame("target")
    link = planar_chain.links[0]
    assert link.coordinate_names == ("theta", "range")
    assert np.allclose(link.lower, [-np.pi / 3, 0.05]) and np.allclose(link.upper, [np.pi / 3, 5.0])


@pytest.mark.parametrize("seed", range(20))
def test_planar3_target_and_jacobian_equal_eq1_eq2(planar_chain, seed):
    rng = np.random.default_rng(seed)
    phi = random_q(planar_chain, rng)
    assert np.allclose(planar_chain.target_position(phi), planar_target(phi), atol=CLOSED_FORM_TOL, rtol=0)
    assert np.allclose(planar_chain.target_jacobian(phi), planar_jacobian(phi), atol=CLOSED_FORM_TOL, rtol=0)


def spatial_cases():
    return [("samm", None, "camera"), ("panda", "omni", "panda_hand"), ("ur5", None, "tool0")]


@pytest.mark.parametrize("spec, base, frame", spatial_cases())
@pytest.mark.parametrize("kind", ["spatial", "planar"])
def test_closure_jacobian_against_finite_differences(spec, base, frame, kind):
    robot = cached_robot(spec, base)
    chain = vlink.attach_virtual_link(robot, frame, kind=kind, fov=(90.0, 70.0), depth_range=(0.1, 5.0))
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = random_q(chain, rng)
        analytic = chain.target_jacobian(q)
        numeric = finite_difference_jacobian(chain.target_position, chain.model, q)
        assert analytic.shape == (3 if kind == "spatial" else 2, chain.model.nv)
        assert np.allclose(analytic, numeric, atol=FD_TOL, rtol=0)


@pytest.mark.parametrize("spec, base, frame", spatial_cases())
def test_round_trip_target_to_virtual_coordinates_to_fk(spec, base, frame):
    robot = cached_robot(spec, base)
    chain = vlink.attach_virtual_link(robot, frame, kind="spatial")
    rng = np.random.default_rng(11)
    for _ in range(20):
        q_robot = random_q(chain, rng)[: chain.robot_nq]
        target = rng.uniform(-2.0, 2.0, 3)
        q = chain.configuration(q_robot, target)
        assert np.array_equal(q[: chain.robot_nq], q_robot)
        assert np.allclose(chain.target_position(q), target, atol=ROUND_TRIP_TOL, rtol=0)
        # and back: FK of random virtual coordinates inverted gives those coordinates
        s = np.array([rng.uniform(-1.4, 1.4), rng.uniform(-1.4, 1.4), rng.uniform(0.2, 3.0)])
        q2 = np.concatenate([q_robot, s])
        again = chain.configuration(q_robot, chain.target_position(q2))
        assert np.allclose(again[chain.robot_nq :], s, atol=ROUND_TRIP_TOL, rtol=0)


def test_spatial_coordinates_follow_design_formula(samm_chain):
    """p = r (cos t sin p, -sin t, cos t cos p) in the camera frame (docs/design.md section 5)."""
    rng = np.random.default_rng(5)
    q = random_q(samm_chain, rng)
    pan, tilt, r = q[samm_chain.links[0].q_indices]
    camera = samm_chain.camera_pose(q)
    p = camera.rotation.T @ (samm_chain.target_position(q) - camera.translation)
    expected = r * np.array([np.cos(tilt) * np.sin(pan), -np.sin(tilt), np.cos(tilt) * np.cos(pan)])
    assert np.allclose(p, expected, atol=1e-12)


def test_planar_round_trip(planar_chain):
    rng = np.random.default_rng(2)
    for _ in range(20):
        q = random_q(planar_chain, rng)
        target = planar_chain.target_position(q)
        again = planar_chain.configuration(q[:3], target)
        assert np.allclose(again, q, atol=ROUND_TRIP_TOL)


def test_two_cameras_to_one_target(samm):
    chain = vlink.attach_virtual_link(samm, "camera_left", name="left")
    chain = vlink.attach_virtual_link(chain, "camera_right", name="right")
    assert [link.name for link in chain.links] == ["left", "right"]
    assert chain.model.nq == samm.model.nq + 6
    assert list(chain.virtual_indices) == list(range(samm.model.nv, samm.model.nv + 6))
    assert set(chain.links[0].v_indices).isdisjoint(chain.links[1].v_indices)
    rng = np.random.default_rng(4)
    q_robot = random_q(chain, rng)[: chain.robot_nq]
    target = np.array([2.0, 0.5, 1.0])
    q = chain.configuration(q_robot, target)
    for link in ("left", "right"):
        assert np.allclose(chain.target_position(q, link), target, atol=ROUND_TRIP_TOL)
        jacobian = chain.target_jacobian(q, link)
        numeric = finite_difference_jacobian(lambda x: chain.target_position(x, link), chain.model, q)
        assert np.allclose(jacobian, numeric, atol=FD_TOL)
        other = chain.links[1] if link == "left" else chain.links[0]
        assert np.allclose(jacobian[:, other.v_indices], 0.0)  # one link's target ignores the other's joints


def test_one_camera_to_two_targets(samm):
    chain = vlink.attach_virtual_link(vlink.attach_virtual_link(samm, "camera"), "camera")
    assert [link.name for link in chain.links] == ["target", "target_1"]
    targets = np.array([[2.0, 0.5, 1.0], [1.5, -0.5, 1.2]])
    q = chain.configuration(np.zeros(samm.model.nq), targets)
    assert np.allclose(chain.target_position(q, 0), targets[0], atol=ROUND_TRIP_TOL)
    assert np.allclose(chain.target_position(q, 1), targets[1], atol=ROUND_TRIP_TOL)


def test_field_of_view_and_depth_range_are_joint_limits(samm):
    chain = vlink.attach_virtual_link(samm, "camera", fov=(60.0, 40.0), depth_range=(0.3, 4.0))
    indices = chain.links[0].q_indices
    assert np.allclose(chain.model.lowerPositionLimit[indices], np.deg2rad([-30.0, -20.0]).tolist() + [0.3])
    assert np.allclose(chain.model.upperPositionLimit[indices], np.deg2rad([30.0, 20.0]).tolist() + [4.0])


def test_singular_cases_never_nan(samm_chain):
    q_robot = np.zeros(samm_chain.robot_nq)
    camera = samm_chain.camera_pose(q_robot)
    with pytest.raises(vlink.SingularConfiguration, match="range"):
        samm_chain.configuration(q_robot, camera.translation)
    # Target straight "up" in the image (on the camera's -y axis): tilt = +90 deg, pan from the hint.
    above = camera.translation + camera.rotation @ np.array([0.0, -1.0, 0.0])
    q = samm_chain.configuration(q_robot, above, pan_hint=0.25)
    pan, tilt, r = q[samm_chain.links[0].q_indices]
    assert np.isfinite(q).all() and pan == 0.25 and tilt == pytest.approx(np.pi / 2) and r == pytest.approx(1.0)
    assert np.allclose(samm_chain.target_position(q), above, atol=ROUND_TRIP_TOL)


def test_planar_target_off_the_plane(planar_chain):
    with pytest.raises(vlink.InvalidInput, match="plane"):
        planar_chain.configuration([0.0, 0.0, 0.0], [1.0, 0.5, 0.3])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"kind": "cylindrical"}, "kind.*'spatial', 'planar'"),
        ({"fov": (-10.0, 20.0)}, "fov"),
        ({"fov": (60.0, 200.0)}, "fov"),
        ({"fov": (60.0, 45.0, 3.0)}, "fov"),
        ({"depth_range": (2.0, 1.0)}, "depth_range.*low < high"),
        ({"depth_range": (-1.0, 1.0)}, "depth_range.*>= 0"),
        ({"depth_range": (0.3, float("nan"))}, "depth_range.*finite"),
        ({"name": "camera"}, "name"),
    ],
)
def test_bad_attach_arguments(samm, kwargs, match):
    with pytest.raises(vlink.InvalidInput, match=match):
        vlink.attach_virtual_link(samm, "camera", **kwargs)


def test_unknown_camera_frame_lists_frames(samm):
    with pytest.raises(vlink.FrameNotFound) as error:
        vlink.attach_virtual_link(samm, "eye")
    assert "camera_left" in error.value.available


@pytest.mark.parametrize("q", [[0.0] * 8, [0.0] * 8 + [float("nan")], "abc"])
def test_bad_q(samm_chain, q):
    with pytest.raises(vlink.InvalidInput, match="q"):
        samm_chain.target_position(q)
    with pytest.raises(vlink.InvalidInput, match="q_robot"):
        samm_chain.configuration(q, [1.0, 0.0, 1.0])


def test_bad_link_key(samm_chain):
    with pytest.raises(vlink.NameNotFound, match="virtual link.*'nope'.*target"):
        samm_chain.link("nope")
    with pytest.raises(vlink.InvalidInput, match="link"):
        samm_chain.link(3)
