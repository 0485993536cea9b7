"""Bad input to vlink.interop: typed errors that name the value; documented behaviour otherwise."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import vlink

import vlink.mujoco  # noqa: F401, I001 - first: it sets MUJOCO_GL before mujoco's first import (docs/mujoco.md)
pink = pytest.importorskip("pink")
mink = pytest.importorskip("mink")
mujoco = pytest.importorskip("mujoco")

from vlink.interop import mink as vmink  # noqa: E402
from vlink.interop import pink as vpink  # noqa: E402
from vlink.mujoco import JointMap, build_mujoco_model  # noqa: E402

Q0 = np.array([0.0, 0.15005, 0.0, 0.0, 1.221730, -3.368485, 0.0, 0.575959, -1.570796])  # samm-visibility's
TARGET = np.array([2.6, -0.5, 1.0])
PILLAR = vlink.World([vlink.Cylinder(0.12, 2.0, position=(1.7, 0.0, 1.0), name="pillar")])


@pytest.fixture(scope="module")
def chain():
    return vlink.attach_virtual_link(vlink.load_robot("samm"), "camera", fov=(60.0, 45.0), depth_range=(0.3, 4.0))


@pytest.fixture(scope="module")
def samm_mujoco(chain):
    return build_mujoco_model(chain.robot, PILLAR)


def pink_configuration(model, q):
    return pink.Configuration(model, model.createData(), q)


def pink_objects(chain, world=PILLAR):
    return [vpink.LineOfSightBarrier(chain, world, TARGET), vpink.FieldOfViewBarrier(chain, TARGET),
            vpink.TargetTrackingTask(chain, TARGET, range=1.6)]


def mink_objects(model, chain, world=PILLAR):
    return [vmink.LineOfSightBarrier(model, chain, world, TARGET), vmink.FieldOfViewBarrier(model, chain, TARGET),
            vmink.TargetTrackingTask(model, chain, TARGET, range=1.6)]


def test_import_vlink_imports_neither_pink_nor_mink():
    code = "import sys, vlink; print(sorted(m for m in ('pink', 'mink', 'mujoco', 'vlink.interop') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_pink_configuration_of_another_model(chain):
    ur5 = vlink.load_robot("ur5", mobile_base="omni")  # nq 9 like samm, other joints
    for obj in pink_objects(chain):
        with pytest.raises(vlink.ModelMismatch, match="shoulder_pan_joint"):
            obj.compute_jacobian(pink_configuration(ur5.model, ur5.neutral()))
        with pytest.raises(vlink.ModelMismatch, match="extended model"):
            obj.compute_jacobian(pink_configuration(chain.model, chain.configuration(Q0, TARGET)))
        # An equal copy of the robot's model is the same robot.
        copy = vlink.load_robot("samm").model
        assert np.all(np.isfinite(obj.compute_jacobian(pink_configuration(copy, Q0))))


def test_mink_configuration_of_another_model(chain, samm_mujoco):
    ur5 = vlink.load_robot("ur5", mobile_base="omni")
    ur5_mujoco = build_mujoco_model(ur5, geometry="none")
    with pytest.raises(vlink.ModelMismatch, match="puma_joint1"):
        JointMap(chain.robot.model, ur5_mujoco)
    with pytest.raises(vlink.ModelMismatch, match="puma_joint1"):
        vmink.LineOfSightBarrier(ur5_mujoco, chain, PILLAR, TARGET)
    for obj in mink_objects(samm_mujoco, chain):
        with pytest.raises(vlink.ModelMismatch, match="not the MuJoCo model"):
            obj.compute_jacobian(mink.Configuration(ur5_mujoco))
    # A joint of another kind (a hinge where Pinocchio has a prismatic joint) is named.
    spec = mujoco.MjSpec.from_string(
        '<mujoco><worldbody><body name="b"><joint name="base_x" type="hinge"/><geom size="0.1"/></body></worldbody></mujoco>')
    with pytest.raises(vlink.ModelMismatch, match="base_x"):
        JointMap(chain.robot.model, spec.compile())


@pytest.mark.parametrize("bad", [[2.6, np.nan, 1.0], [2.6, 1.0], [[1.0, 2.0, 3.0]], "here", None, [np.inf, 0, 0]])
def test_target_with_nan_or_bad_shape(chain, samm_mujoco, bad):
    for make in (lambda t: vpink.LineOfSightBarrier(chain, PILLAR, t), lambda t: vpink.FieldOfViewBarrier(chain, t),
                 lambda t: vpink.TargetTrackingTask(chain, t, range=1.6),
                 lambda t: vmink.LineOfSightBarrier(samm_mujoco, chain, PILLAR, t),
                 lambda t: vmink.TargetTrackingTask(samm_mujoco, chain, t, range=1.6)):
        with pytest.raises(vlink.InvalidInput, match="target") as error:
            make(bad)
        assert "finite position" in str(error.value)
    barrier = vpink.LineOfSightBarrier(chain, PILLAR, TARGET)
    with pytest.raises(vlink.InvalidInput, match="target"):
        barrier.set_target(bad)
    assert np.array_equal(barrier.target, TARGET)  # unchanged
    with pytest.raises(vlink.InvalidInput, match="velocity"):
        barrier.set_target(TARGET, velocity=[0.0, np.nan, 0.0])


def test_bad_parameters(chain, samm_mujoco):
    with pytest.raises(vlink.InvalidInput, match="safety"):
        vpink.LineOfSightBarrier(chain, PILLAR, TARGET, safety=-0.1)
    with pytest.raises(vlink.InvalidInput, match="gain"):
        vmink.LineOfSightBarrier(samm_mujoco, chain, PILLAR, TARGET, gain=0.0)
    with pytest.raises(vlink.InvalidInput, match="range") as error:
        vpink.TargetTrackingTask(chain, TARGET, range=5.0)
    assert "depth range" in str(error.value)
    with pytest.raises(vlink.InvalidInput, match="cost"):
        vmink.TargetTrackingTask(samm_mujoco, chain, TARGET, range=1.6, cost=[1.0, 2.0])
    with pytest.raises(vlink.InvalidInput, match="margin"):
        vpink.FieldOfViewBarrier(chain, TARGET, margin=1.0)
    with pytest.raises(vlink.InvalidInput, match="chain"):
        vpink.FieldOfViewBarrier(chain.robot, TARGET)
    with pytest.raises(vlink.InvalidInput, match="world"):
        vpink.LineOfSightBarrier(chain, "pillar", TARGET)
    with pytest.raises(vlink.InvalidInput, match="geometry"):
        build_mujoco_model(chain.robot, geometry="meshes")


def test_a_world_without_obstacles_makes_an_inactive_barrier(chain, samm_mujoco):
    """Documented: no obstacles, no rows (Pink: dimension 0; mink: an inactive Constraint)."""
    barrier = vpink.LineOfSightBarrier(chain, vlink.World([]), TARGET)
    configuration = pink_configuration(chain.robot.model, Q0)
    assert barrier.dim == 0 and barrier.compute_barrier(configuration).shape == (0,)
    assert barrier.compute_jacobian(configuration).shape == (0, chain.robot.model.nv)
    assert barrier.clearance(configuration) == np.inf
    G, h = barrier.compute_qp_inequalities(configuration, 0.01)
    assert G.shape == (0, 9) and h.shape == (0,)
    velocity = pink.solve_ik(configuration, [vpink.TargetTrackingTask(chain, TARGET, range=1.6)], 0.01,
                             solver="daqp", barriers=[barrier])
    assert np.all(np.isfinite(velocity))
    assert vpink.LineOfSightBarrier(chain, None, TARGET).dim == 0

    limit = vmink.LineOfSightBarrier(samm_mujoco, chain, None, TARGET)
    mink_configuration = mink.Configuration(samm_mujoco)
    assert limit.compute_qp_inequalities(mink_configuration, 0.01).inactive
    velocity = mink.solve_ik(mink_configuration, [vmink.TargetTrackingTask(samm_mujoco, chain, TARGET, range=1.6)],
                             0.01, solver="daqp", limits=[limit])
    assert np.all(np.isfinite(velocity))


def test_target_at_the_camera_is_a_typed_error_not_nan(chain):
    camera = chain.camera_pose(Q0).translation
    task = vpink.TargetTrackingTask(chain, camera, range=1.6)
    with pytest.raises(vlink.SingularConfiguration):
        task.compute_error(pink_configuration(chain.robot.model, Q0))


def test_the_step_sees_a_new_target_even_when_q_did_not_move(chain):
    """Pink's Barrier caches on q alone; these barriers recompute for the current target."""
    barrier = vpink.LineOfSightBarrier(chain, PILLAR, TARGET)
    configuration = pink_configuration(chain.robot.model, Q0)
    _, h_before = barrier.compute_qp_inequalities(configuration, 0.01)
    barrier.set_target([2.6, 0.0, 1.0])  # now behind the pillar
    _, h_after = barrier.compute_qp_inequalities(configuration, 0.01)
    assert h_after[0] < 0.0 < h_before[0]


