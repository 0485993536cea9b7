"""hqp's compiled assembly of built-in tasks (vlink.tasks.compiled_assembly) against the Python path.

``TaskStack.build(..., inequalities=True)`` on a stack of built-in tasks writes every row in one
kernel call; the levels must be the Python path's (the tasks' ``compute_*`` gathered and stacked) bit
for bit: every array's bytes, shape and writability, every name and activation. On whole runs of the
bundled scenarios (spatial and planar closures, both proximity kinds, the UR5 and the Panda), with
the tasks' parameters changed between steps (gains, goals, limits, safety, the target set and
unset); a stack it does not write (a subclass, two closures, another proximity form) takes the
Python path; a bad ``dt`` or rows that are not finite give the Python path's errors.
"""

from __future__ import annotations

import numpy as np
import pytest

import vlink
from vlink.scenario import bundled_scenario
from vlink.scenario.build import build
from vlink.scenario.load import loads_scenario
from vlink.tasks import ProximityTask, Tracking, compiled_assembly
from vlink.tasks.stack import TaskStack
from test_any_robot import PANDA, UR5


def _python_levels(stack: TaskStack, state: vlink.State, dt: float) -> list[vlink.Level]:
    rows = stack._rows(state, dt, True)
    levels = rows.levels() if rows is not None else None
    return stack._checked_levels(state, dt, True) if levels is None else levels


def _assert_same_levels(got: list[vlink.Level], want: list[vlink.Level]) -> None:
    assert len(got) == len(want)
    for a, b in zip(got, want):
        assert a.name == b.name
        for key in ("A", "b", "C", "d", "activation"):
            x, y = getattr(a, key), getattr(b, key)
            assert (x.dtype, x.shape, x.flags.writeable) == (y.dtype, y.shape, y.flags.writeable), (a.name, key)
            assert x.tobytes() == y.tobytes(), (a.name, key)


def _compare_run(built, steps: int, change=None) -> int:
    controller = built.controller
    stack = controller.stack
    plan = stack._compiled_plan()
    assert plan is not None  # a stack of built-in tasks
    compared = 0
    for k in range(steps):
        built.simulation.step(k)
        if change is not None:
            change(stack, k)
        got = stack.build(controller.state, controller.dt, inequalities=True)
        _assert_same_levels(got, _python_levels(stack, controller.state, controller.dt))
        compared += 1
    return compared


@pytest.mark.parametrize("name", ["samm-visibility", "planar-visibility"])
def test_a_bundled_run_s_levels_are_the_python_path_s(name):
    built = build(bundled_scenario(name).with_overrides(duration=2.0), "hqp")
    assert _compare_run(built, built.simulation.steps) == built.simulation.steps


@pytest.mark.parametrize("text", [UR5, PANDA], ids=["ur5", "panda"])
def test_other_robots_levels_are_the_python_path_s(text):
    """The UR5 and the Panda of tests/test_any_robot.py with samm-visibility's stack (as benchmarks/peers.py
    runs them: their own stacks hold a Search, which the compiled assembly does not write)."""
    tasks = []
    for task in bundled_scenario("samm-visibility").to_dict()["tasks"]:
        task = dict(task)
        task.pop("q_ref", None)  # the posture's reference: this robot's q0
        tasks.append(task)
    scenario = loads_scenario(text).with_overrides({"tasks": tasks, "target.estimator.search": False})
    built = build(scenario.with_overrides(duration=0.6), "hqp")
    _compare_run(built, built.simulation.steps)
    searching = build(loads_scenario(text).with_overrides(duration=0.1), "hqp")  # its own stack: the Python path
    assert searching.controller.stack._compiled_plan() is None


def test_parameters_changed_between_steps_are_seen():
    """Every parameter the kernel reads is read at each step: gains, goals, limits, proximity
    distances and gains, the closure's target set and unset."""
    built = build(bundled_scenario("samm-visibility").with_overrides(duration=0.8), "hqp")
    rng = np.random.default_rng(3)

    def change(stack, k):
        for task in stack.tasks:
            if hasattr(task, "gain") and task.gain is not None:
                task.gain = float(rng.uniform(0.2, 3.0))
            if isinstance(task, Tracking):
                task.goal = task.goal + rng.uniform(-0.05, 0.05, task.goal.size)
            if isinstance(task, vlink.JointLimits):
                task.lower, task.upper = task.lower - 0.01, task.upper + 0.01
                task.lower.setflags(write=False)
                task.upper.setflags(write=False)
                task.gain = None if k % 3 == 0 else task.gain
            if isinstance(task, ProximityTask):
                task.safety = float(rng.uniform(0.01, 0.05))
                task.influence = float(rng.uniform(0.3, 0.6))
            if isinstance(task, vlink.TargetClosure):
                task.set_target_position(None if k % 2 else rng.uniform(-1.0, 1.0, 3))

    _compare_run(built, built.simulation.steps, change)


class _OwnTracking(Tracking):
    """A user's tracking task: the compiled assembly must not bypass its rows."""

    def compute_equality(self, state):
        equality = super().compute_equality(state)
        return type(equality)(2.0 * equality.J, equality.xdot)


