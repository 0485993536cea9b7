"""Task.joint_space_motion: the paper law's terms of eqs. (12) and (20) straight from each task.

Tasks whose rows are rows of the identity by construction give :math:`J^T \\dot x` without
forming the rows; the force form of eq. (6) takes a world obstacle's :math:`v^T J_H` from the
pair's distance-rate row. Each must equal what its rows give (the definition), on states of a
bundled run where the proximity pairs are close; a task with a general Jacobian is refused.
"""

from __future__ import annotations

import numpy as np
import pytest

import vlink
from vlink.control.controller import Controller
from vlink.scenario import bundled_scenario
from vlink.scenario.build import build
from vlink.tasks import JointLimits, Posture, ProximityTask, RelativePose, TargetClosure, TaskStack, Tracking
from vlink.tasks.task import selection_motion

MOTION_TOL = 1e-12  # relative to the motion's largest entry: only the summation order differs


def _states():
    """Controllers of samm-visibility under 'paper' after 0.5 s steps of its run (close pairs at some)."""
    built = build(bundled_scenario("samm-visibility"), "paper")
    simulation, controller = built.simulation, built.controller
    states = []
    for k in range(simulation.steps):
        simulation.step(k)
        if k % 50 == 0:
            states.append(controller.state.q.copy())
    return controller, states


@pytest.fixture(scope="module")
def paper_run():
    return _states()


def _eq6(pairs, force_form, nv):
    """Eq. (6) by its definition: the sum of J_H^T F_H, F_H = f(L) v, with the full point Jacobians."""
    motion = np.zeros(nv)
    for pair in pairs:
        motion += pair.jacobian.T @ (force_form.force(pair.distance) * pair.normal)
    return force_form.G * motion


def test_every_task_gives_the_motion_its_rows_define(paper_run):
    controller, states = paper_run
    seen_pairs = 0
    for q in states:
        state = controller.state.update(q, 0.0)
        for task in controller.stack.tasks:
            if isinstance(task, TargetClosure):
                continue
            motion = task.joint_space_motion(state)
            if isinstance(task, ProximityTask):
                pairs = task.active_pairs(state)
                seen_pairs += len(pairs)
                expected = _eq6(pairs, task.force_form, state.nv)
            else:
                equality = task.compute_equality(state)
                expected = selection_motion(task.name, equality.J, equality.xdot) if equality.J.shape[0] \
                    else np.zeros(state.nv)
            scale = max(1.0, float(np.abs(expected).max()))
            assert motion.shape == (state.nv,)
            np.testing.assert_allclose(motion, expected, rtol=0.0, atol=MOTION_TOL * scale, err_msg=task.name)
    assert seen_pairs > 0  # the run's states do hold close pairs, so eq. (6) was exercised


def test_joint_limits_motion_pulls_back_only_the_joints_within_the_margin(samm_chain):
    limits = JointLimits(samm_chain, gain=2.0, margin=0.1)
    q = samm_chain.neutral()
    column = int(limits.q_columns[0])
    q[column] = limits.upper[0] - 0.05  # inside the upper margin by 0.05
    state = vlink.State(samm_chain).update(q)
    motion = limits.joint_space_motion(state)
    expected = np.zeros(state.nv)
    expected[limits.v_columns[0]] = 2.0 * ((limits.upper[0] - 0.1) - q[column])
    np.testing.assert_allclose(motion, expected, rtol=0.0, atol=1e-15)
    assert motion[limits.v_columns[0]] < 0.0  # back, away from the upper limit


def test_tracking_and_posture_motions_sit_on_their_own_columns(samm_chain):
    state = vlink.State(samm_chain).update(samm_chain.configuration(samm_chain.robot.neutral(), [0.2, -0.1, 2.0]))
    tracking = Tracking(samm_chain, range_goal=1.5, gain=2.0)
    motion = tracking.joint_space_motion(state)
    np.testing.assert_array_equal(motion[tracking.v_columns], -2.0 * tracking.compute_error(state))
    assert not np.delete(motion, tracking.v_columns).any()
    posture = Posture(samm_chain, gain=0.5)
    motion = posture.joint_space_motion(state)
    np.testing.assert_array_equal(motion[: samm_chain.robot_nv], -0.5 * posture.compute_error(state))
    assert not motion[samm_chain.robot_nv:].any()


def test_a_task_with_a_general_jacobian_is_refused_by_the_paper_law(samm_chain):
    """A relative pose is a selection of the virtual joints (eq. 20 takes it); its roll row is not."""
    q = samm_chain.configuration(samm_chain.robot.neutral(), [0.2, -0.1, 2.0])
    plain = Controller(samm_chain, TaskStack([TargetClosure(samm_chain), RelativePose(samm_chain, range=1.5)]),
                       method="paper")
    assert np.isfinite(plain.step(q).phi_dot).all()
    rolled = TaskStack([TargetClosure(samm_chain), RelativePose(samm_chain, range=1.5, roll=0.1)])
    with pytest.raises(vlink.InvalidInput, match="general Jacobian"):
        Controller(samm_chain, rolled, method="paper").step(q)


