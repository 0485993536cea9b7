"""Pink and mink controllers on samm-visibility (7 s, the target starting nearer the pillar):
alone they lose the target behind the pillar; with vlink's two barriers added they see it
at every step, and the line of sight never comes closer to the pillar than the safety distance."""

from __future__ import annotations

import numpy as np
import pytest

import vlink.mujoco  # noqa: F401, I001 - first: it sets MUJOCO_GL before mujoco's first import (docs/mujoco.md)
pytest.importorskip("pink")
pytest.importorskip("mink")

import interop_loops as loops  # noqa: E402

# The barriers hold in continuous time; a step of dt = 10 ms and the solvers' tolerances
# leave this much below the safety distance at most.
TOLERANCE = 2e-3  # [m]


@pytest.fixture(scope="module")
def scene():
    return loops.samm_scene(duration=7.0)


@pytest.mark.parametrize("library", ["pink", "mink"])
def test_library_alone_loses_the_target_and_with_vlink_keeps_it(scene, library):
    make = loops.PinkLoop if library == "pink" else loops.MinkLoop
    alone = loops.run(make(scene, with_vlink=False), scene)
    assert not all(alone.visible), f"{library} alone should lose the target behind the pillar"
    assert min(alone.clearance) < 0.0  # its line of sight went through the pillar

    with_vlink = loops.run(make(scene, with_vlink=True), scene)
    assert all(with_vlink.visible), f"{library} + vlink lost the target at step {with_vlink.visible.index(False)}"
    assert min(with_vlink.clearance) >= loops.SAFETY - TOLERANCE
    assert np.all(np.isfinite(with_vlink.clearance))


@pytest.mark.parametrize("library", ["pink", "mink"])
def test_tracking_task_instead_of_the_look_at_frame_task(scene, library):
    """TargetTrackingTask(range=1.6) in place of the hand-made look-at pose: also always in view."""
    make = loops.PinkLoop if library == "pink" else loops.MinkLoop
    loop = make(scene, with_vlink=True, tracking=True)
    steps = 300
    record = loops.run(loop, scene, steps=steps)
    assert all(record.visible)
    assert min(record.clearance) >= loops.SAFETY - TOLERANCE
    q = scene.chain.configuration(loop.q_robot(), scene.trajectory.position(steps * scene.dt))
    pan, tilt, r = q[scene.chain.links[0].q_indices]
    assert abs(r - loops.RANGE_GOAL) < 0.1 and abs(pan) < 0.1 and abs(tilt) < 0.1