def test_velocity_feed_forward_enters_the_bound_only(chain, samm_mujoco):
    """A known target velocity adds dL/dX X_dot to the bound; the rows (G) do not change."""
    for barrier, configuration in ((vpink.LineOfSightBarrier(chain, PILLAR, TARGET), pink_configuration(chain.robot.model, Q0)),
                                   (vmink.LineOfSightBarrier(samm_mujoco, chain, PILLAR, TARGET),
                                    mink.Configuration(samm_mujoco))):
        if isinstance(configuration, mink.Configuration):
            configuration.update(JointMap(chain.robot.model, samm_mujoco).full_qpos(Q0))
            G0, h0 = barrier.compute_qp_inequalities(configuration, 0.01)
        else:
            G0, h0 = barrier.compute_qp_inequalities(configuration, 0.01)
        barrier.set_target(TARGET, velocity=[0.0, 0.15, 0.0])  # towards the pillar's side of the line
        result = barrier.compute_qp_inequalities(configuration, 0.01)
        G1, h1 = result
        assert np.array_equal(G0, G1)
        # Finite difference of L along the target's motion, the robot still.
        L = barrier.compute_barrier(configuration)[0]
        barrier.set_target(TARGET + np.array([0.0, 0.15e-6, 0.0]))
        rate = (barrier.compute_barrier(configuration)[0] - L) / 1e-6
        scale = 0.01 if isinstance(configuration, mink.Configuration) else 1.0
        assert (h1[0] - h0[0]) / scale == pytest.approx(rate, abs=1e-6)
