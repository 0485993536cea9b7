"""The colour-blob detector on exact synthetic RGB-D images (no MuJoCo, no GL)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import vlink
from vlink.mujoco import BlobDetector

W, H, F = 160, 120, 140.0  # [px], [px], focal [px]
RED = (0.9, 0.08, 0.08)


def ray_traced(centre, radius, occluder_columns=None, occluder_depth=0.5):
    """Upright image and depth of a sphere, ray traced exactly (optical frame: x right, y down, z forward)."""
    rows, cols = np.mgrid[0:H, 0:W]
    rays = np.stack([(cols + 0.5 - W / 2) / F, (rows + 0.5 - H / 2) / F, np.ones((H, W))], axis=-1)
    unit = rays / np.linalg.norm(rays, axis=-1, keepdims=True)
    along = unit @ centre
    discriminant = along**2 - centre @ centre + radius**2
    hit = discriminant >= 0.0
    t = along - np.sqrt(np.where(hit, discriminant, 0.0))
    rgb = np.full((H, W, 3), 90, np.uint8)  # grey background
    depth = np.full((H, W), 8.0)
    shade = np.clip(0.4 + 0.6 * -unit[..., 2], 0.3, 1.0)  # darker towards the limb
    rgb[hit] = (np.array(RED)[None, :] * 255 * shade[hit][:, None]).astype(np.uint8)
    depth[hit] = t[hit] * unit[hit][:, 2]
    if occluder_columns is not None:
        rgb[:, occluder_columns] = (120, 120, 110)
        depth[:, occluder_columns] = occluder_depth
    return rgb, depth


def centre_of(pan, tilt, distance):
    return distance * np.array([math.cos(tilt) * math.sin(pan), -math.sin(tilt), math.cos(tilt) * math.cos(pan)])


@pytest.mark.parametrize("pan, tilt, distance", [(0.0, 0.0, 1.5), (0.2, -0.1, 1.5), (-0.3, 0.25, 2.5), (0.05, 0.3, 0.8)])
def test_known_blob_gives_known_pan_tilt_range(pan, tilt, distance):
    radius = 0.05
    rgb, depth = ray_traced(centre_of(pan, tilt, distance), radius)
    detection = BlobDetector(RED, radius).detect(rgb, depth, F)
    assert detection.status == "ok"
    measured_pan, measured_tilt, measured_range = detection.values
    assert abs(measured_pan - pan) < math.radians(0.1)  # a few pixels wide at 2.5 m: pixelisation
    assert abs(measured_tilt - tilt) < math.radians(0.1)
    assert abs(measured_range - distance) < 1e-3


def test_convention_matches_vlink_virtual_link():
    """A point straight up-right in the image: pan > 0 (x right), tilt > 0 (y up is -y)."""
    rgb, depth = ray_traced(np.array([0.3, -0.2, 1.5]), 0.05)
    pan, tilt, _ = BlobDetector(RED, 0.05).detect(rgb, depth, F).values
    assert pan > 0.0 and tilt > 0.0
    assert math.isclose(pan, math.atan2(0.3, 1.5), abs_tol=1e-3)
    assert math.isclose(tilt, math.atan2(0.2, math.hypot(0.3, 1.5)), abs_tol=1e-3)


def test_half_hidden_blob_is_partial_with_values():
    centre = centre_of(0.0, 0.0, 1.5)
    rgb, depth = ray_traced(centre, 0.05, occluder_columns=slice(0, W // 2))
    detection = BlobDetector(RED, 0.05).detect(rgb, depth, F)
    assert detection.status == "partial"
    assert detection.values is not None and detection.occluded_pixels > 0 and not detection.touches_edge


def test_blob_cut_by_the_image_edge_is_partial():
    rgb, depth = ray_traced(centre_of(math.atan(0.56), 0.0, 1.5), 0.05)  # centre at u = 158 of 160
    detection = BlobDetector(RED, 0.05).detect(rgb, depth, F)
    assert detection.status == "partial" and detection.touches_edge


def test_a_farther_background_next_to_the_blob_is_not_an_occluder():
    rgb, depth = ray_traced(centre_of(0.0, 0.0, 1.5), 0.05, occluder_columns=slice(0, W // 2), occluder_depth=3.0)
    rgb[:, : W // 2] = 90
    depth[:, : W // 2] = 3.0
    rgb2, depth2 = ray_traced(centre_of(0.0, 0.0, 1.5), 0.05)
    sphere = depth2 < 8.0
    rgb[sphere], depth[sphere] = rgb2[sphere], depth2[sphere]
    assert BlobDetector(RED, 0.05).detect(rgb, depth, F).status == "ok"


def test_nothing_in_view_is_not_found():
    rgb, depth = ray_traced(np.array([0.0, 0.0, -2.0]), 0.05)  # behind the camera
    detection = BlobDetector(RED, 0.05).detect(rgb, depth, F)
    assert detection.status == "not_found" and detection.values is None and detection.pixels == 0


def test_too_few_pixels_is_not_found():
    rgb, depth = ray_traced(centre_of(0.0, 0.0, 3.9), 0.005)
    detection = BlobDetector(RED, 0.005, min_pixels=6).detect(rgb, depth, F)
    assert detection.status == "not_found" and detection.pixels < 6


def test_another_colour_is_not_the_target():
    rgb, depth = ray_traced(centre_of(0.0, 0.0, 1.5), 0.05)
    assert BlobDetector((0.1, 0.2, 0.9), 0.05).detect(rgb, depth, F).status == "not_found"


@pytest.mark.parametrize("kwargs, name", [
    ({"rgb": "red", "radius": 0.05}, "rgb"),
    ({"rgb": (1.0, 2.0, 0.0), "radius": 0.05}, "rgb"),
    ({"rgb": (1.0, 0.0), "radius": 0.05}, "rgb"),
    ({"rgb": RED, "radius": 0.0}, "radius"),
    ({"rgb": RED, "radius": -1.0}, "radius"),
    ({"rgb": RED, "radius": 0.05, "max_angle": 95.0}, "max_angle"),
    ({"rgb": RED, "radius": 0.05, "min_pixels": 0}, "min_pixels"),
])
def test_bad_detector_arguments_are_typed_errors(kwargs, name):
    with pytest.raises(vlink.InvalidInput) as error:
        BlobDetector(**kwargs)
    assert error.value.name == name


def test_bad_images_are_typed_errors():
    detector = BlobDetector(RED, 0.05)
    with pytest.raises(vlink.InvalidInput, match="rgb"):
        detector.detect(np.zeros((4, 4)), np.ones((4, 4)), F)
    with pytest.raises(vlink.InvalidInput, match="depth"):
        detector.detect(np.zeros((4, 4, 3), np.uint8), np.ones((5, 4)), F)
    with pytest.raises(vlink.InvalidInput, match="focal"):
        detector.detect(np.zeros((4, 4, 3), np.uint8), np.ones((4, 4)), 0.0)
