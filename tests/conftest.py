"""Shared fixtures: robots are loaded once per session (example-robot-data loads take ~0.1-1 s)."""

from __future__ import annotations

import functools
import math
import os

import numpy as np
import pytest
from hypothesis import settings

import vlink
# vlink.mujoco chooses the offscreen GL backend (MUJOCO_GL) before MuJoCo is first imported;
# mink (tests/interop) imports MuJoCo itself, and MuJoCo fixes its backend at that first
# import, so the choice is made here, before any test module is collected.
import vlink.mujoco  # noqa: E402,F401


# The property tests explore new examples at every local run (hypothesis' default), and run the
# examples fixed by each test's own code in CI (.ci/run sets CI): a red CI then says the code
# changed, not that a random draw found an old corner. A draw that fails locally is kept as an
# @example of its test (tests/test_solver_scale.py has one).
settings.register_profile("ci", derandomize=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


@functools.lru_cache(maxsize=None)
def cached_robot(spec: str, mobile_base: str | None = None) -> vlink.Robot:
    """Load a robot once per test session (callers must not modify it)."""
    return vlink.load_robot(spec, mobile_base=mobile_base)


@pytest.fixture(scope="session")
def planar3() -> vlink.Robot:
    return cached_robot("planar3")


@pytest.fixture(scope="session")
def samm() -> vlink.Robot:
    return cached_robot("samm")


@pytest.fixture(scope="session")
def planar_chain(planar3: vlink.Robot) -> vlink.Chain:
    return vlink.attach_virtual_link(planar3, "camera", kind="planar", fov=120.0, depth_range=(0.05, 5.0))


@pytest.fixture(scope="session")
def samm_chain(samm: vlink.Robot) -> vlink.Chain:
    return vlink.attach_virtual_link(samm, "camera", kind="spatial", fov=(60.0, 45.0), depth_range=(0.3, 4.0))


# -- vlink.mujoco: bundled robots in MuJoCo scenes (tests/mujoco/) -------------------------
# Rendering tests build a RenderedCamera directly: where no offscreen GL context can be
# made they FAIL with RenderingUnavailable (CI installs EGL: see docs/mujoco.md). These
# fixtures live here, not in tests/mujoco/conftest.py, because the tests import this
# module as `conftest` (two files of that name would shadow each other).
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
    from vlink.mujoco import MujocoScene

    scene = MujocoScene(samm_camera_chain, pillar_world)
    scene.set_robot(SAMM_Q0)
    return scene


@pytest.fixture(scope="session")
def samm_q0():
    return SAMM_Q0.copy()
