r"""``hqp``'s report of an answer, compiled: what :meth:`HierarchicalQP.finish` computes from ``y``.

For a stack prepared by the compiled path (:mod:`vlink.solvers.scaling_kernels`, which leaves its
plan in the :class:`~vlink.solvers.hqp.PreparedStack`), one call of :func:`report` does the numpy
steps of ``finish``, the same numbers bit for bit:

- ``y`` clipped into its bounds, ``x = 2^{variable} y`` (``math.ldexp``, exact as ``np.ldexp``), and
  ``x`` clipped into the caller's bounds (but for crossed bounds); ``False`` when ``x`` is past the
  largest double before that clip (the caller then raises :func:`~vlink.solvers.scaling.unscaled_answer`'s
  error);
- the variables at a bound (within ``1e-9`` of the bound's scale);
- each level's infeasibility, :math:`\|\max(0, C_k y - d_k)\| > tol` on the normalized level.

The last is a decision, and ``finish`` takes it on numpy's ``C @ y``, whose sums run in BLAS's order,
not a loop's: the two differ by round-off. So the kernel decides only where that round-off cannot
change the answer. Both products are within :math:`\gamma_{n+1} \sum_j |C_{ij} y_j| + |d_i|` of the
exact one (:math:`\gamma_m = m u / (1 - m u)`, any order of summation, fused or not), so the two
residual vectors are within :math:`B = \|2 \gamma_{n+1} (|C| |y| + |d|)\|` of each other, and so
are their violations (a norm of ``max(0, .)`` is 1-Lipschitz). A violation farther than ``B`` (and
its norm's own round-off) from the tolerance is decided here, infeasible or not, as numpy would;
one within is ``UNDECIDED`` and ``finish`` computes numpy's (none of the recorded samm- or
planar-visibility answers is).
"""

from __future__ import annotations

import math

import numpy as np

from vlink.compiled import kernel

# A level's verdict (report's ``verdicts``).
FEASIBLE, INFEASIBLE, UNDECIDED = 0, 1, 2
# The unit round-off of a double.
_U = 2.0**-53


@kernel
def report(y: np.ndarray, lower: np.ndarray, upper: np.ndarray, variable: int, given_lower: np.ndarray,
           given_upper: np.ndarray, clip_given: bool, finite_lower: np.ndarray, finite_upper: np.ndarray,
           lower_scale: np.ndarray, upper_scale: np.ndarray, J: np.ndarray, rhs: np.ndarray, level_rows: np.ndarray,
           check: np.ndarray, tolerance: float, y_out: np.ndarray, x_out: np.ndarray, at_bound: np.ndarray,
           verdicts: np.ndarray) -> bool:
    """The module docstring's steps into ``y_out``, ``x_out``, ``at_bound`` and ``verdicts`` (per level:
    ``level_rows[k] = (first row, first inequality row, end)`` in ``J``; only levels with ``check[k]``
    are tested, the others are ``FEASIBLE``). Returns whether ``x`` is finite before its clip."""
    n = y.size
    finite = True
    for i in range(n):
        value = min(max(y[i], lower[i]), upper[i])  # np.minimum(np.maximum(y, lower), upper)
        y_out[i] = value
        x = math.ldexp(value, variable) if variable else value
        if not math.isfinite(x):
            finite = False
        if clip_given:
            x = min(max(x, given_lower[i]), given_upper[i])
        x_out[i] = x
        at_bound[i] = (finite_lower[i] and value <= lower[i] + 1e-9 * lower_scale[i]) or (
            finite_upper[i] and value >= upper[i] - 1e-9 * upper_scale[i])
    gamma = 2.0 * (n + 1) * _U / (1.0 - (n + 1) * _U)  # twice: the loop's error and BLAS's
    for k in range(level_rows.shape[0]):
        verdicts[k] = FEASIBLE
        start, end = level_rows[k, 1], level_rows[k, 2]
        if not check[k] or start == end:
            continue
        squares = 0.0
        bounds = 0.0
        for row in range(start, end):
            excess = 0.0
            size = 0.0
            for j in range(n):
                product = J[row, j] * y_out[j]
                excess += product
                size += abs(product)
            excess -= rhs[row]
            size += abs(rhs[row])
            if excess > 0.0:
                squares += excess * excess
            # The computed size is itself within (n + 1) u of the exact one: twice the bound covers it.
            bound = 2.0 * gamma * size
            bounds += bound * bound
        violation = math.sqrt(squares)
        # The two norms' own round-off (a sum of end - start squares and a square root), generously.
        margin = math.sqrt(bounds) + 4.0 * (end - start + 2) * _U * violation
        if violation - margin > tolerance:
            verdicts[k] = INFEASIBLE
        elif violation + margin <= tolerance:
            verdicts[k] = FEASIBLE
        else:
            verdicts[k] = UNDECIDED
    return finite


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernel with a step's argument types: ``y`` writable
    (DAQP's answer), the prepared stack's arrays (its bounds writable, its rows read-only)."""
    vector, flags = np.zeros(2), np.zeros(2, dtype=bool)
    rows = np.zeros((1, 2))
    rows.setflags(write=False)
    rhs = np.zeros(1)
    rhs.setflags(write=False)
    report(vector, vector, vector, 0, vector, vector, True, flags, flags, vector, vector, rows, rhs,
           np.zeros((1, 3), dtype=np.int64), np.ones(1, dtype=bool), 1e-8, np.empty(2), np.empty(2),
           np.empty(2, dtype=bool), np.empty(1, dtype=np.int8))
