r"""The built-in tasks' rows for ``hqp``, compiled: a whole stack's rows in one call (:mod:`vlink.tasks.compiled_assembly`).

:func:`stack_rows` writes, in stack order, every equality row into ``eq_rows`` / ``eq_rhs`` and every
inequality row into ``in_rows`` / ``in_rhs``, the rows :meth:`vlink.TaskStack.build` gathers from
the tasks' ``compute_equality`` / ``compute_inequality`` with ``inequalities=True``, with their
operations in their order (so the same numbers, bit for bit: tests/test_compiled_assembly.py):

- :class:`~vlink.tasks.TargetClosure` (eq. 3): :math:`J_t` and :math:`\dot X_t - k (p - p^*)`;
- :class:`~vlink.tasks.Tracking`: the selected virtual joints' rows and :math:`-k (q_s - q_s^*)`;
- :class:`~vlink.tasks.Posture`: the robot's identity rows and :math:`-k (q \ominus q_{ref})` (the
  Lie-group difference computed by Pinocchio before the call);
- :class:`~vlink.tasks.JointLimits`, inequality form: :math:`\pm \dot q_i \le k \max(\cdot, 0)`;
- :class:`~vlink.tasks.ProximityTask`, damper form: :math:`-v^T J_H \dot\Phi \le k (L - L_s) +
  \dot L_{obs}` for its active pairs (its kind, :math:`L < L_i`, a line of sight's not at the camera end).

Each task is a row of ``tasks``: ``(kind, first int, int count, first float)`` into ``ints`` (its
columns) and ``floats`` (its parameters, gathered by the caller at each step, so a changed gain or
goal is seen). This module imports numba: :mod:`vlink.tasks.compiled_assembly` imports it when a
stack first takes the compiled path.
"""

from __future__ import annotations

import math

import numpy as np

from vlink.compiled import kernel
from vlink.geometry.close_pairs import LINE_OF_SIGHT_PAIR, ROBOT_PAIR

# tasks[:, 0]: the task's kind.
CLOSURE, TRACKING, POSTURE, JOINT_LIMITS, PROXIMITY = 0, 1, 2, 3, 4
# A proximity task's pair kind (floats[first]) and a pair's kind (pairs[:, 0], the distance engine's codes:
# vlink.geometry.close_pairs); by their names.
ROBOT, LINE_OF_SIGHT, ALL = ROBOT_PAIR, LINE_OF_SIGHT_PAIR, 2
PAIR_KINDS = {"robot": ROBOT, "line_of_sight": LINE_OF_SIGHT, "all": ALL}


