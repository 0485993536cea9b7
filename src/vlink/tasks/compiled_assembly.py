r"""``hqp``'s assembly of a stack of built-in tasks in one compiled call.

:meth:`vlink.TaskStack.build` with ``inequalities=True`` gathers each task's rows from its
``compute_equality`` / ``compute_inequality``: a handful of numpy calls per task, then the stacking.
For a stack made only of the built-in tasks whose rows :mod:`vlink.tasks.assembly_kernels` writes
(one :class:`~vlink.tasks.TargetClosure` at most, one :class:`~vlink.tasks.Posture` at most, any
:class:`~vlink.tasks.Tracking`, :class:`~vlink.tasks.JointLimits` and damper-form
:class:`~vlink.tasks.ProximityTask`, each of exactly its class, so that no subclass's own rows are
bypassed), :func:`plan_of` makes a plan once per layout of the stack and :func:`compiled_levels`
builds the step's levels from it: the tasks' current parameters gathered, the close pairs read
once, Pinocchio's posture difference, then one kernel call writes every row into the stack's two
arrays (every equality row, then every inequality row, as the Python path stacks them), and the
levels are views of them. The same levels bit for bit (tests/test_compiled_assembly.py); any other
stack, or a step whose rows are not finite, takes the Python path, which names what is wrong.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from vlink.geometry.close_pairs import ClosePairs
from vlink.model.state import State
from vlink.solvers.levels import Level, stacked_levels
from vlink.tasks.closure_task import TargetClosure
from vlink.tasks.joint_limits_task import JointLimits
from vlink.tasks.posture_task import Posture
from vlink.tasks.proximity_forms import DamperForm
from vlink.tasks.task import Task
from vlink.tasks.tracking_task import Tracking
from vlink.tasks.visibility_task import CAMERA_END_FRACTION, ObstacleAvoidance, ProximityTask, Visibility
from vlink.validation import as_float

# The classes whose rows the kernel writes (each exactly: a subclass may override its rows).
_WRITTEN = frozenset({TargetClosure, Tracking, Posture, JointLimits, ProximityTask, Visibility, ObstacleAvoidance})


class Plan(NamedTuple):
    """What a layout of the stack fixes: the tasks in stack order with their kinds and levels, their
    columns, each level's equality row count, and the tasks the step reads."""

    tasks: tuple[Task, ...]
    kinds: np.ndarray  # (tasks, 4): kind, first int, int count, first float (set at each step)
    ints: np.ndarray
    levels: np.ndarray  # each task's level
    equalities: list[int]  # per level
    closure: TargetClosure | None
    posture: Posture | None
    proximity: tuple[ProximityTask, ...]
    joint_limit_rows: int  # every JointLimits task's rows (2 per joint)
    kernels: Any


def plan_of(levels: tuple[tuple[Task, ...], ...]) -> Plan | None:
    """The compiled assembly's plan of a stack's ``levels``, or ``None`` when a task is not one it writes
    (numba is loaded, and the kernel compiled, only for a stack it writes)."""
    tasks: list[Task] = []
    closures = postures = 0
    for level in levels:
        for task in level:
            kind = type(task)  # exactly the class: a subclass may give other rows
            if kind not in _WRITTEN:
                return None
            closures += kind is TargetClosure
            postures += kind is Posture
            tasks.append(task)
    if not tasks or closures > 1 or postures > 1:
        return None
    from vlink.tasks import assembly_kernels as kernels

    kinds: list[tuple[int, int, int, int]] = []
    ints: list[int] = []
    owners: list[int] = []
    equalities: list[int] = []
    closure: TargetClosure | None = None
    posture: Posture | None = None
    proximity: list[ProximityTask] = []
    joint_limit_rows = 0
    for index, level in enumerate(levels):
        rows = 0
        for task in level:
            if isinstance(task, TargetClosure):
                closure = task
                kinds.append((kernels.CLOSURE, 0, task.dim, 0))
                rows += task.dim
            elif isinstance(task, Tracking):
                kinds.append((kernels.TRACKING, len(ints), task.q_columns.size, 0))
                ints += [*task.q_columns.tolist(), *task.v_columns.tolist()]
                rows += task.q_columns.size
            elif isinstance(task, Posture):
                posture = task
                kinds.append((kernels.POSTURE, 0, task.chain.robot_nv, 0))
                rows += task.chain.robot_nv
            elif isinstance(task, JointLimits):
                kinds.append((kernels.JOINT_LIMITS, len(ints), task.q_columns.size, 0))
                ints += [*task.q_columns.tolist(), *task.v_columns.tolist()]
                joint_limit_rows += 2 * task.q_columns.size
            elif isinstance(task, ProximityTask):
                proximity.append(task)
                kinds.append((kernels.PROXIMITY, 0, 0, 0))
            owners.append(index)
        equalities.append(rows)
    kernels.warm_up()
    return Plan(tuple(tasks), np.array(kinds, dtype=np.int64).reshape(len(kinds), 4), np.array(ints, dtype=np.int64),
                np.array(owners, dtype=np.int64), equalities, closure, posture, tuple(proximity), joint_limit_rows,
                kernels)


