"""Fixtures of the vlink.mujoco tests: bundled robots in MuJoCo scenes.

Rendering tests build a RenderedCamera directly: where no offscreen GL context can be
made they FAIL with RenderingUnavailable (CI must install EGL: see docs/mujoco.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import vlink
from vlink.mujoco import MujocoScene

# The Fig. 2 start pose of samm (bundled samm-* scenarios): camera level, looking along +x.
SAMM_Q0 = np.array([0.0, 0.15005, 0.0, 0.0, 1.221730, -3.368485, 0.0, 0.575959, -1.570796])
# 160 x 120 at 45 deg vertical spans this horizontally [deg].
HFOV_4_3 = math.degrees(2.0 * math.atan(math.tan(math.radians(22.5)) * 4.0 / 3.0))


@pytest.fixture(scope="session")
def samm_camera_chain():
    robot = vlink.load_robot("samm")
    return vlink.attach_virtual_link(robot, "camera", kind="spatial", fov=(HFOV_4_3, 45.0), depth_range=(0.3, 4.0))


@pytest.fixture(scope="session")
def pillar_world():
    return vlink.World([vlink.Cylinder(0.12, 2.0, position=(1.7, 0.0, 1.0), name="pillar")])


@pytest.fixture(scope="module")
def samm_scene(samm_camera_chain, pillar_world):
    scene = MujocoScene(samm_camera_chain, pillar_world)
    scene.set_robot(SAMM_Q0)
    return scene


@pytest.fixture(scope="session")
def samm_q0():
    return SAMM_Q0.copy()