def test_a_subclass_that_forms_its_own_rows_is_taken_by_its_rows(samm_chain):
    """The shortcut skips the rows, so a subclass with its own rows gets the definition, J^T xdot."""

    class SlowPosture(Posture):
        def compute_equality(self, state):
            equality = super().compute_equality(state)
            return equality._replace(xdot=0.5 * equality.xdot)

    state = vlink.State(samm_chain).update(samm_chain.configuration(samm_chain.robot.neutral() + 0.1, [0.2, -0.1, 2.0]))
    plain, slow = Posture(samm_chain, gain=1.0), SlowPosture(samm_chain, gain=1.0)
    np.testing.assert_allclose(slow.joint_space_motion(state), 0.5 * plain.joint_space_motion(state), rtol=0, atol=1e-15)
    assert np.abs(plain.joint_space_motion(state)).max() > 0.05


class _Pushing(Posture):
    """A joint-space task whose motion is fixed (a user's task may give anything)."""

    def __init__(self, chain, motion, name="pushing"):
        super().__init__(chain, name=name)
        self.motion = np.asarray(motion, dtype=float)

    def joint_space_motion(self, state):
        return self.motion.copy()


def test_the_paper_levels_are_the_sums_of_eqs_12_and_20_read_only_and_their_own(samm_chain):
    q = samm_chain.configuration(samm_chain.robot.neutral() + 0.1, [0.2, -0.1, 2.0])
    state = vlink.State(samm_chain).update(q)
    closure, tracking, posture = TargetClosure(samm_chain), Tracking(samm_chain, range_goal=1.5), Posture(samm_chain)
    push = _Pushing(samm_chain, np.linspace(-1.0, 1.0, state.nv))
    stack = TaskStack([closure, tracking, [posture, push]])
    closure_rows, eq12, eq20 = stack.paper_levels(state)
    equality = closure.compute_equality(state)
    np.testing.assert_array_equal(closure_rows.A, equality.J)
    np.testing.assert_array_equal(closure_rows.b, equality.xdot)
    np.testing.assert_array_equal(eq12.b, posture.joint_space_motion(state) + push.motion)
    np.testing.assert_array_equal(eq20.b, tracking.joint_space_motion(state))
    for level in (closure_rows, eq12, eq20):
        assert level.C.shape == (0, state.nv) and level.d.shape == (0,)
        for array in (level.A, level.b):
            assert not array.flags.writeable
    # The closure's rows are a copy: the state's Jacobian stays writable and its own.
    assert not np.shares_memory(closure_rows.A, state.target_jacobian(0))
    # A second call gives new levels; the first keep their numbers.
    kept = eq12.b.copy()
    push.motion = -push.motion
    again = stack.paper_levels(state)[1]
    np.testing.assert_array_equal(eq12.b, kept)
    np.testing.assert_array_equal(again.b, posture.joint_space_motion(state) + push.motion)


def test_a_non_finite_joint_space_motion_is_refused_naming_its_level(samm_chain):
    state = vlink.State(samm_chain).update(samm_chain.configuration(samm_chain.robot.neutral(), [0.2, -0.1, 2.0]))
    for bad in (np.nan, np.inf):
        motion = np.zeros(state.nv)
        motion[3] = bad
        stack = TaskStack([TargetClosure(samm_chain), _Pushing(samm_chain, motion)])
        with pytest.raises(vlink.InvalidInput, match="eq12_xi"):
            stack.paper_levels(state)


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
def test_finite_motions_whose_sum_overflows_are_taken_as_they_are(samm_chain):
    """The one-sum finiteness test overflows on these; the checked path then accepts them."""
    state = vlink.State(samm_chain).update(samm_chain.configuration(samm_chain.robot.neutral(), [0.2, -0.1, 2.0]))
    motion = np.zeros(state.nv)
    motion[:2] = 1e308
    stack = TaskStack([TargetClosure(samm_chain), _Pushing(samm_chain, motion)])
    np.testing.assert_array_equal(stack.paper_levels(state)[1].b, motion)


def _limits_motion_by_its_definition(limits, q, nv):
    """Each joint within the margin of a limit pulled back to the margin at the gain, in the tests' own words."""
    motion = np.zeros(nv)
    gain = 1.0 if limits.gain is None else limits.gain
    for q_column, v_column, low, high in zip(limits.q_columns, limits.v_columns, limits.lower, limits.upper):
        value = q[q_column]
        if value < low + limits.margin:
            motion[v_column] = gain * ((low + limits.margin) - value)
        elif value > high - limits.margin:
            motion[v_column] = gain * ((high - limits.margin) - value)
    return motion


@pytest.mark.parametrize("margin", [0.0, 0.1, 50.0])  # 50: wider than any joint's half range (the limits cross)
@pytest.mark.parametrize("gain", [1.0, 2.5, None])
def test_joint_limits_motion_is_its_definition_at_every_margin(samm_chain, margin, gain):
    from factories import rng_for

    limits = JointLimits(samm_chain, gain=gain, margin=margin)
    rng = rng_for(11)
    for _ in range(30):
        q = samm_chain.neutral()
        spread = (limits.upper - limits.lower) * rng.uniform(-0.1, 1.1, limits.lower.size)
        q[limits.q_columns] = limits.lower + spread
        state = vlink.State(samm_chain).update(q)
        np.testing.assert_allclose(limits.joint_space_motion(state), _limits_motion_by_its_definition(limits, q, state.nv),
                                   rtol=0.0, atol=1e-14)
    # A new margin and new limits are taken at once (the inner limits are made again).
    limits.margin = 0.2
    limits.lower = limits.lower + 0.05
    np.testing.assert_allclose(limits.joint_space_motion(state), _limits_motion_by_its_definition(limits, q, state.nv),
                               rtol=0.0, atol=1e-14)
    with pytest.raises(ValueError):
        limits.upper[0] = 0.0  # read-only: a change is a new array
