"""Tasks and the stack: Jacobians, priorities on real chains, singular cases, bad input."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import vlink
from vlink.control.controller import Controller
from vlink.model.state import State
from vlink.tasks import (
    JointLimits,
    Manipulability,
    Posture,
    RelativePose,
    TargetClosure,
    TaskStack,
    Tracking,
    make_task,
)

FD_STEP = 1e-6
FD_TOL = 1e-6
PRIORITY_TOL = 1e-9  # J_i v of a higher level, with and without a lower level


def random_q(chain, seed):
    rng = np.random.default_rng(seed)
    low = np.maximum(chain.model.lowerPositionLimit, -3.0)
    high = np.minimum(chain.model.upperPositionLimit, 3.0)
    return rng.uniform(low, high)


def test_tracking_rows_and_selection_matrix(samm_chain):
    task = Tracking(samm_chain, range_goal=1.2, gain=2.0, select=("pan", "range"))
    q = random_q(samm_chain, 0)
    state = State(samm_chain).update(q)
    equality = task.compute_equality(state)
    link = samm_chain.links[0]
    assert equality.J.shape == (2, samm_chain.model.nv)
    assert np.array_equal(np.flatnonzero(equality.J.sum(axis=0)), link.v_indices[[0, 2]])
    assert np.allclose(equality.xdot, -2.0 * (q[link.q_indices[[0, 2]]] - [0.0, 1.2]))
    S = task.selection_matrix()
    assert np.allclose(np.diag(S)[link.v_indices], [1.0, 0.0, 1.0]) and S.sum() == 2.0


def test_relative_pose_roll_jacobian_by_finite_differences(samm_chain):
    task = RelativePose(samm_chain, range=1.5, pan=0.1, tilt=-0.05, roll=0.2)
    for seed in range(5):
        q = random_q(samm_chain, seed)
        J = task.compute_jacobian(State(samm_chain).update(q))
        numeric = np.zeros(samm_chain.model.nv)
        for i in range(samm_chain.model.nv):
            step = np.zeros(samm_chain.model.nv)
            step[i] = FD_STEP
            plus = task.roll_angle(State(samm_chain).update(pin.integrate(samm_chain.model, q, step)))
            minus = task.roll_angle(State(samm_chain).update(pin.integrate(samm_chain.model, q, -step)))
            numeric[i] = (plus - minus) / (2 * FD_STEP)
        assert np.allclose(J[-1], numeric, atol=FD_TOL)


@pytest.mark.parametrize("seed", range(8))
def test_lower_priority_task_keeps_higher_rates(samm_chain, seed):
    """Adding a lower level does not change J_i Phi_dot of higher levels (first order)."""
    q = random_q(samm_chain, seed)
    closure = TargetClosure(samm_chain, target_velocity=[0.0, 0.1, -0.05])
    tracking = Tracking(samm_chain, range_goal=1.5, gain=1.0, select=("pan", "tilt"))
    posture = Posture(samm_chain, q_ref=random_q(samm_chain, 50 + seed)[:9], gain=1.0)
    short = Controller(samm_chain, TaskStack([closure, tracking]), method="priority").step(q)
    full = Controller(samm_chain, TaskStack([closure, tracking, posture]), method="priority").step(q)
    state = State(samm_chain).update(q)
    for task in (closure, tracking):
        J = task.compute_equality(state).J
        assert np.allclose(J @ short.phi_dot, J @ full.phi_dot, atol=PRIORITY_TOL)
    # the closure is met exactly (the virtual joints can always absorb the target's motion)
    assert np.allclose(closure.compute_equality(state).J @ full.phi_dot, [0.0, 0.1, -0.05], atol=PRIORITY_TOL)


def test_joint_limit_forms(samm_chain):
    task = JointLimits(samm_chain, gain=2.0, margin=0.1)
    q = samm_chain.neutral()
    q[3] = samm_chain.model.lowerPositionLimit[3] + 0.02  # puma joint 1 near its lower limit
    state = State(samm_chain).update(q)
    equality = task.compute_equality(state)
    assert equality.J.shape[0] == 1 and equality.J[0, 3] == 1.0
    assert equality.xdot[0] == pytest.approx(2.0 * 0.08)
    inequality = task.compute_inequality(state, dt=0.01)
    v = np.zeros(samm_chain.model.nv)
    v[3] = -2.0 * 0.02 - 1e-3  # just faster toward the limit than allowed
    assert np.any(inequality.C @ v > inequality.d)
    v[3] = -2.0 * 0.02 + 1e-3
    assert np.all(inequality.C @ v <= inequality.d)
    assert task.compute_violation(q) == 0.0


def test_manipulability_gradient_climbs(samm_chain):
    task = Manipulability(samm_chain, "flange", gain=1.0)
    q_robot = random_q(samm_chain, 3)[:9]
    gradient = task.gradient(q_robot)
    step = 1e-3 * gradient / np.linalg.norm(gradient)
    assert task.manipulability(q_robot + step) > task.manipulability(q_robot)


def test_no_nan_at_a_singular_closure(planar_chain):
    """Arm stretched and the target along it: J_t loses rank in the arm's part."""
    stack = TaskStack([TargetClosure(planar_chain, target_velocity=[0.3, 0.4]), Tracking(planar_chain, 1.0)])
    q = np.array([0.0, 0.0, 0.0, 0.0, 1e-9])  # r -> 0: target on the camera, theta column vanishes
    for method in ("paper", "priority", "hqp"):
        controller = Controller(planar_chain, stack, method=method, damping=0.01)
        command = controller.step(q)
        assert np.all(np.isfinite(command.phi_dot)) and np.all(np.isfinite(command.q_dot))
        assert np.all(np.abs(command.q_dot) <= controller.velocity_limit + 1e-12)