@kernel
def stack_rows(q: np.ndarray, tasks: np.ndarray, ints: np.ndarray, floats: np.ndarray, levels: np.ndarray,
               target_jacobian: np.ndarray, target_position: np.ndarray, posture_difference: np.ndarray,
               pair_rows: np.ndarray, pairs: np.ndarray, camera_end: float, dt: float, eq_rows: np.ndarray,
               eq_rhs: np.ndarray, in_rows: np.ndarray, in_rhs: np.ndarray, level_inequalities: np.ndarray) -> int:
    """The module docstring's rows; returns the number of inequality rows written (the equality rows'
    count is the layout's), or -1 when a row is not finite (the Python path then decides and names it).
    ``levels[t]`` is task ``t``'s level; ``level_inequalities`` gets each level's inequality row count.
    ``pairs`` holds per close pair its kind, distance, obstacle rate and fraction (0 where it has none)."""
    nv = eq_rows.shape[1]
    e = 0
    p = 0
    for k in range(level_inequalities.size):
        level_inequalities[k] = 0
    for t in range(tasks.shape[0]):
        kind, first, count, at = tasks[t, 0], tasks[t, 1], tasks[t, 2], tasks[t, 3]
        if kind == CLOSURE:  # floats: gain, set?, target velocity (count), set position (count)
            gain, has_target = floats[at], floats[at + 1] != 0.0
            for i in range(count):
                for j in range(nv):
                    eq_rows[e + i, j] = target_jacobian[i, j]
                rate = floats[at + 2 + i]
                if gain > 0.0 and has_target:
                    rate = rate - gain * (target_position[i] - floats[at + 2 + count + i])
                eq_rhs[e + i] = rate
            e += count
        elif kind == TRACKING:  # ints: q columns, v columns; floats: gain, goals
            gain = floats[at]
            for i in range(count):
                for j in range(nv):
                    eq_rows[e + i, j] = 0.0
                eq_rows[e + i, ints[first + count + i]] = 1.0
                eq_rhs[e + i] = -gain * (q[ints[first + i]] - floats[at + 1 + i])
            e += count
        elif kind == POSTURE:  # count: the robot's nv; floats: gain
            gain = floats[at]
            for i in range(count):
                for j in range(nv):
                    eq_rows[e + i, j] = 0.0
                eq_rows[e + i, i] = 1.0
                eq_rhs[e + i] = -gain * posture_difference[i]
            e += count
        elif kind == JOINT_LIMITS:  # ints: q columns, v columns; floats: gain (nan: 1/dt), lower, upper
            given = floats[at]
            gain = 1.0 / dt if math.isnan(given) else min(given, 1.0 / dt)
            for i in range(count):
                value, column = q[ints[first + i]], ints[first + count + i]
                for j in range(nv):
                    in_rows[p + i, j] = 0.0
                    in_rows[p + count + i, j] = 0.0
                in_rows[p + i, column] = 1.0
                in_rows[p + count + i, column] = -1.0
                in_rhs[p + i] = max(floats[at + 1 + count + i] - value, 0.0) * gain
                in_rhs[p + count + i] = max(value - floats[at + 1 + i], 0.0) * gain
            p += 2 * count
            level_inequalities[levels[t]] += 2 * count
        else:  # PROXIMITY; floats: pair kind, influence, safety, gain
            wanted, influence, safety, gain = int(floats[at]), floats[at + 1], floats[at + 2], floats[at + 3]
            for s in range(pairs.shape[0]):
                kind_of, distance = int(pairs[s, 0]), pairs[s, 1]
                if not (wanted == ALL or kind_of == wanted):
                    continue
                if not distance < influence:
                    continue
                if kind_of == LINE_OF_SIGHT and pairs[s, 3] <= camera_end:
                    continue
                for j in range(nv):
                    in_rows[p, j] = -pair_rows[s, j]
                in_rhs[p] = gain * (distance - safety) + pairs[s, 2]
                p += 1
                level_inequalities[levels[t]] += 1
    # Every entry finite, or the Python path's test (a sum of them) sends the step to its checked path.
    if not (_finite(eq_rows, eq_rhs, e) and _finite(in_rows, in_rhs, p)):
        return -1
    return p


@kernel
def _finite(rows: np.ndarray, rhs: np.ndarray, count: int) -> bool:
    """Whether the first ``count`` rows and right-hand sides are all finite."""
    for r in range(count):
        if not math.isfinite(rhs[r]):
            return False
        for j in range(rows.shape[1]):
            if not math.isfinite(rows[r, j]):
                return False
    return True


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernel with a step's argument types (``q`` read-only, as
    the state holds it; the rest made by the caller)."""
    q = np.zeros(2)
    q.setflags(write=False)
    tasks = np.array([[POSTURE, 0, 2, 0]], dtype=np.int64)
    pair_rows, pairs = np.zeros((0, 2)), np.zeros((0, 4))  # read-only, as ClosePairs holds them
    pair_rows.setflags(write=False)
    pairs.setflags(write=False)
    stack_rows(q, tasks, np.zeros(0, dtype=np.int64), np.ones(1), np.zeros(1, dtype=np.int64), np.zeros((0, 2)),
               np.zeros(0), np.zeros(2), pair_rows, pairs, 1e-3, 0.01, np.empty((2, 2)), np.empty(2),
               np.empty((0, 2)), np.empty(0), np.zeros(1, dtype=np.int64))