def _samm_stack(chain, *extra_levels):
    return TaskStack([vlink.TargetClosure(chain), [vlink.Visibility(chain, form="damper")], *extra_levels,
                      vlink.Posture(chain)])


def test_stacks_it_does_not_write_take_the_python_path(samm_chain):
    q = samm_chain.neutral()
    state = vlink.State(samm_chain, distances=vlink.DistanceQuery(samm_chain, vlink.World([]))).update(q)
    own = _samm_stack(samm_chain, _OwnTracking(samm_chain, range_goal=1.5))
    assert own._compiled_plan() is None
    assert own.build(state, 0.01)[2].A.max() == 2.0  # the subclass's own rows
    two_closures = TaskStack([vlink.TargetClosure(samm_chain), vlink.TargetClosure(samm_chain, name="again")])
    assert two_closures._compiled_plan() is None
    distance_form = _samm_stack(samm_chain, ProximityTask(samm_chain, "robot", form="distance"))
    assert distance_form._compiled_plan() is not None  # the plan is made, but no step takes it
    assert compiled_assembly.compiled_levels(distance_form._compiled_plan(), distance_form._labels(), state,
                                             0.01) is None
    _assert_same_levels(distance_form.build(state, 0.01), _python_levels(distance_form, state, 0.01))


def test_a_bad_dt_and_rows_that_are_not_finite_give_the_python_path_s_errors(samm_chain):
    stack = _samm_stack(samm_chain, Tracking(samm_chain, range_goal=1.5), vlink.JointLimits(samm_chain, gain=None))
    state = vlink.State(samm_chain, distances=vlink.DistanceQuery(samm_chain, vlink.World([]))).update(
        samm_chain.neutral())
    assert stack._compiled_plan() is not None
    for dt in (0.0, -1.0, float("nan")):
        with pytest.raises(vlink.InvalidInput) as compiled:
            stack.build(state, dt)
        with pytest.raises(vlink.InvalidInput) as python:
            _python_levels(stack, state, dt)
        assert str(compiled.value) == str(python.value)
    stack.tasks[2].gain = float("nan")  # the tracking task's: its rows' right-hand side is NaN
    with pytest.raises(vlink.InvalidInput) as compiled:
        stack.build(state, 0.01)
    with pytest.raises(vlink.InvalidInput) as python:
        _python_levels(stack, state, 0.01)
    assert str(compiled.value) == str(python.value)


def test_one_compiled_version_over_a_run():
    from vlink.tasks import assembly_kernels

    built = build(bundled_scenario("samm-visibility").with_overrides(duration=0.3), "hqp")
    for k in range(built.simulation.steps):
        built.simulation.step(k)
    assert len(assembly_kernels.stack_rows.signatures) == 1


def test_mixed_levels_and_several_tasks_of_a_kind(samm_chain):
    """Equality and inequality tasks sharing a level, a partial tracking selection, two joint-limit tasks
    and three proximity tasks (robot, line of sight, all), on random samm states near a world of obstacles."""
    world = vlink.World([vlink.Cylinder(0.12, 2.0, position=(1.2, 0.0, 1.0), name="pillar"),
                         vlink.Sphere(0.15, position=(0.7, -0.4, 1.1), name="ball")])
    engine = vlink.DistanceQuery(samm_chain, world, influence=0.8, line_of_sight_radius=0.02)
    stack = TaskStack([
        [vlink.TargetClosure(samm_chain, gain=0.5), ProximityTask(samm_chain, "robot", form="damper", name="robot")],
        [Tracking(samm_chain, range_goal=1.2, select=("pan", "range")),
         vlink.JointLimits(samm_chain, gain=None, name="limits"),
         ProximityTask(samm_chain, "line_of_sight", form="damper", influence=0.6, name="sight")],
        [ProximityTask(samm_chain, "all", form="damper", influence=0.7, safety=0.1, name="every pair"),
         vlink.JointLimits(samm_chain, gain=2.0, margin=0.2, include_virtual=True, name="virtual limits")],
        vlink.Posture(samm_chain, gain=0.3),
    ])
    assert stack._compiled_plan() is not None
    rng = np.random.default_rng(8)
    q0 = np.r_[0.0, 0.15005, 0.0, np.radians([0, 70, -193, 0, 33, -90])]
    active = 0
    for _ in range(30):
        q_robot = q0 + rng.uniform(-0.6, 0.6, q0.shape)
        camera = samm_chain.camera_pose(q_robot)
        q = samm_chain.configuration(q_robot, camera.act(np.r_[rng.uniform(-0.4, 0.4, 2), rng.uniform(0.6, 3.0)]))
        state = vlink.State(samm_chain, distances=engine).update(q)
        stack.tasks[0].set_target_position(camera.act(np.r_[0.0, 0.0, 1.0]) if rng.random() < 0.5 else None)
        got = stack.build(state, 0.02)
        _assert_same_levels(got, _python_levels(stack, state, 0.02))
        limit_rows = sum(2 * task.q_columns.size for task in stack.tasks if isinstance(task, vlink.JointLimits))
        active += sum(level.n_in for level in got) - limit_rows  # the proximity tasks' rows
    assert active > 0  # some states have close pairs: the proximity rows are compared too
