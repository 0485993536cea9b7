"""The closed-form laws' joint-limit check, compiled (:mod:`vlink.compiled`): one call per step.

After a ``paper`` or ``priority`` solve the controller saturates in the null space (SNS,
:meth:`~vlink.Controller._saturate`) while the worst joint of the one-step box
``(l - q)/dt <= q_dot <= (u - q)/dt`` is past it. Most steps no joint is, and
:func:`past_the_box` answers that in one call; when it says one is, the controller's
numpy loop runs as before (and finds the same worst joint: the same operations).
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


def warm_up() -> None:
    """Compile (or load from numba's cache) :func:`past_the_box` with a step's argument types (``q``
    read-only, as the state holds it), at a controller's construction rather than in its first step."""
    q = np.zeros(2)
    q.setflags(write=False)
    index, bounds, finite = np.arange(2), np.ones(2), np.ones(2, dtype=bool)
    past_the_box(np.zeros(2), q, index, index, -bounds, bounds, finite, finite, 0.01, 1e-9)
