"""Render and detect: the rendered camera measures what vlink's geometry says (needs GL: fails without)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import vlink
from vlink.mujoco import RenderedCamera

UNOCCLUDED = [(2.6, -1.0, 1.0), (2.0, 0.4, 1.2), (1.5, -0.2, 0.8), (3.2, 0.9, 1.4)]


@pytest.fixture(scope="module")
def camera(samm_scene):
    camera = RenderedCamera(samm_scene, size=(160, 120))  # RenderingUnavailable here fails the tests
    yield camera
    camera.close()


def test_image_is_upright_with_intrinsics_from_the_camera(camera, samm_scene, samm_q0):
    samm_scene.set_robot(samm_q0)
    camera.measure(samm_q0, (2.0, 0.4, 1.2), 0.0)
    rgb, depth = camera.last_images[0]
    assert rgb.shape == (120, 160, 3) and depth.shape == (120, 160)
    assert camera.focal[0] == pytest.approx(60.0 / math.tan(math.radians(22.5)))
    # The camera looks level (along +x) from height z: the floor fills the bottom rows, the
    # sky (nothing: inf) the top left corner (the pillar is in the middle).
    z = samm_scene.data.cam_xpos[samm_scene.camera_ids[0]][2]
    assert np.all(np.isfinite(depth[-1])) and np.all(np.isinf(depth[0, :20]))
    # Depth along the optical axis (not the ray): the floor seen at angle b below the axis is z / tan(b) ahead.
    for row, column in ((90, 10), (110, 10), (119, 150)):
        below = math.atan((row + 0.5 - 60.0) / camera.focal[0])
        assert depth[row, column] == pytest.approx(z / math.tan(below), rel=1e-3)


@pytest.mark.parametrize("target", UNOCCLUDED)
def test_render_and_detect_matches_virtual_coordinates(camera, samm_scene, samm_q0, samm_camera_chain, target):
    samm_scene.set_robot(samm_q0)
    (measurement,) = camera.measure(samm_q0, target, 0.0)
    truth = samm_camera_chain.virtual_coordinates(samm_q0, np.array(target))
    assert measurement.status == "ok"
    np.testing.assert_allclose(measurement.true_values, truth)
    assert abs(measurement.values[0] - truth[0]) < math.radians(0.3)
    assert abs(measurement.values[1] - truth[1]) < math.radians(0.3)
    assert abs(measurement.values[2] - truth[2]) < 0.01
    extras = camera.extras()
    assert extras["target_found"] == 1.0 and extras["render_time"] > 0.0
    assert abs(extras["target_range_error"]) < 0.01


def test_target_behind_the_pillar_is_not_detected(camera, samm_scene, samm_q0):
    samm_scene.set_robot(samm_q0)
    (measurement,) = camera.measure(samm_q0, (2.4, 0.0, 1.0), 0.0)
    assert measurement.values is None and measurement.status == "not_found"
    assert measurement.true_values is not None
    assert camera.extras()["target_found"] == 0.0


def test_target_half_behind_the_pillar_is_partial(camera, samm_scene, samm_q0):
    samm_scene.set_robot(samm_q0)
    # The pillar's edge as seen from the camera (0.6, 0, 1.1): its tangent line towards x = 2.4.
    direction = math.asin(0.12 / 1.1)
    (measurement,) = camera.measure(samm_q0, (2.4, 1.8 * math.tan(direction), 1.1), 0.0)
    assert measurement.status == "partial" and measurement.values is not None


def test_robot_configuration_must_be_the_scenes(camera, samm_scene, samm_q0):
    samm_scene.set_robot(samm_q0)
    with pytest.raises(vlink.InvalidInput, match="q_robot"):
        camera.measure(samm_q0 + 0.1, (2.0, 0.4, 1.2), 0.0)


@pytest.mark.parametrize("size", [(0, 120), (160, 0), (4000, 3000), (1921, 1080), (160.5, 120), "160x120", (160,)])
def test_bad_sizes_are_typed_errors_naming_size(samm_scene, size):
    with pytest.raises(vlink.InvalidInput) as error:
        RenderedCamera(samm_scene, size=size)
    assert error.value.name == "size"


def test_a_mismatched_aspect_warns(samm_scene):
    with pytest.warns(UserWarning, match="horizontally"):
        RenderedCamera(samm_scene, size=(120, 120)).close()