def test_velocity_limits_scale_the_whole_command(planar_chain):
    stack = TaskStack([TargetClosure(planar_chain), Tracking(planar_chain, range_goal=1.0, gain=50.0)])
    controller = Controller(planar_chain, stack, method="priority")
    q = planar_chain.configuration([0.0, 0.3, -0.4], [2.5, 1.0])
    command = controller.step(q)
    assert command.scale < 1.0 and command.status.endswith("+scaled")
    assert np.allclose(command.q_dot, command.scale * command.phi_dot[:3])
    assert np.max(np.abs(command.q_dot) / controller.velocity_limit) == pytest.approx(1.0)


def test_empty_stack_gives_zero(planar_chain):
    command = Controller(planar_chain, TaskStack([]), method="priority").step(planar_chain.neutral())
    assert np.array_equal(command.q_dot, np.zeros(3))


@pytest.mark.parametrize(
    "build, error, match",
    [
        (lambda c: Tracking(c, range_goal=1.0, gain=-1.0), vlink.InvalidInput, "gain"),
        (lambda c: Tracking(c, range_goal=9.0), vlink.InvalidInput, "range_goal"),
        (lambda c: Tracking(c, range_goal=1.0, select=("yaw",)), vlink.InvalidInput, "select"),
        (lambda c: TargetClosure(c, target_velocity=[1.0, 2.0, 3.0, 4.0]), vlink.InvalidInput, "target_velocity"),
        (lambda c: Posture(c, q_ref=[0.0] * 4), vlink.InvalidInput, "q_robot"),
        (lambda c: RelativePose(c, range=1.0, roll=2.0), vlink.InvalidInput, "roll"),
        (lambda c: make_task(c, "levitate"), vlink.NameNotFound, "levitate.*closure"),
        (lambda c: JointLimits(c, margin=-0.1), vlink.InvalidInput, "margin"),
        (lambda c: Manipulability(c, "elbow"), vlink.FrameNotFound, "elbow"),
        (lambda c: TaskStack([Posture(c), Posture(c)]), vlink.InvalidInput, "distinct"),
        (lambda c: TaskStack([[]]), vlink.InvalidInput, "levels"),
        (lambda c: Controller(c, TaskStack([Posture(c)]), method="newton"), vlink.InvalidInput, "method"),
        (lambda c: Controller(c, TaskStack([Posture(c)]), dt=0.0), vlink.InvalidInput, "dt"),
    ],
)
def test_bad_input(samm_chain, build, error, match):
    with pytest.raises(error, match=match):
        build(samm_chain)


def test_task_of_another_model(samm_chain, planar_chain):
    task = Posture(planar_chain)
    with pytest.raises(vlink.ModelMismatch):
        task.compute_equality(State(samm_chain).update(samm_chain.neutral()))
    with pytest.raises(vlink.ModelMismatch):
        Controller(samm_chain, TaskStack([task]))
    with pytest.raises(vlink.ModelMismatch):
        TaskStack([Posture(planar_chain), Posture(samm_chain, name="other")])


def test_bad_q_in_step(samm_chain):
    controller = Controller(samm_chain, TaskStack([TargetClosure(samm_chain)]))
    with pytest.raises(vlink.InvalidInput, match="q"):
        controller.step(np.full(samm_chain.model.nq, np.nan))


def test_inequality_task_is_refused_at_construction_for_closed_forms(planar_chain):
    from vlink.tasks import Visibility

    world = vlink.World([vlink.Sphere(0.05, position=(1.8, 0.0, 0.0))])
    stack = TaskStack([TargetClosure(planar_chain), Visibility(planar_chain, form="damper")])
    distances = vlink.DistanceQuery(planar_chain, world)
    for method in ("priority", "paper"):
        with pytest.raises(vlink.InvalidInput, match="hqp"):
            Controller(planar_chain, stack, method=method, distances=distances)
    Controller(planar_chain, stack, method="hqp", distances=distances)  # the QP takes it


def test_unlimited_joints_neither_scale_nor_clip_the_command(planar_chain):
    """A joint without a velocity limit (inf) takes no part in the scale; the limited ones set it."""
    stack = TaskStack([TargetClosure(planar_chain), Tracking(planar_chain, range_goal=1.0, gain=50.0)])
    controller = Controller(planar_chain, stack, method="priority")
    limit = controller.velocity_limit.copy()
    limit[0] = np.inf
    controller.velocity_limit = limit  # a new array: what the controller found in the old one is found again
    q = planar_chain.configuration([0.0, 0.3, -0.4], [2.5, 1.0])
    command = controller.step(q)
    assert command.scale < 1.0
    np.testing.assert_allclose(command.q_dot, command.scale * command.phi_dot[:3], rtol=0, atol=1e-15)
    assert np.max(np.abs(command.q_dot[1:]) / limit[1:]) == pytest.approx(1.0)
    controller.velocity_limit = np.full(3, np.inf)
    command = controller.step(q)
    assert command.scale == 1.0 and not command.status.endswith("+scaled")
    np.testing.assert_array_equal(command.q_dot, command.phi_dot[:3])


@pytest.mark.parametrize("bad", [[1.0, 2.0], [1.0, 0.0, 1.0], [1.0, -1.0, 1.0], [1.0, np.nan, 1.0], "fast"])
def test_a_velocity_limit_that_is_not_one_positive_number_per_joint_is_refused(planar_chain, bad):
    controller = Controller(planar_chain, TaskStack([TargetClosure(planar_chain)]), method="priority")
    kept = controller.velocity_limit
    with pytest.raises(vlink.InvalidInput, match="velocity_limit"):
        controller.velocity_limit = bad
    assert controller.velocity_limit is kept and not kept.flags.writeable
