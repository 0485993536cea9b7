r"""Joint limits: a gradient away from them, or inequalities for the QP."""

from __future__ import annotations

import numpy as np

from vlink.validation import as_float
from vlink.model.state import State
from vlink.model.virtual_link import Chain
from vlink.tasks.task import Equality, Inequality, Task, rows_overridden

# Limits wider than this are treated as absent (continuous joints, huge base ranges).
NO_LIMIT = 1e6


class JointLimits(Task):
    r"""Keep joints inside their position limits.

    Equality form (for ``paper`` and ``priority``): for each joint closer than
    ``margin`` to a limit, the row :math:`\dot q_i = k (l_i + m - q_i)` (lower) or
    :math:`\dot q_i = k (u_i - m - q_i)` (upper): a first-order pull back inside the
    margin. Joints farther from their limits give no row.

    Inequality form (for ``hqp``): :math:`-k (q_i - l_i) \le \dot q_i \le k (u_i - q_i)`,
    so a limit is approached at most exponentially and never crossed; with
    :math:`k = 1/dt` (``gain=None``) it is the position limit over one step.

    Args:
        chain: The chain.
        gain: :math:`k` in [1/s] (default 1.0 for the equality form; ``None`` uses
            :math:`1/dt` in the inequality form).
        margin: Margin :math:`m` in the joint's unit ([rad] or [m], default 0.1).
        include_virtual: Also keep the pseudo-joints (field of view, depth range)
            inside their limits (default ``False``; the ``hqp`` controller bounds them
            anyway).
        name: Label (default ``"joint_limits"``).
    """

    gives_inequality = True

    def __init__(
        self,
        chain: Chain,
        gain: float | None = 1.0,
        margin: float = 0.1,
        include_virtual: bool = False,
        name: str = "joint_limits",
    ) -> None:
        super().__init__(chain, name)
        self.gain = None if gain is None else as_float("gain", gain, positive=True)
        self.margin = as_float("margin", margin, nonnegative=True)
        model = chain.model
        columns = []
        for joint_id in range(1, model.njoints):
            joint = model.joints[joint_id]
            if joint.nq != 1 or joint.nv != 1:
                continue  # multi-dof or non-Euclidean joints: limits have no per-coordinate meaning
            if joint.idx_v >= chain.robot_nv and not include_virtual:
                continue
            low, high = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
            if np.isfinite(low) and np.isfinite(high) and high - low < NO_LIMIT:
                columns.append((joint.idx_q, joint.idx_v, low, high))
        self.q_columns = np.array([c[0] for c in columns], dtype=int)
        self.v_columns = np.array([c[1] for c in columns], dtype=int)
        # Read-only (give the task new arrays to change them): _inner_limits keeps what it made of these.
        self.lower = np.array([c[2] for c in columns])
        self.upper = np.array([c[3] for c in columns])
        self.lower.setflags(write=False)
        self.upper.setflags(write=False)
        self._rows: np.ndarray | None = None  # the inequality form's C (compute_inequality)
        self._inner: tuple[tuple[float, np.ndarray, np.ndarray], np.ndarray, np.ndarray, bool] | None = None

    def compute_violation(self, q: np.ndarray) -> float:
        """Largest excursion beyond a limit ([rad] or [m]; 0 inside)."""
        values = q[self.q_columns]
        return float(max(0.0, np.max(self.lower - values, initial=0.0), np.max(values - self.upper, initial=0.0)))

    def compute_equality(self, state: State) -> Equality:
        self.check_state(state)
        gain = 1.0 if self.gain is None else self.gain
        values = state.q[self.q_columns]
        low, high, _ = self._inner_limits()
        near_low = values < low
        near = near_low | (values > high)
        if not near.any():  # the common case: every joint inside its margins, no row
            return Equality(np.zeros((0, state.nv)), np.zeros(0))
        rows = near.nonzero()[0]
        J = np.zeros((rows.size, state.nv))
        J[np.arange(rows.size), self.v_columns[rows]] = 1.0
        goal = np.where(near_low[rows], low[rows], high[rows])
        return Equality(J, gain * (goal - values[rows]))

    def joint_space_motion(self, state: State) -> np.ndarray:
        r""":math:`J^T \dot x` of the equality form (eq. 12's term): each joint within the margin of a
        limit pulled back at its own velocity column, zeros elsewhere."""
        if rows_overridden(self, JointLimits):
            return Task.joint_space_motion(self, state)
        self.check_state(state)
        gain = 1.0 if self.gain is None else self.gain
        values = state.q[self.q_columns]
        low, high, ordered = self._inner_limits()
        motion = np.zeros(state.nv)
        # Joints inside the margins get no row: their rate is 0. Where every inner limit is ordered
        # (low <= high, the common case) clamping is min(max(q, low), high); else the two tests.
        clamped = np.minimum(np.maximum(values, low), high) if ordered else \
            np.where(values < low, low, np.where(values > high, high, values))
        rates = clamped - values
        motion[self.v_columns] = rates if gain == 1.0 else gain * rates
        return motion

    def _inner_limits(self) -> tuple[np.ndarray, np.ndarray, bool]:
        """``(lower + margin, upper - margin, whether each such pair is ordered)``, made again only when
        the margin or the limits change."""
        key = (self.margin, self.lower, self.upper)
        cached = self._inner
        if cached is None or cached[0][0] != key[0] or cached[0][1] is not key[1] or cached[0][2] is not key[2]:
            low, high = self.lower + self.margin, self.upper - self.margin
            cached = self._inner = (key, low, high, bool((low <= high).all()))
        return cached[1], cached[2], cached[3]

    def compute_inequality(self, state: State, dt: float) -> Inequality:
        self.check_state(state)
        dt = as_float("dt", dt, positive=True)
        gain = 1.0 / dt if self.gain is None else min(self.gain, 1.0 / dt)
        values = state.q[self.q_columns]
        n = self.v_columns.size
        if self._rows is None or self._rows.shape[1] != state.nv:  # constant: made once, handed out as copies
            C = np.zeros((2 * n, state.nv))
            C[np.arange(n), self.v_columns] = 1.0
            C[n + np.arange(n), self.v_columns] = -1.0
            self._rows = C
        C = self._rows.copy()
        # Outside a limit already: allow no further motion outward (d = 0), not a jump back:
        # gain * max(upper - q, 0), then gain * max(q - lower, 0), written in place.
        d = np.empty(2 * n)
        np.subtract(self.upper, values, out=d[:n])
        np.subtract(values, self.lower, out=d[n:])
        np.maximum(d, 0.0, out=d)
        d *= gain
        return Inequality(C, d)
