"""TaskStack.build: a step's rows gathered once, each level a read-only view of its part.

The levels must be exactly what each level's tasks give, stacked (the definition, formed
here by hand), on states of bundled runs; malformed or non-finite rows still get the typed
error naming the level, and rows a task gives as lists or integers are still taken.
"""

from __future__ import annotations

import numpy as np
import pytest

import vlink
from vlink.scenario import bundled_scenario
from vlink.scenario.build import build
from vlink.tasks import Equality, Task, TaskStack


def _by_hand(stack: TaskStack, state, dt: float, inequalities: bool):
    """Per level (A, b, C, d, activation) stacked from its tasks, as the docstring of build() says."""
    levels = []
    for level in stack.levels:
        A, b, C, d, h = [], [], [], [], []
        for task in level:
            if task.gives_inequality and (inequalities or not task.gives_equality):
                inequality = task.compute_inequality(state, dt)
                C.append(inequality.C)
                d.append(inequality.d)
            else:
                equality = task.compute_equality(state)
                A.append(equality.J)
                b.append(equality.xdot)
                h.append(np.ones(equality.J.shape[0]) if equality.activation is None else equality.activation)
        nv = state.nv
        levels.append((np.vstack(A) if A else np.zeros((0, nv)), np.concatenate(b) if b else np.zeros(0),
                       np.vstack(C) if C else np.zeros((0, nv)), np.concatenate(d) if d else np.zeros(0),
                       np.concatenate(h) if h else np.zeros(0)))
    return levels


@pytest.mark.parametrize("method", ["priority", "hqp"])
def test_the_levels_are_the_tasks_rows_stacked(method):
    # The first 8 s: the line of sight's first close pairs come near 6.8 s.
    built = build(bundled_scenario("samm-visibility").with_overrides(duration=8.0), method)
    simulation, controller = built.simulation, built.controller
    inequalities, proximity_rows = method == "hqp", 0
    for k in range(simulation.steps):
        simulation.step(k)
        if k % 20:
            continue
        state = controller.state
        levels = controller.stack.build(state, controller.dt, inequalities=inequalities)
        expected = _by_hand(controller.stack, state, controller.dt, inequalities)
        assert [level.name for level in levels] == controller.stack.level_names()
        for level, (A, b, C, d, h) in zip(levels, expected):
            for got, want in ((level.A, A), (level.b, b), (level.C, C), (level.d, d), (level.activation, h)):
                np.testing.assert_array_equal(got, want)
                assert not got.flags.writeable
        proximity_rows += sum(level.n_eq + level.n_in for level in levels if "visibility" in level.name)
        # The levels own their numbers: a task's next rows do not reach them.
        before = [level.A.copy() for level in levels]
        controller.stack.build(controller.state.update(state.q + 1e-3, 0.0), controller.dt, inequalities)
        assert all(np.array_equal(level.A, kept) for level, kept in zip(levels, before))
        controller.state.update(state.q - 1e-3, 0.0)
    assert proximity_rows > 0  # the varying-size level was exercised


class _Given(Task):
    """A task that gives fixed rows (of any type), to feed build() what a user's task might."""

    def __init__(self, chain, J, xdot, activation=None, name="given"):
        super().__init__(chain, name)
        self.rows = (J, xdot, activation)

    def compute_equality(self, state):
        return Equality(*self.rows)


@pytest.fixture()
def state(samm_chain):
    return vlink.State(samm_chain).update(samm_chain.neutral())


def test_a_non_finite_row_is_refused_naming_its_level(samm_chain, state):
    nv = state.nv
    stack = TaskStack([_Given(samm_chain, np.eye(nv)[:2], np.array([0.0, np.nan]), name="bad")])
    with pytest.raises(vlink.InvalidInput, match="bad"):
        stack.build(state, 0.01, inequalities=False)
    stack = TaskStack([_Given(samm_chain, np.eye(nv)[:2], np.zeros(2), np.array([0.5, 1.5]), name="h")])
    with pytest.raises(vlink.InvalidInput, match="activation"):
        stack.build(state, 0.01, inequalities=False)


def test_rows_of_the_wrong_size_are_refused(samm_chain, state):
    nv = state.nv
    stack = TaskStack([_Given(samm_chain, np.eye(nv)[:2], np.zeros(3), name="short")])
    with pytest.raises(vlink.InvalidInput, match="short"):
        stack.build(state, 0.01, inequalities=False)


def test_rows_given_as_lists_of_integers_are_taken_as_numbers(samm_chain, state):
    nv = state.nv
    J = [[1 if column == row else 0 for column in range(nv)] for row in range(2)]
    stack = TaskStack([_Given(samm_chain, J, [3, 4], name="lists"),
                       _Given(samm_chain, np.eye(nv)[2:4], np.array([1.0, 2.0]), name="arrays")])
    first, second = stack.build(state, 0.01, inequalities=False)
    np.testing.assert_array_equal(first.A, np.eye(nv)[:2])
    np.testing.assert_array_equal(first.b, [3.0, 4.0])
    assert first.A.dtype == float and first.b.dtype == float
    np.testing.assert_array_equal(second.b, [1.0, 2.0])


def test_a_renamed_task_renames_its_level_at_the_next_build(samm_chain, state):
    nv = state.nv
    first, second = _Given(samm_chain, np.eye(nv)[:2], np.zeros(2), name="a"), \
        _Given(samm_chain, np.eye(nv)[2:4], np.zeros(2), name="b")
    stack = TaskStack([first, second])
    assert [level.name for level in stack.build(state, 0.01, inequalities=False)] == ["a", "b"]
    second.name = "renamed"
    assert [level.name for level in stack.build(state, 0.01, inequalities=False)] == ["a", "renamed"]
    assert stack.level_names() == ["a", "renamed"]
    stack.level_names().append("not kept")  # a fresh list each time: the stack's own labels stay
    assert stack.level_names() == ["a", "renamed"]