def compiled_levels(plan: Plan, names: tuple[str, ...], state: State, dt: float) -> list[Level] | None:
    """The step's levels from ``plan``, or ``None`` where the Python path must decide (a proximity task no
    longer in its damper form, rows that are not finite)."""
    chain = plan.tasks[0].chain
    if state.chain is not chain and state.model is not chain.model:
        return None  # the tasks' check_state names the mismatch
    dt = as_float("dt", dt, positive=True)  # JointLimits' check, and its error, as on the Python path
    floats: list[float] = []
    kinds = plan.kinds.copy()
    pair_kinds = plan.kernels.PAIR_KINDS
    for row, task in enumerate(plan.tasks):  # each of exactly its class (plan_of)
        kinds[row, 3] = len(floats)
        if isinstance(task, TargetClosure):
            target = task.target_position
            floats += [task.gain, 0.0 if target is None else 1.0, *task.target_velocity.tolist(),
                       *(task.target_velocity.tolist() if target is None else target.tolist())]
        elif isinstance(task, Tracking):
            floats += [task.gain, *task.goal.tolist()]
        elif isinstance(task, Posture):
            floats.append(task.gain)
        elif isinstance(task, JointLimits):
            if task.q_columns.size != kinds[row, 2]:
                return None
            floats += [math.nan if task.gain is None else task.gain, *task.lower.tolist(), *task.upper.tolist()]
        elif isinstance(task, ProximityTask):
            if type(task.form_model) is not DamperForm:  # another form since the plan was made
                return None
            floats += [pair_kinds[task.pair_kind], task.influence, task.safety, task.gain]
    nv = state.nv
    # The close pairs' rate rows and, per pair, its kind, distance, obstacle rate and fraction (0 where
    # it has none: active_pairs' rule), as the engine gave them (vlink.geometry.close_pairs: its records
    # are not made), or made from the records of an engine that gives only those.
    pairs = state.close_pairs
    if pairs is None:
        pairs = ClosePairs.of_records(state.proximities, nv)
    count = len(pairs)
    pair_rows, pair_values = pairs.rows, pairs.values
    closure, posture = plan.closure, plan.posture
    if closure is not None:  # copies, as the task's compute_equality reads them
        jacobian, position = state.target_jacobian(closure.link_index), state.target_position(closure.link_index)
    else:
        jacobian, position = _NO_JACOBIAN, _NO_VECTOR
    difference = _NO_VECTOR if posture is None else \
        pin.difference(posture.chain.robot.model, posture.q_ref, state.q[: posture.chain.robot_nq])
    equalities = sum(plan.equalities)
    most = plan.joint_limit_rows + count * len(plan.proximity)
    rows, rhs = np.empty((equalities + most, nv)), np.empty(equalities + most)
    inequalities_of = np.empty(len(plan.equalities), dtype=np.int64)
    written = plan.kernels.stack_rows(
        state.q, kinds, plan.ints, np.array(floats), plan.levels, jacobian, position, difference, pair_rows,
        pair_values, CAMERA_END_FRACTION, dt, rows[:equalities], rhs[:equalities], rows[equalities:],
        rhs[equalities:], inequalities_of)
    if written < 0:  # a row not finite: the Python path's checked levels name it
        return None
    rows, rhs = rows[: equalities + written], rhs[: equalities + written]
    rows.setflags(write=False)
    rhs.setflags(write=False)
    return stacked_levels(rows, rhs, equalities, names,
                          [(m, p, False) for m, p in zip(plan.equalities, inequalities_of.tolist())])


_NO_JACOBIAN = np.zeros((0, 0))
_NO_VECTOR = np.zeros(0)
