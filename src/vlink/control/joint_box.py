"""The one-step joint box, compiled (:mod:`vlink.compiled`): hqp's bounds, the closed-form laws' check and the command's velocity limits, one call each per step.

:func:`step_bounds` writes ``hqp``'s hard bounds (:meth:`~vlink.Controller.bounds`): the position
limits over one step, the robot's velocity limits, and 0 inside both (so that they stay feasible).

After a ``paper`` or ``priority`` solve the controller saturates in the null space (SNS,
:meth:`~vlink.Controller._saturate`) while the worst joint of the one-step box
``(l - q)/dt <= q_dot <= (u - q)/dt`` is past it. Most steps no joint is, and
:func:`past_the_box` answers that in one call; when it says one is, the controller's
numpy loop runs as before (and finds the same worst joint: the same operations).

:func:`limited_rates` scales the command's robot rates into the velocity limits
(:attr:`~vlink.Command.scale`) and clips them, for every method.
"""

from __future__ import annotations

import math

import numpy as np

from vlink.compiled import kernel


@kernel
def past_the_box(x: np.ndarray, q: np.ndarray, q_index: np.ndarray, v_index: np.ndarray, low: np.ndarray,
                 high: np.ndarray, finite_low: np.ndarray, finite_high: np.ndarray, dt: float,
                 tolerance: float) -> bool:
    """Whether the saturation's first pass would fix a joint: ``x`` finite on the box's joints, and the
    joint of largest excess (the first, as ``np.argmax``) past its bound by more than ``tolerance
    (1 + max(-lower, upper))``. The box's bounds are ``Controller._joint_bounds``' (0 at most from
    below, 0 at least from above, infinite where a limit is); joints unlimited both ways are not in it."""
    worst, worst_excess, worst_size = -1, -math.inf, 0.0
    for k in range(q_index.size):
        value = q[q_index[k]]
        lower = min((low[k] - value) / dt, 0.0) if finite_low[k] else -math.inf
        upper = max((high[k] - value) / dt, 0.0) if finite_high[k] else math.inf
        if not (math.isfinite(lower) or math.isfinite(upper)):
            continue
        command = x[v_index[k]]
        if not math.isfinite(command):
            return False  # the loop's first pass stops at a non-finite command
        excess = max(command - upper, lower - command)
        if worst < 0 or excess > worst_excess:
            worst, worst_excess, worst_size = k, excess, max(-lower, upper)
    return worst >= 0 and worst_excess > tolerance * (1.0 + worst_size)


@kernel
def step_bounds(q: np.ndarray, q_index: np.ndarray, v_index: np.ndarray, low: np.ndarray, high: np.ndarray,
                finite_low: np.ndarray, finite_high: np.ndarray, dt: float, velocity_limit: np.ndarray,
                lower: np.ndarray, upper: np.ndarray) -> None:
    """Fill ``lower`` and ``upper`` (nv each) with hqp's bounds on the extended velocity: -inf and
    +inf, then on each joint of the box ``min((l - q)/dt, 0)`` and ``max((u - q)/dt, 0)`` (infinite
    where a limit is), then on the robot's joints (the first ``velocity_limit.size``) within the
    velocity limits and again 0 at most from below, 0 at least from above. The operations of the
    numpy form (tests/test_joint_box.py's ``_numpy_bounds``, what the controller ran before), in its order."""
    for i in range(lower.size):
        lower[i], upper[i] = -math.inf, math.inf
    for k in range(q_index.size):
        value, column = q[q_index[k]], v_index[k]
        lower[column] = min((low[k] - value) / dt, 0.0) if finite_low[k] else -math.inf
        upper[column] = max((high[k] - value) / dt, 0.0) if finite_high[k] else math.inf
    for i in range(velocity_limit.size):
        lower[i] = min(max(lower[i], -velocity_limit[i]), 0.0)
        upper[i] = max(min(upper[i], velocity_limit[i]), 0.0)


@kernel
def limited_rates(phi_dot: np.ndarray, velocity_limit: np.ndarray, q_dot: np.ndarray) -> float:
    """The command's robot rates into ``q_dot`` (``velocity_limit.size`` of them) and their scale: the
    first rates of ``phi_dot`` scaled by ``1 / max |rate| / limit`` when that peak (over the finite
    limits) is above 1, then clipped into ``[-limit, limit]`` (round-off only). What the controller's
    numpy form did, in its order (a Python max over the ratios, ``q_dot *= scale``, ``np.minimum(np.maximum(
    q_dot, -limit), limit)``): the same numbers."""
    peak = 0.0
    for i in range(velocity_limit.size):
        if math.isfinite(velocity_limit[i]):
            ratio = abs(phi_dot[i]) / velocity_limit[i]
            if ratio > peak:
                peak = ratio
    scale = 1.0 if peak <= 1.0 else 1.0 / peak
    for i in range(velocity_limit.size):
        rate = phi_dot[i] * scale if scale < 1.0 else phi_dot[i]
        q_dot[i] = min(max(rate, -velocity_limit[i]), velocity_limit[i])
    return scale


def warm_up(bounds: bool = True, check: bool = True) -> None:
    """Compile (or load from numba's cache) the kernels a controller will run, with a step's argument
    types (``q`` and the velocity limits read-only, as the state and the controller hold them), at its
    construction rather than in its first step: :func:`limited_rates` (every controller's command),
    :func:`step_bounds` for ``bounds`` (hqp), :func:`past_the_box` for ``check`` (the closed-form laws'
    saturation)."""
    q = np.zeros(2)
    q.setflags(write=False)
    index, box, finite = np.arange(2), np.ones(2), np.ones(2, dtype=bool)
    limit = np.ones(1)
    limit.setflags(write=False)
    limited_rates(np.zeros(2), limit, np.empty(1))
    if check:
        past_the_box(np.zeros(2), q, index, index, -box, box, finite, finite, 0.01, 1e-9)
    if bounds:
        step_bounds(q, index, index, -box, box, finite, finite, 0.01, limit, np.empty(2), np.empty(2))
