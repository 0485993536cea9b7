"""The numpy form of hqp's stack preparation, as it was before backend "daqp" compiled it: the
reference of tests/test_scaling_kernels.py (vlink.solvers.scaling_kernels.prepared_stack's
prepared stacks must be these, bit for bit).

``vlink.solvers.scaling.normalized_stack`` and the body of
``vlink.solvers.hqp.HierarchicalQP.prepare`` before the kernel, unchanged but for the names
(the cascade on its own still prepares this way).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from vlink.solvers.bounds import check_bounds
from vlink.solvers.hqp import HierarchicalQP, PreparedStack
from vlink.solvers.levels import Level, Status, check_levels
from vlink.solvers.scaling import (
    MAX_EXPONENT,
    NormalizedStack,
    exponent,
    exponents_of,
    largest,
    normalized_levels,
    stack_exponents,
    stack_plan,
)


def normalized_stack_numpy(levels: Sequence[Level], lower: np.ndarray, upper: np.ndarray) -> NormalizedStack:
    r""":func:`stack_exponents` and :func:`normalized_levels` in one pass over one stacked array.

    Every level's rows are stacked once (each level: ``A``, then ``C``); the largest
    entries come from that array's row maxima, and the normalization is one
    ``ldexp`` of it by a per-row power of two (and one of the right-hand sides):
    the same exact products as level by level, so the same values bit for bit. The
    normalized levels are read-only views of it (a level whose powers are both 0 is
    the caller's own object, as :func:`normalized_levels` gives it).
    """
    size = levels[0].n if levels else 0
    matrices: list[np.ndarray] = []
    vectors: list[np.ndarray] = []
    counts = []
    for level in levels:
        A, C = level.A, level.C
        m, p = A.shape[0], C.shape[0]
        if m:
            matrices.append(A)
            vectors.append(level.b)
        if p:
            matrices.append(C)
            vectors.append(level.d)
        counts.append((m, p))
    if not size or not matrices:
        powers, variable = stack_exponents(levels, lower, upper)
        return NormalizedStack(powers, variable, normalized_levels(levels, powers, variable), None, None)
    plan = stack_plan(tuple(counts))
    J = np.concatenate(matrices)
    rhs = np.concatenate(vectors)
    matrix_tops = np.maximum.reduceat(np.abs(J).max(axis=1), plan.starts).tolist()
    vector_tops = np.maximum.reduceat(np.abs(rhs), plan.starts).tolist()
    # exponents_of's rule, on these parts (every entry finite: a non-zero top is a normal
    # or subnormal double, exponent(top) = frexp(top)[1] - 1).
    frexp = math.frexp
    level_tops = [0.0] * len(counts)
    asked: int | None = None
    for k, top, top_rhs in zip(plan.owner, matrix_tops, vector_tops):
        if top > level_tops[k]:
            level_tops[k] = top
        if top > 0.0 and top_rhs > 0.0:
            candidate = frexp(top_rhs)[1] - frexp(top)[1]
            if asked is None or candidate > asked:
                asked = candidate
    powers = [frexp(top)[1] - 1 if top > 0.0 else 0 for top in level_tops]
    if asked is None:
        variable = exponents_of([], lower, upper)[1]  # nothing asked: the bounds' rule
    else:
        if lower.size:
            reach = max(largest(lower), largest(upper))
            if 0.0 < reach < math.inf:  # every bound finite (no NaN in bounds)
                asked = min(asked, exponent(reach))
        variable = min(max(asked, -MAX_EXPONENT), MAX_EXPONENT)
    shifts = [-powers[k] for k in plan.owner]
    if variable or any(shifts):
        row_shift = np.array(shifts, dtype=np.int64)[plan.row_part]
        with np.errstate(over="ignore", under="ignore"):  # callers check what must be finite
            if any(shifts):
                J = np.ldexp(J, row_shift[:, None])
            rhs = np.ldexp(rhs, row_shift - variable)
        if (max(shifts) > 0 or max(shifts) - variable > 0) and not (np.isfinite(J).all() and np.isfinite(rhs).all()):
            # Past the largest double: level by level, as normalized_levels does (and raises).
            return NormalizedStack(powers, variable, normalized_levels(levels, powers, variable), None, None)
    J.setflags(write=False)
    rhs.setflags(write=False)
    verified = Level.from_verified
    normalized = [level if power == 0 and variable == 0 else
                  verified(J[row:middle], rhs[row:middle], J[middle:end], rhs[middle:end], level.name, level.activation)
                  for level, power, (row, middle, end) in zip(levels, powers, plan.views)]
    return NormalizedStack(powers, variable, normalized, J, rhs)


def prepare_numpy(solver: HierarchicalQP, levels: Sequence[Level], *, bounds: Any = None, weights: Any = None,
                  n: int | None = None) -> PreparedStack:
    """``solver.prepare(levels, ...)`` in its numpy form."""
    size = check_levels(levels, n)
    minimum_norm = solver._minimum_norm_level(solver.weights if weights is None else weights, size)
    given_lower, given_upper = lower, upper = check_bounds(bounds, size)
    status = Status.OPTIMAL
    crossed = lower > upper
    if crossed.any():
        # Least violation of crossed bounds, in the max and the 2-norm: the midpoint.
        middle = 0.5 * (lower[crossed] + upper[crossed])
        lower, upper = lower.copy(), upper.copy()
        lower[crossed] = upper[crossed] = middle
        status = Status.BOUNDS_INFEASIBLE
    # Scale-free (vlink.solvers.scaling): level k divided by 2^e_k (its largest
    # matrix entry), x = 2^e_x y. Everything below, tolerances and status tests
    # included, is on the normalized stack; x, residuals and violations are given
    # back in the caller's units.
    # One stacked array of every level's rows, normalized by one ldexp (the same values
    # as level by level), the normalized levels views of it.
    _, variable, normalized, rows, rhs = normalized_stack_numpy(levels, lower, upper)
    if variable:  # scaled() of each, under one errstate
        with np.errstate(over="ignore", under="ignore"):
            lower, upper = np.ldexp(lower, -variable), np.ldexp(upper, -variable)
    finite_lower, finite_upper = np.isfinite(lower), np.isfinite(upper)
    # relative_to_scale of each, from the masks just made.
    lower_scale = 1.0 + np.where(finite_lower, np.abs(lower), 0.0)
    upper_scale = 1.0 + np.where(finite_upper, np.abs(upper), 0.0)
    return PreparedStack(size, list(levels), normalized, [*normalized, minimum_norm], lower, upper, variable,
                         status, bounds, given_lower, given_upper, finite_lower, finite_upper, lower_scale,
                         upper_scale, rows, rhs)

