r"""hqp's stack preparation for backend ``"daqp"``, compiled (:mod:`vlink.compiled`).

:meth:`vlink.solvers.hqp.HierarchicalQP.prepare` checks a stack and normalizes it
(:mod:`vlink.solvers.scaling`, docs/design.md section 3): each level divided by the power
of two of its largest matrix entry, :math:`x` by the size the stack asks of it, the
bounds with it. Its numpy form, :func:`vlink.solvers.scaling.normalized_stack` and the
bounds' arithmetic after it, is some thirty numpy calls on arrays of a few hundred
numbers (~55 us of a ~160 us solve on samm-visibility's stacks); here one kernel,
:func:`_normalize`, does the same steps on the same stacked arrays:

1. crossed bounds (``lower > upper`` somewhere) stop it before anything is written: the
   midpoints' rule (status ``"bounds_infeasible"``) stays the numpy form's;
2. each part's (each level: ``A``, then ``C``) largest ``|entry|`` and largest ``|rhs|``,
   the level exponents and the variable exponent by :func:`~vlink.solvers.scaling.exponents_of`'s
   rule (with ``frexp``);
3. the rows and right-hand sides times their powers of two by ``ldexp``, in place; a
   product past the largest double (only a positive power can make one) stops it, and
   the numpy form then goes level by level and raises what it raises;
4. the bounds divided by :math:`2^{e_x}`, their finite masks and scales ``1 + |bound|``.

Every step is exact (maxima, ``frexp``, ``ldexp`` and one addition ``1 + |bound|``: no
sum whose order could matter), so the prepared stack is the numpy form's bit for bit
(tests/test_scaling_kernels.py, against the ProxSuite cascade's own ``prepare``, which
keeps the numpy form). numba's ``math.ldexp`` and ``math.frexp`` call the C library's, as numpy's do.

Only backend ``"daqp"`` prepares this way (its solver's construction compiles the kernel,
:func:`warm_up`); the ProxSuite cascade keeps the numpy form and runs no kernel.

Argument types, one compiled version: ``J``, ``rhs``, the bounds and every output
writable and C-contiguous (the arrays :func:`prepared_stack` makes and
:func:`~vlink.solvers.bounds.check_bounds` returns), ``starts`` and ``owner`` int64.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from vlink.compiled import interruptible, kernel
from vlink.solvers.hqp import PreparedStack
from vlink.solvers.levels import Level, StackedLevels
from vlink.solvers.scaling import MAX_EXPONENT, NormalizedViews, stack_plan, stacked_parts
from vlink.solvers.solution import Status

# _normalize's answers: done; bounds crossed (nothing written); a product past the largest double.
DONE, CROSSED, OVERFLOW = 0, 1, 2


@kernel
def _normalize(J: np.ndarray, rhs: np.ndarray, starts: np.ndarray, owner: np.ndarray, lower: np.ndarray,
               upper: np.ndarray, powers: np.ndarray, scaled: np.ndarray, finite: np.ndarray) -> tuple[int, int]:
    """``(answer, variable)``: the module docstring's steps on the stacked ``J`` and ``rhs`` (their
    parts' rows ``starts[i]:starts[i + 1]``, of level ``owner[i]``), in place; the level exponents
    into ``powers``, the normalized ``(lower, upper, lower_scale, upper_scale)`` into the rows of
    ``scaled`` and ``isfinite`` of the first two into ``finite``."""
    n = lower.size
    for i in range(n):
        if lower[i] > upper[i]:
            return CROSSED, 0
    levels = powers.size
    level_tops = np.zeros(levels)
    asked = 0
    found = False
    columns = J.shape[1]
    for part in range(owner.size):
        top = 0.0
        top_rhs = 0.0
        for r in range(starts[part], starts[part + 1]):
            for j in range(columns):
                a = abs(J[r, j])
                if a > top:
                    top = a
            a = abs(rhs[r])
            if a > top_rhs:
                top_rhs = a
        k = owner[part]
        if top > level_tops[k]:
            level_tops[k] = top
        if top > 0.0 and top_rhs > 0.0:
            # |b| / |A| as a power of two, without forming a quotient that may overflow.
            candidate = math.frexp(top_rhs)[1] - math.frexp(top)[1]
            if not found or candidate > asked:
                asked = candidate
            found = True
    for k in range(levels):
        powers[k] = math.frexp(level_tops[k])[1] - 1 if level_tops[k] > 0.0 else 0
    if not found:
        # Nothing asked: x is 0 unless the bounds keep it away from 0.
        distance = 0.0
        for i in range(n):
            away = max(lower[i] if math.isfinite(lower[i]) else 0.0, -upper[i] if math.isfinite(upper[i]) else 0.0)
            if away > distance:
                distance = away
        variable = math.frexp(distance)[1] - 1 if distance > 0.0 else 0
    else:
        # Hard bounds cap it when every bound is finite (a reach of inf: some is not).
        reach = 0.0
        for i in range(n):
            reach = max(reach, abs(lower[i]), abs(upper[i]))
        if 0.0 < reach < math.inf:
            asked = min(asked, math.frexp(reach)[1] - 1)
        variable = min(max(asked, -MAX_EXPONENT), MAX_EXPONENT)
    most = -powers[owner[0]] if owner.size else 0  # the largest row power
    for part in range(owner.size):
        shift = -powers[owner[part]]
        most = max(most, shift)
        for r in range(starts[part], starts[part + 1]):
            if shift:  # ldexp by 0 is the number itself: skipped
                for j in range(columns):
                    J[r, j] = math.ldexp(J[r, j], shift)
            if shift - variable:
                rhs[r] = math.ldexp(rhs[r], shift - variable)
    if owner.size and (most > 0 or most - variable > 0):
        # Past the largest double? (numpy form: every entry tested when a power is positive.)
        for r in range(J.shape[0]):
            if not math.isfinite(rhs[r]):
                return OVERFLOW, variable
            for j in range(columns):
                if not math.isfinite(J[r, j]):
                    return OVERFLOW, variable
    for i in range(n):
        low = math.ldexp(lower[i], -variable) if variable else lower[i]
        high = math.ldexp(upper[i], -variable) if variable else upper[i]
        scaled[0, i] = low
        scaled[1, i] = high
        finite[0, i] = math.isfinite(low)
        finite[1, i] = math.isfinite(high)
        scaled[2, i] = 1.0 + (abs(low) if finite[0, i] else 0.0)
        scaled[3, i] = 1.0 + (abs(high) if finite[1, i] else 0.0)
    return DONE, variable


@interruptible
def prepared_stack(levels: Sequence[Level], size: int, minimum_norm: Level, bounds: Any, lower: np.ndarray,
                   upper: np.ndarray) -> PreparedStack | None:
    """:meth:`HierarchicalQP.prepare`'s answer for checked ``levels`` of ``size`` variables and checked bounds
    ``lower``, ``upper`` (fresh float vectors, as :func:`~vlink.solvers.bounds.check_bounds` gives), the
    same arrays bit for bit; ``None`` where the numpy form decides: crossed bounds, no rows or no
    variables, a product past the largest double (it raises)."""
    stacked = levels.stacked() if type(levels) is StackedLevels else None
    if stacked is not None:  # views of one array (every equality row, then every inequality row): one gather
        rows, vectors, counts = stacked
        if not size or not rows.shape[0]:
            return None
        plan = stack_plan(counts)
        J, rhs = rows.take(plan.gather, axis=0), vectors.take(plan.gather)
    else:
        matrices, parts, counted = stacked_parts(levels)
        if not size or not matrices:
            return None
        plan = stack_plan(tuple(counted))
        J = np.concatenate(matrices)
        if not J.flags.c_contiguous:  # one array type for the kernel (columns of Fortran-ordered levels)
            J = np.ascontiguousarray(J)
        rhs = np.concatenate(parts)
    powers = np.empty(len(plan.counts), dtype=np.int64)
    scaled = np.empty((4, size))
    finite = np.empty((2, size), dtype=bool)
    answer, variable = _normalize(J, rhs, plan.bounds, plan.owners, lower, upper, powers, scaled, finite)
    if answer != DONE:
        return None
    J.setflags(write=False)
    rhs.setflags(write=False)
    # The normalized levels are made when first read (the fast path reads J and rhs).
    normalized = NormalizedViews(levels, powers.tolist(), variable, J, rhs, plan)
    return PreparedStack(size, list(levels), normalized, normalized.followed_by(minimum_norm), scaled[0], scaled[1],
                         variable, Status.OPTIMAL, bounds, lower, upper, finite[0], finite[1], scaled[2], scaled[3], J,
                         rhs, plan)


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernel with a real step's argument types (module docstring)."""
    J, rhs = np.array([[4.0, 0.0], [0.0, 1.0]]), np.array([1.0, 3.0])
    lower, upper = np.array([-1.0, -np.inf]), np.array([1.0, np.inf])
    _normalize(J, rhs, np.array([0, 1, 2], dtype=np.int64), np.array([0, 1], dtype=np.int64), lower, upper,
               np.empty(2, dtype=np.int64), np.empty((4, 2)), np.empty((2, 2), dtype=bool))
